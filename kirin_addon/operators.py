"""Kirin's operators. Each one reports bad input in one sentence through ``self.report`` and supports undo."""
from __future__ import annotations

import bpy


class KIRIN_OT_add_template(bpy.types.Operator):
    """Add the Kirin quadruped template as a rigged mesh (35-bone armature, vertex groups, Armature modifier)"""

    bl_idname = "kirin.add_template"
    bl_label = "Add Template"
    bl_options = {"REGISTER", "UNDO"}

    preset: bpy.props.StringProperty(name="Preset", default="", description="Shape preset; empty = the scene's")

    def execute(self, context):
        from ._core import core
        from . import blender_io

        KirinError = core("errors").KirinError
        props = getattr(context.scene, "kirin", None)
        preset = (self.preset or (props.preset if props else "")).strip()
        try:
            model = core("body.model").load_default_model()
            beta = model.preset(preset) if preset else None
            verts = model.shaped_vertices(beta)
            joints = model.rest_joints(vertices=verts)
            if context.object is not None and context.object.mode != "OBJECT":
                bpy.ops.object.mode_set(mode="OBJECT")
            name = f"Kirin_{preset or 'template'}"
            arm, mesh = blender_io.rigged_mesh(name, verts, model.faces, model.weights, joints,
                                               collection=context.collection)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        cursor = context.scene.cursor.location
        arm.location = cursor
        for o in context.view_layer.objects:
            o.select_set(False)
        arm.select_set(True)
        context.view_layer.objects.active = arm
        self.report({"INFO"}, f"Added {name}: {len(model.v_template)} vertices, 35 bones.")
        return {"FINISHED"}


CLASSES = [KIRIN_OT_add_template]
