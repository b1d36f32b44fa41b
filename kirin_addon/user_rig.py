"""Kirin motion on the user's own armature, in the add-on (issue 19 §2): the bone map kept with the rig, and takes
baked onto its bones.

No algorithm here (DESIGN.md §1): the automatic map is :func:`kirin_core.motion.bone_map.auto_bone_map`, its checks
:func:`~kirin_core.motion.bone_map.bone_map_from_json` and :func:`~kirin_core.motion.bone_map.check_covers_legs`,
the retarget (foot locking on the rig's own legs) :func:`kirin_core.motion.retarget.clip_onto_rig`; the armature is
read, motion files are read and the keys are written by :mod:`.retarget_rig` (``armature_skeleton``,
``load_source_clips``, ``bake_rig_motion``).

The map lives on the armature's data (``Armature.kirin_bone_map``, :class:`kirin_addon.properties.KirinBoneMap`):
one row per Kirin joint with the user's bone ("" where the rig has none) and the automatic choice beside it, so it
is saved in the .blend with the rig and the panel can show what was corrected. Baking never touches the armature's
bones, rest pose, names or skin: it adds one action per take (tagged as a take of this armature, with the source clip
stored like every Kirin take), and a bad map or source is refused before anything is made.
"""
from __future__ import annotations

import re
from pathlib import Path

import bpy

from kirin_core.body.skeleton import JOINT_NAMES
from kirin_core.errors import KirinError
from kirin_core.motion import bone_map as _bm

from . import retarget_rig, takes

MOTION_FILE_SUFFIXES = retarget_rig.SOURCE_SUFFIXES


def rig_skeleton(arm, where: str = "the armature {!r}") -> "_bm.RigSkeleton":
    """The armature's bones as the bone mapper reads them (world rest heads/tails, deform flags); ``where`` names it
    in sentences (``{!r}``: the armature's name)."""
    return retarget_rig.armature_skeleton(arm, where.format(arm.name))


def automatic_map(arm) -> "_bm.BoneMap":
    """The automatic map of the armature (one sentence for a non-quadruped or a rig whose legs cannot be found)."""
    return _bm.auto_bone_map(rig_skeleton(arm, "The armature {!r}"))


def has_bone_map(arm) -> bool:
    return arm is not None and len(arm.data.kirin_bone_map.joints) == len(JOINT_NAMES)


def store_bone_map(arm, bmap: "_bm.BoneMap", automatic: "_bm.BoneMap | None" = None) -> None:
    """Write ``bmap`` onto the armature's data: one row per Kirin joint (joint, bone or "", the automatic bone)."""
    automatic = automatic or bmap
    rows = arm.data.kirin_bone_map.joints
    rows.clear()
    for joint in JOINT_NAMES:
        row = rows.add()
        row.name = row.joint = joint                 # (``name``: rows.get(joint), joints["LLeg1"])
        row.bone = bmap.joints.get(joint) or ""
        row.auto = automatic.joints.get(joint) or ""
    arm.data.kirin_bone_map.source = bmap.source


def map_bones(arm) -> "_bm.BoneMap":
    """Run the automatic map and store it with the rig (nothing is stored when it refuses)."""
    bmap = automatic_map(arm)
    store_bone_map(arm, bmap)
    return bmap


def stored_joints(arm) -> dict[str, str | None]:
    """The stored map as ``{joint: bone or None}``."""
    return {row.joint: (row.bone or None) for row in arm.data.kirin_bone_map.joints}


def stored_bone_map(arm, rig: "_bm.RigSkeleton | None" = None) -> "_bm.BoneMap":
    """The stored (possibly corrected) map, checked against the armature's bones and required to cover the legs."""
    if not has_bone_map(arm):
        raise KirinError(f"The armature {arm.name!r} has no bone map yet; press Map Bones first.")
    rig = rig or rig_skeleton(arm)
    where = f"The bone map of {arm.name!r}"
    bmap = _bm.bone_map_from_json(stored_joints(arm), rig, where=where)
    _bm.check_covers_legs(bmap, where)
    bmap.source = arm.data.kirin_bone_map.source or "auto"
    return bmap


def edited_joints(arm) -> list[str]:
    """The joints whose bone the user changed from the automatic choice."""
    return [row.joint for row in arm.data.kirin_bone_map.joints if row.bone != row.auto]


# ---- sources -------------------------------------------------------------------------------------------------
def take_source(name: str):
    """The source clip of a Kirin take (an action with its clip stored), one sentence otherwise."""
    action = bpy.data.actions.get(name) if name else None
    if action is None:
        raise KirinError(f"There is no take named {name!r}; choose a Kirin take to bake." if name else
                         "Choose a Kirin take (or a motion file) to bake.")
    clip = takes.take_clip(action)
    if clip is None:
        raise KirinError(f"The action {name!r} is not a Kirin take (it has no Kirin clip stored); choose a take "
                         f"Kirin made, or a motion file.")
    return clip


def file_sources(path: str | Path) -> list:
    """A motion file's clips (.npz, BVH, animated GLB/glTF/FBX/.blend, through
    :func:`kirin_addon.retarget_rig.load_source_clips`). A rigged file is imported only to be sampled: its objects
    and data are removed again and the scene's frames, frame rate, selection and active object put back."""
    if not str(path).strip():
        raise KirinError("Choose a motion file (.npz, .bvh, .glb, .gltf, .fbx or .blend) to bake.")
    path = Path(bpy.path.abspath(str(path)))
    try:
        return _file_sources(path)
    except KirinError as exc:             # (load_source_clips speaks of the CLI's SOURCE; here it is the motion file)
        msg = str(exc)
        raise KirinError("The motion file " + msg[len("SOURCE "):] if msg.startswith("SOURCE ") else msg) from None


def _file_sources(path: Path) -> list:
    from .import_mesh import remove_since, snapshot
    if path.suffix.lower() in (".npz", ".bvh"):
        return retarget_rig.load_source_clips(path)
    ctx = bpy.context
    scene, layer = ctx.scene, ctx.view_layer
    kept = (scene.frame_start, scene.frame_end, scene.frame_current, scene.render.fps, scene.render.fps_base)
    active, selected = layer.objects.active, [o for o in layer.objects if o.select_get()]
    snap = snapshot()
    taken = {a.name for a in bpy.data.actions}
    try:
        clips = retarget_rig.load_source_clips(path)
        for clip in clips:                # "Walk.001" only because the open file had a "Walk": the file's name
            m = re.fullmatch(r"(.+)\.\d{3}", clip.name or "")
            if m and m.group(1) in taken:
                clip.name = m.group(1)
        return clips
    finally:
        remove_since(snap)
        scene.frame_start, scene.frame_end = kept[0], kept[1]
        scene.render.fps, scene.render.fps_base = kept[3], kept[4]
        scene.frame_set(kept[2])
        for o in layer.objects:
            o.select_set(o in selected)
        layer.objects.active = active


# ---- baking --------------------------------------------------------------------------------------------------
def bake_onto_rig(arm, clips: list, names: list[str], lock: bool = True, in_place: bool = False,
                  frame_start: int = 1) -> list:
    """Each clip onto the armature's own bones with the stored map, one new action each (the first assigned);
    returns [(action, RigMotion)]. Every check (the map, the sources) happens before the first action is made."""
    from kirin_core.motion.resample import resample
    from kirin_core.motion.retarget import clip_onto_rig
    rig = rig_skeleton(arm)
    bmap = stored_bone_map(arm, rig)
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    motions = [clip_onto_rig(resample(clip, fps), rig, bmap, lock=lock, in_place=in_place) for clip in clips]
    out = []
    for clip, name, motion in zip(clips, names, motions):
        action = retarget_rig.bake_rig_motion(arm, motion, rig, name, frame_start=frame_start)
        action["kirin_take"] = True
        action["kirin_armature"] = arm.name
        action["kirin_user_rig"] = True
        action["kirin_prompt"] = clip.captions[0] if clip.captions else ""
        action["kirin_source"] = clip.source or clip.name or ""
        takes.store_clip(action, clip)
        action.use_fake_user = True
        out.append((action, motion))
    if out:
        takes.use_take(arm, out[0][0])
    return out
