"""The "Kirin" tab of the 3D viewport's sidebar (N panel): Asset, Motion, Takes, Export (DESIGN.md §8)."""
from __future__ import annotations

import bpy


def _arm(context):
    from .operators import kirin_armature
    return kirin_armature(context)


class _KirinPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Kirin"


class KIRIN_PT_asset(_KirinPanel, bpy.types.Panel):
    bl_idname = "KIRIN_PT_asset"
    bl_label = "Asset"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        props = context.scene.kirin
        obj = context.active_object
        arm = _arm(context)
        box = layout.box()
        if arm is not None:
            box.label(text=f"Rig: {arm.name}", icon="ARMATURE_DATA")
        elif obj is not None and obj.type == "MESH":
            box.label(text=f"Mesh: {obj.name} ({len(obj.data.vertices):,} vertices)", icon="MESH_DATA")
        else:
            box.label(text="Select a mesh, or import / add one", icon="INFO")
        refusal = getattr(obj, "kirin_rig_refusal", "") if obj is not None and obj.type == "MESH" else ""
        if refusal:
            _draw_refusal(layout, context, refusal)
        row = layout.row(align=True)
        row.operator("kirin.import_mesh", text="Import…", icon="IMPORT")
        row.operator("kirin.auto_rig", text="Auto-Rig", icon="ARMATURE_DATA")
        layout.separator()
        col = layout.column(align=True)
        col.prop(props, "preset")
        col.operator("kirin.add_template", text="Add Template", icon="ADD")
        row = layout.row(align=True)
        row.prop(props, "image_path", text="Reference")
        row.operator("kirin.render_reference", text="", icon="RENDER_STILL")
        # Optional online mesh source: greyed out (its tooltip says why) while offline or without a key.
        from . import rodin
        col = layout.column(align=True)
        col.operator("kirin.rodin_mesh", text="Generate Mesh with Rodin", icon="URL")
        why = rodin.unavailable()
        if why is not None:
            col.label(text=why[1], icon="INFO")


def _draw_refusal(layout, context, reason: str) -> None:
    """Why Auto-Rig did not rig the active mesh, wrapped to the sidebar's width, and the Rig Anyway button."""
    import textwrap
    box = layout.box()
    box.alert = True
    col = box.column(align=True)
    col.label(text="Not rigged", icon="ERROR")
    region = getattr(context, "region", None)
    width = region.width if region is not None and region.width > 1 else 300
    scale = (context.preferences.system.ui_scale if context.preferences is not None else 1.0) or 1.0
    for line in textwrap.wrap(reason, max(20, int(width / (6.5 * scale)) - 2), break_on_hyphens=False):
        col.label(text=line)
    op = box.operator("kirin.auto_rig", text="Rig Anyway", icon="ARMATURE_DATA")
    op.force = True


class KIRIN_PT_motion(_KirinPanel, bpy.types.Panel):
    bl_idname = "KIRIN_PT_motion"
    bl_label = "Motion"

    def draw(self, context):
        layout = self.layout
        props = context.scene.kirin
        layout.prop(props, "prompt", text="")
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.prop(props, "use_image")
        col = layout.column(align=True)
        col.prop(props, "seconds")
        col.prop(props, "guidance")
        col.prop(props, "jump_guidance")
        col.prop(props, "seed")
        col.prop(props, "variations")
        row = layout.row(align=True)
        row.use_property_split = False
        row.prop(props, "root_motion", expand=True)
        layout.prop(props, "loop")
        layout.prop(props, "foot_lock")
        scene = context.scene
        layout.label(text=f"Scene: {scene.render.fps / scene.render.fps_base:g} fps", icon="TIME")
        row = layout.row(align=True)
        row.scale_y = 1.4
        row.enabled = _arm(context) is not None
        row.operator("kirin.generate", text="Generate", icon="PLAY")
        layout.operator("kirin.load_motion", text="Load Motion File…", icon="FILE_MOVIE")


class KIRIN_PT_takes(_KirinPanel, bpy.types.Panel):
    bl_idname = "KIRIN_PT_takes"
    bl_label = "Takes"

    def draw(self, context):
        from . import takes
        layout = self.layout
        arm = _arm(context)
        if arm is None:
            layout.label(text="Select a Kirin rig", icon="INFO")
            return
        items = takes.takes_of(arm)
        if not items:
            layout.label(text="No takes yet: Generate or load one", icon="INFO")
            return
        active = arm.animation_data.action if arm.animation_data else None
        col = layout.column(align=True)
        for act in items:
            row = col.row(align=True)
            op = row.operator("kirin.take_use", text="", icon="RADIOBUT_ON" if act == active else "RADIOBUT_OFF",
                              emboss=False)
            op.action = act.name
            row.prop(act, "name", text="")
            row.operator("kirin.take_push_nla", text="", icon="NLA_PUSHDOWN").action = act.name
            row.operator("kirin.take_delete", text="", icon="TRASH").action = act.name
        row = layout.row(align=True)
        row.operator("screen.animation_play", text="Preview", icon="PLAY")
        row.operator("screen.frame_jump", text="", icon="REW").end = False


class KIRIN_PT_export(_KirinPanel, bpy.types.Panel):
    bl_idname = "KIRIN_PT_export"
    bl_label = "Export"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        props = context.scene.kirin
        layout.prop(props, "export_format")
        layout.prop(props, "export_engine")
        layout.prop(props, "export_path")
        row = layout.row()
        row.scale_y = 1.2
        row.enabled = _arm(context) is not None
        row.operator("kirin.export", text="Export", icon="EXPORT")


CLASSES = [KIRIN_PT_asset, KIRIN_PT_motion, KIRIN_PT_takes, KIRIN_PT_export]
