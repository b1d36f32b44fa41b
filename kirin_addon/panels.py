"""The "Kirin" tab of the 3D viewport's sidebar (N panel)."""
from __future__ import annotations

import bpy


class KIRIN_PT_main(bpy.types.Panel):
    bl_idname = "KIRIN_PT_main"
    bl_label = "Kirin"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Kirin"

    def draw(self, context):
        layout = self.layout
        props = getattr(context.scene, "kirin", None)
        col = layout.column(align=True)
        col.label(text="Template", icon="OUTLINER_OB_ARMATURE")
        if props is not None:
            col.prop(props, "preset")
        col.operator("kirin.add_template", icon="ADD")
        col = layout.column(align=True)
        col.label(text="Asset", icon="MESH_DATA")
        obj = context.active_object
        col.label(text=f"Selected: {obj.name}" if obj is not None and obj.type == "MESH" else "Select a mesh to rig")
        col.operator("kirin.auto_rig", icon="ARMATURE_DATA")


CLASSES = [KIRIN_PT_main]
