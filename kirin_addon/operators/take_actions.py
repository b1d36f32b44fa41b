"""The Takes panel's operators: Load Motion (a clip or BVH as a take), use, delete and push a take to the NLA."""
from __future__ import annotations

import bpy

from kirin_core.errors import KirinError

from .common import _poll_fail, kirin_armature, NEED_RIG, NO_SCENE, scene_props, take_base, unique_name


def _need_rig(cls, context) -> bool:
    if scene_props(context) is None:
        return _poll_fail(cls, NO_SCENE)
    return True if kirin_armature(context) is not None else _poll_fail(cls, NEED_RIG)


class KIRIN_OT_load_motion(bpy.types.Operator):
    """Load a motion file (Kirin clip .npz or BVH) as a new take on the selected Kirin rig"""

    bl_idname = "kirin.load_motion"
    bl_label = "Load Motion File"
    bl_options = {"REGISTER", "UNDO"}

    filepath: bpy.props.StringProperty(name="File", subtype="FILE_PATH", default="")
    filter_glob: bpy.props.StringProperty(default="*.npz;*.bvh", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        return _need_rig(cls, context)

    def execute(self, context):
        from pathlib import Path

        from .. import takes
        p = context.scene.kirin
        try:
            arm = kirin_armature(context)
            if arm is None:
                raise KirinError(NEED_RIG)
            clip = takes.load_motion(bpy.path.abspath(self.filepath))
            name = unique_name(take_base(Path(self.filepath).stem), {a.name for a in bpy.data.actions})
            act = takes.bake_take(arm, clip, name, in_place=p.root_motion == "IN_PLACE",
                                  loop=p.loop, source=self.filepath)
            takes.use_take(arm, act)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Loaded {act.name!r} ({clip.duration:.1f} s).")
        return {"FINISHED"}

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}


class _TakeOperator:
    bl_options = {"REGISTER", "UNDO"}
    action: bpy.props.StringProperty(name="Take", default="")

    @classmethod
    def poll(cls, context):
        return _need_rig(cls, context)

    def _take(self, context):
        arm = kirin_armature(context)
        act = bpy.data.actions.get(self.action)
        if arm is None:
            raise KirinError(NEED_RIG)
        if act is None:
            raise KirinError(f"There is no take named {self.action!r}.")
        return arm, act

    def execute(self, context):
        try:
            arm, act = self._take(context)
            return self.run(context, arm, act)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}


class KIRIN_OT_take_use(_TakeOperator, bpy.types.Operator):
    """Make this take the rig's active action (preview it with the timeline)"""
    bl_idname = "kirin.take_use"
    bl_label = "Use Take"

    def run(self, context, arm, act):
        from .. import takes
        takes.use_take(arm, act)
        return {"FINISHED"}


class KIRIN_OT_take_delete(_TakeOperator, bpy.types.Operator):
    """Delete this take"""
    bl_idname = "kirin.take_delete"
    bl_label = "Delete Take"

    def run(self, context, arm, act):
        from .. import takes
        takes.delete_take(arm, act)
        return {"FINISHED"}


class KIRIN_OT_take_push_nla(_TakeOperator, bpy.types.Operator):
    """Push this take onto a new NLA track of the rig"""
    bl_idname = "kirin.take_push_nla"
    bl_label = "Push to NLA"

    def run(self, context, arm, act):
        from .. import takes
        takes.push_to_nla(arm, act)
        self.report({"INFO"}, f"{act.name!r} is on NLA track {act.name!r}.")
        return {"FINISHED"}


CLASSES = [KIRIN_OT_load_motion, KIRIN_OT_take_use, KIRIN_OT_take_delete, KIRIN_OT_take_push_nla]
