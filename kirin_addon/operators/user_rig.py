"""The Your Rig panel's operators (issue 19 §2): Map Bones, Reset to Automatic, and Bake onto Rig — Kirin motion on
the user's own armature (any armature that is not a Kirin rig), through :mod:`kirin_addon.user_rig`."""
from __future__ import annotations

from pathlib import Path

import bpy

from kirin_core.body.skeleton import NUM_JOINTS
from kirin_core.errors import KirinError

from .common import (_poll_fail, armature_of, kirin_target, NO_SCENE, rig_object, scene_props, set_summary,
                     unique_name)

NEED_USER_RIG = "Select your own rigged quadruped (its armature, or a mesh it deforms) to map its bones."


def user_armature(context):
    """The user's own armature Kirin acts on (the target armature, or the one deforming the target mesh) when it is
    not a Kirin rig; else None."""
    arm = rig_object(kirin_target(context))
    return arm if arm is not None and armature_of(arm) is None else None


def user_rig_problem(context) -> str | None:
    """Why there is no user rig to act on (one sentence), or None."""
    arm = rig_object(kirin_target(context))
    if arm is None:
        return NEED_USER_RIG
    if armature_of(arm) is not None:
        return (f"{arm.name!r} is a Kirin rig: its bones are Kirin's {NUM_JOINTS} joints already (Map Bones is for "
                "your own rigs).")
    return None


def _need_user_rig(cls, context, mapped: bool = False) -> bool:
    from .. import user_rig
    if scene_props(context) is None:
        return _poll_fail(cls, NO_SCENE)
    why = user_rig_problem(context)
    if why is None and mapped and not user_rig.has_bone_map(user_armature(context)):
        why = f"{user_armature(context).name!r} has no bone map yet; press Map Bones first."
    return True if why is None else _poll_fail(cls, why)


class _MapBones:
    """The automatic map, stored with the rig (Map Bones; Reset to Automatic)."""

    bl_options = {"REGISTER", "UNDO"}
    _what = "Map Bones"

    def execute(self, context):
        from .. import user_rig
        arm = user_armature(context)
        try:
            if arm is None:
                raise KirinError(user_rig_problem(context) or NEED_USER_RIG)
            bmap = user_rig.map_bones(arm)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            set_summary(context, self._what, [str(exc)], "ERROR")
            return {"CANCELLED"}
        missing = [j for j in bmap.joints if not bmap.joints[j]]
        lines = [f"{len(bmap.mapped())}/{NUM_JOINTS} Kirin joints mapped onto {len(arm.data.bones)} bones of "
                 f"{arm.name!r}.", f"Unmapped: {', '.join(missing)}." if missing else ""]
        self.report({"INFO"}, lines[0])
        set_summary(context, self._what, lines)
        return {"FINISHED"}


class KIRIN_OT_map_bones(_MapBones, bpy.types.Operator):
    """Find which of this armature's bones play Kirin's 35 joints (from the hierarchy and the rest pose, whatever the
    names) and keep the map with the rig"""

    bl_idname = "kirin.map_bones"
    bl_label = "Map Bones"

    @classmethod
    def poll(cls, context):
        return _need_user_rig(cls, context)


class KIRIN_OT_bone_map_reset(_MapBones, bpy.types.Operator):
    """Throw away the corrections and map the bones automatically again"""

    bl_idname = "kirin.bone_map_reset"
    bl_label = "Reset to Automatic"

    @classmethod
    def poll(cls, context):
        return _need_user_rig(cls, context, mapped=True)


class KIRIN_OT_bake_onto_rig(bpy.types.Operator):
    """Put a Kirin take or a motion file onto this armature's own bones with its bone map (foot locking on its legs)
    as a new action; the bones, rest pose and skin stay as they are"""

    bl_idname = "kirin.bake_onto_rig"
    bl_label = "Bake Take onto Rig"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _need_user_rig(cls, context, mapped=True)

    def execute(self, context):
        from .. import user_rig
        p = context.scene.kirin
        arm = user_armature(context)
        try:
            if arm is None:
                raise KirinError(user_rig_problem(context) or NEED_USER_RIG)
            user_rig.stored_bone_map(arm)             # (a map that cannot cover the legs: before any file is read)
            settings = arm.data.kirin_bone_map
            if settings.bake_source == "TAKE":
                clips = [user_rig.take_source(settings.bake_take)]
                bases = [settings.bake_take]
            else:
                clips = user_rig.file_sources(settings.bake_file)
                stem = Path(bpy.path.abspath(settings.bake_file)).stem
                bases = [c.name or stem for c in clips]
            taken = {a.name for a in bpy.data.actions}
            names = []
            for base in bases:
                names.append(unique_name(f"{base}_{arm.name}", taken))
                taken.add(names[-1])
            baked = user_rig.bake_onto_rig(arm, clips, names, lock=p.foot_lock, in_place=p.root_motion == "IN_PLACE",
                                           frame_start=context.scene.frame_start)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            set_summary(context, "Bake", [str(exc)], "ERROR")
            return {"CANCELLED"}
        mapped = sum(1 for bone in user_rig.stored_joints(arm).values() if bone)
        lines = [f"Baked {', '.join(repr(a.name) for a, _ in baked)} onto {arm.name!r} ({mapped}/{NUM_JOINTS} "
                 "joints mapped)."]
        self.report({"INFO"}, lines[0])
        set_summary(context, "Bake", lines)
        return {"FINISHED"}


CLASSES = [KIRIN_OT_map_bones, KIRIN_OT_bone_map_reset, KIRIN_OT_bake_onto_rig]
