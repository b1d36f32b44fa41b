"""`kirin retarget SOURCE --onto TARGET --out OUT`: Kirin motion on the user's own rig, any quadruped animation in.

The bpy side of :mod:`kirin_core.motion.retarget` / :mod:`kirin_core.motion.bone_map` (no algorithm here):

* TARGET (a rigged GLB/glTF/FBX, or a .blend with one armature) is imported into an empty scene; its armature
  becomes a :class:`~kirin_core.motion.bone_map.RigSkeleton` (world rest heads/tails, deform flags), which the
  automatic bone map — or the ``--map`` JSON the user edited — maps onto Kirin's 35 joints.
* SOURCE is a Kirin clip ``.npz``, a BVH of any skeleton (:func:`kirin_core.pipeline.load_motion`, automatic map),
  or a GLB/glTF/FBX/.blend with animations: each action is sampled frame by frame (pose-bone world matrices) and read
  into a Kirin clip on the source's own proportions with the same automatic map
  (:func:`kirin_core.motion.retarget.rig_motion_to_clip`).
* Each take is put on the target's bones by :func:`kirin_core.motion.retarget.clip_onto_rig` (foot locking on the
  target's legs) and keyed as one action (pose-bone quaternions and locations from
  :func:`~kirin_core.motion.retarget.rig_pose_basis`); the armature, bone names, rest pose, skin and meshes are left
  exactly as imported. The target file's own actions are removed (only the retargeted takes are exported).
* Export through :func:`kirin_addon.export.export_asset` (atomic; never overwriting without ``--overwrite``), then the
  bone map used is written beside it as ``OUT.bonemap.json`` (the stem of OUT + ``.bonemap.json``), which ``--map``
  accepts back after editing.

Bad input (a non-quadruped target, legs not found, a source without animation, a map that cannot cover the legs, an
existing output) ends with one sentence before anything is written.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import bpy
import numpy as np

from kirin_core import fileio as _fileio
from kirin_core.body import rotations as _rot
from kirin_core.errors import KirinError
from kirin_core.motion import bone_map as _bm
from kirin_core.motion import retarget as _rt

from . import blender_io, rigify_rig
from .blender_io import SLOTTED_ACTIONS
from .export import export_asset


RIG_SUFFIXES = (".glb", ".gltf", ".fbx", ".blend")
SOURCE_SUFFIXES = (".npz", ".bvh") + RIG_SUFFIXES


# ---- files in, armatures out ----------------------------------------------------------------------------------
def _input_file(path: str | Path, what: str, suffixes, kinds: str) -> tuple[Path, str]:
    """(path, lower-case suffix) of an input that exists and is one of ``suffixes`` (one sentence otherwise)."""
    path = Path(path)
    if not path.exists():
        raise KirinError(f"{what} {path} does not exist.")
    suffix = path.suffix.lower()
    if suffix not in suffixes:
        raise KirinError(f"{what} {path.name} is not {kinds}.")
    return path, suffix


def import_rig_file(path: str | Path, what: str = "TARGET"):
    """Import a rigged file into the (empty) scene; returns its one armature object (one sentence otherwise)."""
    path, suffix = _input_file(path, what, RIG_SUFFIXES, "a rigged GLB, glTF, FBX or .blend file")
    before = set(bpy.data.objects)
    try:
        if suffix in (".glb", ".gltf"):
            bpy.ops.import_scene.gltf(filepath=str(path))
        elif suffix == ".fbx":
            bpy.ops.import_scene.fbx(filepath=str(path), use_anim=True, ignore_leaf_bones=False,
                                     automatic_bone_orientation=False)
        else:
            with bpy.data.libraries.load(str(path), link=False) as (src, dst):
                dst.objects = list(src.objects)
            for obj in dst.objects:
                if obj is not None:
                    bpy.context.scene.collection.objects.link(obj)
    except RuntimeError as exc:
        raise KirinError(f"{what} {path.name} could not be read ({str(exc).strip().splitlines()[-1]}).") from None
    arms = [o for o in set(bpy.data.objects) - before if o.type == "ARMATURE"]
    if not arms:
        raise KirinError(f"{what} {path.name} has no armature, so it is not a rigged quadruped (rig a mesh with "
                         f"`kirin rig` first).")
    if len(arms) > 1:
        arms.sort(key=lambda o: -len(o.data.bones))
    return arms[0]


def armature_skeleton(arm, where: str) -> "_bm.RigSkeleton":
    """The armature's bones as a RigSkeleton in world space (Kirin's frame is Blender's: Z up); a generated Rigify
    rig's ``ORG-`` bones (:func:`kirin_addon.rigify_rig.org_skeleton`)."""
    if rigify_rig.is_generated_rigify(arm):
        return rigify_rig.org_skeleton(arm, where)
    bones = list(arm.data.bones)
    names = [b.name for b in bones]
    index = {n: i for i, n in enumerate(names)}
    parents = [index[b.parent.name] if b.parent else -1 for b in bones]
    mw = np.array(arm.matrix_world, dtype=np.float64)
    heads = np.array([b.head_local for b in bones], dtype=np.float64) @ mw[:3, :3].T + mw[:3, 3]
    tails = np.array([b.tail_local for b in bones], dtype=np.float64) @ mw[:3, :3].T + mw[:3, 3]
    return _bm.RigSkeleton(names, parents, heads, tails, deform=[b.use_deform for b in bones], where=where)


def rest_matrices(arm) -> np.ndarray:
    """(B, 4, 4) ``bone.matrix_local`` of every bone (armature space)."""
    buf = np.empty(len(arm.data.bones) * 16, dtype=np.float32)
    arm.data.bones.foreach_get("matrix_local", buf)
    return buf.reshape(-1, 4, 4).transpose(0, 2, 1).astype(np.float64)      # (foreach_get is column-major)


def _pose_matrices(arm) -> np.ndarray:
    buf = np.empty(len(arm.pose.bones) * 16, dtype=np.float32)
    arm.pose.bones.foreach_get("matrix", buf)
    return buf.reshape(-1, 4, 4).transpose(0, 2, 1).astype(np.float64)


def _actions_of(arm, skip=()) -> list:
    """The actions a file brought for this armature (the active one, its NLA strips, and any others), less ``skip``
    (what the open file held before the import: in the add-on a user's own actions are no source)."""
    out = []
    ad = arm.animation_data
    if ad is not None:
        if ad.action is not None:
            out.append(ad.action)
        for track in ad.nla_tracks:
            out.extend(s.action for s in track.strips if s.action is not None)
    out.extend(bpy.data.actions)
    seen, keep = set(), []
    for a in out:
        if a.name not in seen and a not in skip:
            seen.add(a.name)
            keep.append(a)
    return keep


def sample_actions(arm, names: list[str] | None = None,
                   skip=()) -> list[tuple[str, float, np.ndarray, np.ndarray]]:
    """Every action of the armature (less ``skip``) sampled at the scene's frames: (name, fps, world rotations
    (T, B, 3, 3), world heads (T, B, 3)). Pose-bone order equals bone order."""
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    mw = np.array(arm.matrix_world, dtype=np.float64)
    if arm.animation_data is None:
        arm.animation_data_create()
    ad = arm.animation_data
    for track in list(ad.nla_tracks):
        ad.nla_tracks.remove(track)
    out = []
    for action in _actions_of(arm, skip):
        if names and action.name not in names:
            continue
        start, end = (int(np.floor(action.frame_range[0])), int(np.ceil(action.frame_range[1])))
        if end <= start:
            continue
        ad.action = action
        if SLOTTED_ACTIONS and len(action.slots):
            ad.action_slot = action.slots[0]
        mats = []
        for f in range(start, end + 1):
            scene.frame_set(f)
            mats.append(mw @ _pose_matrices(arm))
        m = np.stack(mats)
        rot = m[..., :3, :3]
        u, _, vt = np.linalg.svd(rot)
        out.append((action.name, fps, u @ vt, m[..., :3, 3]))
    return out


# ---- sources -------------------------------------------------------------------------------------------------
def load_source_clips(path: str | Path, takes: list[str] | None = None) -> list:
    """SOURCE → Kirin clips (one per animation); one sentence for a source without animation. A clip ``.npz`` or a BVH
    is read by the one motion reader every entry point uses (:func:`kirin_core.pipeline.load_motion`: a BVH whose
    skeleton does not cover ours is put on the template's rest skeleton), named by its file where it has no name."""
    from kirin_core.pipeline import load_motion
    path, suffix = _input_file(path, "SOURCE", SOURCE_SUFFIXES,
                               "a Kirin clip (.npz), a BVH or an animated GLB/glTF/FBX/.blend")
    if suffix in (".npz", ".bvh"):
        clip = load_motion(path)
        if not clip.name:
            clip.name = path.stem
        clips = [clip]
    else:
        before = set(bpy.data.actions)
        arm = import_rig_file(path, "SOURCE")
        rig = armature_skeleton(arm, f"SOURCE {path.name}")
        sampled = sample_actions(arm, takes, skip=before)
        if not sampled:
            raise KirinError(f"SOURCE {path.name} has no animation{' named ' + ', '.join(takes) if takes else ''} "
                             f"to retarget.")
        bmap = _bm.auto_bone_map(rig)
        sel = np.array([arm.data.bones.find(n) for n in rig.names])       # the skeleton's bones (a Rigify rig's ORG-)
        rest_rot = rest_matrices(arm)[sel, :3, :3]
        mw = np.array(arm.matrix_world, dtype=np.float64)
        r_rot = mw[:3, :3] @ rest_rot
        u, _, vt = np.linalg.svd(r_rot)
        clips = [_rt.rig_motion_to_clip(rig, g_rot[:, sel], g_pos[:, sel], fps, bmap, u @ vt,
                                        where=f"SOURCE {path.name}", name=name)
                 for name, fps, g_rot, g_pos in sampled]
    if takes and suffix in (".npz", ".bvh"):
        clips = [c for c in clips if c.name in takes] or clips
    if any(c.num_frames < 2 for c in clips):
        raise KirinError(f"SOURCE {path.name} has no animation (a single frame).")
    return clips


# ---- baking onto the target ---------------------------------------------------------------------------------------
def rotation_channels(mode: str, quat: np.ndarray) -> tuple[str, np.ndarray]:
    """(pose-bone property, (T, n) values) that key the (T, 4) continuous quaternions of one bone in its own rotation
    mode: quaternions, axis-angle (angle, x, y, z), or Euler angles of that order unwrapped over time — so a studio
    rig's bones keep the rotation mode its controls and constraints were built for."""
    if mode == "QUATERNION":
        return "rotation_quaternion", quat
    if mode == "AXIS_ANGLE":
        aa = _rot.quat_to_axis_angle(quat)
        angle = np.linalg.norm(aa, axis=-1, keepdims=True)
        axis = np.where(angle > 1e-12, aa / np.maximum(angle, 1e-12), np.array([0.0, 1.0, 0.0]))
        return "rotation_axis_angle", np.concatenate([angle, axis], -1)
    return "rotation_euler", np.unwrap(_rot.quat_to_blender_euler(quat, mode), axis=0)


def bake_rig_motion(arm, motion, rig, name: str, frame_start: int = 0):
    """Key a RigMotion onto the armature as one new action (the rotation of every bone in the bone's own rotation
    mode, locations where a bone travels off its parent's frame); returns the action. The rig's bones are left as
    they were (no rotation mode changed). A generated Rigify rig is keyed on its controls
    (:func:`kirin_addon.rigify_rig.bake_onto_controls`)."""
    if rigify_rig.is_generated_rigify(arm):
        return rigify_rig.bake_onto_controls(arm, motion, rig, name, frame_start)
    loc, quat = _rt.rig_pose_basis(motion, rest_matrices(arm), rig.parents, np.array(arm.matrix_world))
    quat = blender_io.continuous_quaternions(quat)
    scale = max(float(np.linalg.norm(rig.heads.max(0) - rig.heads.min(0))), 1e-9)
    channels = []
    for b, bone in enumerate(arm.pose.bones):
        path = f'pose.bones["{bone.name}"]'
        prop, values = rotation_channels(bone.rotation_mode, quat[:, b])
        channels += [(bone.name, f"{path}.{prop}", c, values[:, c]) for c in range(values.shape[1])]
        if np.abs(loc[:, b]).max() > 1e-6 * scale:
            channels += [(bone.name, f"{path}.location", c, loc[:, b, c]) for c in range(3)]
    action, slot, fcurves, groups = blender_io.new_action(arm, name)
    blender_io.write_keys(fcurves, groups, channels, frame_start + np.arange(len(quat), dtype=np.float64))
    blender_io.assign_action(arm, action, slot)
    return action


def skinned_meshes(arm) -> list:
    """The meshes the armature deforms (Armature modifier or parenting)."""
    out = []
    for o in bpy.context.scene.objects:
        if o.type != "MESH":
            continue
        if any(m.type == "ARMATURE" and m.object == arm for m in o.modifiers) or (o.parent == arm and
                                                                                 len(o.vertex_groups)):
            out.append(o)
    return out


# ---- the command ---------------------------------------------------------------------------------------------
def map_path_for(out: Path) -> Path:
    """Where the bone map is written beside an output: ``horse.glb`` → ``horse.bonemap.json``."""
    return out.with_name(out.stem + ".bonemap.json")


def retarget_file(source: str | Path, onto: str | Path, out: str | Path, map_file: str | Path | None = None,
                  overwrite: bool = False, takes: list[str] | None = None, in_place: bool = False,
                  lock: bool = True, verbose: bool = True) -> dict:
    """SOURCE's takes on TARGET's own rig → OUT (GLB/FBX) + ``OUT.bonemap.json``; returns the report."""
    say = print if verbose else (lambda *a, **k: None)
    out = Path(out)
    fmt = out.suffix.lower().lstrip(".")
    if fmt not in ("glb", "fbx"):
        raise KirinError(f"--out must name a .glb or .fbx file, got {out.name}.")
    mpath = map_path_for(out)
    _fileio.check_writable(out, overwrite)
    _fileio.check_writable(mpath, overwrite)
    t0 = time.perf_counter()
    blender_io.empty_scene()
    clips = load_source_clips(source, takes)
    blender_io.empty_scene()
    arm = import_rig_file(onto, "TARGET")
    rig = armature_skeleton(arm, f"TARGET {Path(onto).name}")
    if map_file:
        bmap = _bm.read_bone_map(map_file, rig)
    else:
        bmap = _bm.auto_bone_map(rig)
    _bm.check_covers_legs(bmap, f"The bone map of TARGET {Path(onto).name}")
    scene = bpy.context.scene
    fps = clips[0].fps
    if abs(fps - round(fps)) < 1e-6:
        scene.render.fps, scene.render.fps_base = int(round(fps)), 1.0
    motions = []
    for clip in clips:
        motion = _rt.clip_onto_rig(clip, rig, bmap, lock=lock, in_place=in_place)
        motions.append((clip.name or Path(source).stem, motion))
    # only the retargeted takes leave: the target file's own actions go (not the rig, skin or meshes)
    for a in list(bpy.data.actions):
        bpy.data.actions.remove(a)
    if arm.animation_data is not None:
        for track in list(arm.animation_data.nla_tracks):
            arm.animation_data.nla_tracks.remove(track)
    takes_report = []
    used: set[str] = set()
    for name, motion in motions:
        label = name
        k = 2
        while label in used:
            label, k = f"{name}.{k}", k + 1
        used.add(label)
        action = bake_rig_motion(arm, motion, rig, label)
        action.use_fake_user = True
        leg = _rt.hip_to_paw_length(motion.kirin.rest_joints)
        slip_mean, slip_max = motion.foot_slip(rig)
        err = motion.pose_errors(rig)
        takes_report.append({"take": label, "frames": int(motion.rotations.shape[0]), "fps": motion.fps,
                             "contact_runs": motion.contact_runs(),
                             "foot_slip_mean_pct": round(100 * slip_mean / leg, 3),
                             "foot_slip_max_pct": round(100 * slip_max / leg, 3),
                             "pose_error_mean_pct": round(100 * float(err.mean()) / leg, 3),
                             "pose_error_max_pct": round(100 * float(err.max()) / leg, 3)})
    n_frames = max(t["frames"] for t in takes_report)
    scene.frame_start, scene.frame_end = 0, n_frames - 1
    arm.animation_data.action = bpy.data.actions[takes_report[0]["take"]]
    objects = [arm] + skinned_meshes(arm)
    written = export_asset(out, fmt=fmt, overwrite=overwrite, objects=objects)
    bmap.source = "file" if map_file else "auto"
    _bm.write_bone_map(bmap, mpath, overwrite=overwrite)
    report = {"source": str(source), "target": str(onto), "out": str(written), "bone_map": str(mpath),
              "bones": len(rig.names), "mapped_joints": len(bmap.mapped()),
              "unmapped_joints": [j for j in bmap.joints if not bmap.joints[j]],
              "takes": takes_report, "seconds": round(time.perf_counter() - t0, 2)}
    say(f"kirin retarget: {len(bmap.mapped())}/35 Kirin joints mapped onto {len(rig.names)} bones of "
        f"{Path(onto).name}; {len(takes_report)} take(s) → {written}")
    for t in takes_report:
        say(f"  {t['take']}: {t['frames']} frames, {t['contact_runs']} paw contacts, paw slip "
            f"{t['foot_slip_mean_pct']:.2f} % (max {t['foot_slip_max_pct']:.2f} %) of leg length, pose error "
            f"{t['pose_error_mean_pct']:.2f} % (max {t['pose_error_max_pct']:.2f} %) against Kirin's own rig")
    say(f"  bone map: {mpath}")
    return report


def cli_retarget(args) -> int:
    report = retarget_file(args.source, args.onto, args.out, map_file=args.map, overwrite=args.overwrite,
                           takes=args.take, in_place=args.in_place, lock=not args.no_foot_lock,
                           verbose=not args.json)
    if args.json:
        print(json.dumps(report, indent=2))
    return 0
