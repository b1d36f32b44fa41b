"""Takes: motion clips (generated, or read from our .npz / BVH files) put onto a Kirin armature as named actions.

The Blender side of the main job's motion half (DESIGN.md §8): load or generate clips through ``kirin_core``
(the ONNX run-time path, no torch), retarget them onto the armature's own skeleton
(:func:`kirin_core.motion.retarget.clip_onto_skeleton`), bake each into one action through
:func:`blender_io.bake_motion` (``foreach_set``; slotted actions on 4.4+). Each take is an action tagged with the
armature it belongs to, so the Takes panel lists, previews, renames, deletes and pushes them to the NLA.
Used by the operators, the batch entry and the demo alike.
"""
from __future__ import annotations

import threading
from pathlib import Path
from typing import Callable

import bpy
import numpy as np

from kirin_core.errors import KirinError
from kirin_core.pipeline import MOTION_SUFFIXES
from kirin_core.request import GenerationRequest

from . import blender_io


_generator = None
_generator_key = None
_generator_lock = threading.Lock()


def load_motion(path: str | Path):
    """A MotionClip from our clip ``.npz`` or a BVH file (:func:`kirin_core.pipeline.load_motion`)."""
    from kirin_core.pipeline import load_motion as pipeline_load_motion
    return pipeline_load_motion(path)


def model_settings() -> tuple[str | None, int | None]:
    """(denoiser path, threads) from the add-on preferences; (None, None) = the shipped model, all threads.
    Main thread only (reads Blender data)."""
    from .properties import preferences
    prefs = preferences()
    if prefs is None:
        return None, None
    model = None
    if prefs.model_folder.strip():
        model = str(Path(bpy.path.abspath(prefs.model_folder)) / "kirin_denoiser.onnx")
    return model, (prefs.threads or None)


def generator(model: str | None = None):
    """The loaded run-time generator (denoiser + encoders), kept while the model stays the same."""
    global _generator, _generator_key
    with _generator_lock:
        threads = None
        if model is None and threading.current_thread() is threading.main_thread():
            model, threads = model_settings()      # (workers get the path passed in from the main thread)
        key = (model, threads)
        if _generator is None or key != _generator_key:
            try:
                from kirin_core.diffusion import generate as gen_mod
            except ImportError as exc:
                raise KirinError(f"Generation is not available in this build ({exc}).") from None
            # (in the UI, onnxruntime's threads must not spin between calls: they starved Blender's event loop)
            _generator = gen_mod.Generator(model, threads, spin=bool(bpy.app.background))
            _generator_key = key
        return _generator


def generate_clips(request: GenerationRequest, say: Callable[[str], None] = print,
                   model: str | None = None) -> list:
    """A checked :class:`kirin_core.request.GenerationRequest` → ``request.variations`` MotionClips through the ONNX
    path (:func:`kirin_core.pipeline.generate`) with the cached :func:`generator`."""
    from kirin_core.pipeline import generate
    clips, _ = generate(request, generator(model), say=say, lock=False)      # locked once, on the rig (bake_take)
    return clips


def armature_skeleton(arm) -> np.ndarray:
    """(35, 3) the armature's zero-pose joints in the rig frame (for an auto-rigged asset, before the placement that
    :func:`blender_io.build_armature` applies into the bones): what a clip is retargeted and foot-locked on, in the
    frame :func:`blender_io.bake_motion` takes."""
    return blender_io.armature_zero_pose_joints(arm)


def bake_take(arm, clip, name: str, in_place: bool = False, loop: bool = False, frame_start: int = 1,
              prompt: str = "", source: str = "", foot_lock: bool = False):
    """Retarget ``clip`` onto ``arm`` (foot-locked on the rig's own skeleton when ``foot_lock``) and bake it as a new
    action (assigned); returns the action. The clip is re-timed onto the scene's whole frames first, so the lock
    runs on the frames that are keyed (locked at 20 fps and re-timed after, a gallop's swinging paws dipped 3.5 % of
    a body length under the floor at 24 fps)."""
    from kirin_core.motion.resample import onto_whole_frames_clip
    from kirin_core.motion.retarget import clip_onto_skeleton
    scene = bpy.context.scene
    timed = onto_whole_frames_clip(clip, scene.render.fps / scene.render.fps_base)
    rot, root = clip_onto_skeleton(timed, armature_skeleton(arm), in_place=in_place,
                                   lock=foot_lock)
    if loop and len(rot) > 2:
        # loopable: the last frame repeats the first pose (root travel kept, so engines can use root motion)
        rot = np.concatenate([rot, rot[:1]], 0)
        step = root[-1] - root[-2]
        root = np.concatenate([root, (root[-1] + step)[None]], 0)
        if in_place:
            root[-1] = root[0]
    action = blender_io.bake_motion(arm, rot, root, fps=timed.fps, action_name=name, frame_start=frame_start)
    action["kirin_take"] = True
    action["kirin_armature"] = arm.name
    action["kirin_loop"] = bool(loop)
    action["kirin_prompt"] = prompt or (clip.captions[0] if clip.captions else "")
    action["kirin_source"] = source or clip.source
    store_clip(action, clip)
    action.use_fake_user = True          # takes survive while not assigned (saved with the .blend)
    return action


def store_clip(action, clip) -> None:
    """Keep the take's source clip on its action (ID-property arrays, saved with the .blend), so the take can be
    re-done in part or joined to another later (:mod:`kirin_core.diffusion.direct` works on the clip's features)."""
    action["kirin_clip_fps"] = float(clip.fps)
    action["kirin_clip_rotations"] = np.asarray(clip.rotations, np.float32).ravel().tolist()
    action["kirin_clip_root"] = np.asarray(clip.root_translation, np.float32).ravel().tolist()
    action["kirin_clip_rest"] = np.asarray(clip.rest_joints, np.float32).ravel().tolist()
    for key in ("kirin_clip_contacts", "kirin_clip_paws"):
        if key in action:
            del action[key]
    if clip.contacts is not None:                 # the network's plants: a later bake locks with them again
        action["kirin_clip_contacts"] = np.asarray(clip.contacts, np.int32).ravel().tolist()
        if clip.paw_targets is not None:
            action["kirin_clip_paws"] = np.asarray(clip.paw_targets, np.float32).ravel().tolist()


def take_clip(action):
    """The source clip a take was baked from (:func:`store_clip`), or None for an action Kirin did not make."""
    if "kirin_clip_rotations" not in action:
        return None
    from kirin_core.motion.clip import MotionClip
    rot = np.asarray(action["kirin_clip_rotations"], np.float64).reshape(-1, 35, 4)
    root = np.asarray(action["kirin_clip_root"], np.float64).reshape(-1, 3)
    rest = np.asarray(action["kirin_clip_rest"], np.float64).reshape(35, 3)
    contacts = paws = None
    if "kirin_clip_contacts" in action:
        contacts = np.asarray(action["kirin_clip_contacts"], np.int32).reshape(-1, 4) > 0
        if "kirin_clip_paws" in action:
            paws = np.asarray(action["kirin_clip_paws"], np.float64).reshape(-1, 4, 3)
    return MotionClip(fps=float(action["kirin_clip_fps"]), rotations=rot, root_translation=root, rest_joints=rest,
                      captions=[str(action.get("kirin_prompt", ""))], source=str(action.get("kirin_source", "")),
                      name=action.name, contacts=contacts, paw_targets=paws)


def no_clip_reason(action) -> str:
    """Why a take cannot be re-done or joined: it has no stored source clip."""
    return (f"The take {action.name!r} has no source clip stored (made before this version of Kirin, or not by "
            "Kirin); generate it again to re-do or join it.")


def direct_take(arm, spec: dict, name: str, takes: dict | None = None, say: Callable[[str], None] = print,
                model: str | None = None, **bake):
    """Run a direct spec (:func:`kirin_core.diffusion.direct.direct`) and bake the clip as a new take; the spec may
    name existing takes (by action name, in ``takes``: {name: action}) as its clips — "join" and "redo" then work
    on the takes' own source clips."""
    from kirin_core.diffusion.direct import direct
    clips = {}
    for key, action in (takes or {}).items():
        clip = take_clip(action)
        if clip is None:
            raise KirinError(no_clip_reason(action))
        clips[key] = clip
    clip = direct(generator(model), spec, say=say, clips=clips, lock=False)    # locked once, by the bake
    return bake_take(arm, clip, name, prompt=spec.get("prompt", ""), source=clip.source, **bake)


def takes_of(arm) -> list:
    """The take actions made for ``arm`` (by name), in creation order."""
    if arm is None:
        return []
    return [a for a in bpy.data.actions if a.get("kirin_take") and a.get("kirin_armature") == arm.name]


def use_take(arm, action) -> None:
    """Make ``action`` the armature's active action (and the scene range its frames)."""
    if arm.animation_data is None:
        arm.animation_data_create()
    arm.animation_data.action = action
    if blender_io.SLOTTED_ACTIONS and len(action.slots):
        arm.animation_data.action_slot = action.slots[0]
    lo, hi = action.frame_range
    bpy.context.scene.frame_start, bpy.context.scene.frame_end = int(lo), int(np.ceil(hi))


def push_to_nla(arm, action):
    """Put ``action`` on a new NLA track of ``arm`` (a strip at its own frames); returns the track."""
    if arm.animation_data is None:
        arm.animation_data_create()
    track = arm.animation_data.nla_tracks.new()
    track.name = action.name
    strip = track.strips.new(action.name, int(action.frame_range[0]), action)
    if blender_io.SLOTTED_ACTIONS and len(action.slots) and hasattr(strip, "action_slot"):
        strip.action_slot = action.slots[0]
    if arm.animation_data.action == action:
        arm.animation_data.action = None
    return track


def delete_take(arm, action) -> None:
    if arm is not None and arm.animation_data is not None and arm.animation_data.action == action:
        arm.animation_data.action = None
    bpy.data.actions.remove(action)
