"""Every animation of the seven shared Quaternius GLBs, retargeted onto Kirin's 35 joints as MotionClips (DESIGN.md §5.1).

Method (nothing is re-derived here: glTF reading is :mod:`kirin_core.gltf`, the asset frame, metres and THE bone map are
:mod:`kirin_core.data.quaternius`, the retargeter is :func:`kirin_core.motion.retarget.retarget_global_motion`, FK is
:mod:`kirin_core.body.kinematics`):

1. The glTF channels are sampled (the reader's linear/slerp/step interpolation between the keyframe times, 24 fps in
   the files) directly at our 20 fps frame times, and the node hierarchy gives every bone's world transform per frame,
   brought into Kirin's frame and metres with the same conversion :func:`~kirin_core.data.quaternius.load_asset` uses.
2. Each of our 35 rest joints (``quaternius.rest_joints``: bone heads, spine/tail polylines, paw and muzzle vertex
   centroids) is carried by one artist bone (:func:`carrier_bones`: the bone the bone map sends to that joint, or for the
   resampled spine/tail joints the artist bone whose segment holds the point, or the bone that deforms the paw or
   muzzle), so its animated position is that bone's world motion applied to its rest position. These 35 "virtual source
   joints" share our rest pose exactly, so onto the asset's own skeleton the shortest-arc alignment of the retargeter is
   the identity and the result reproduces the source's joint paths up to what our coarser tree cannot express (the
   shoulders and hips ride on the spine, the rig's shoulder bones are gone). Onto the template skeleton of the species'
   preset the same source goes through the rest-direction alignment and the leg-length scale.
   The alpaca's bind pose has its IK target bones (and the hoof pieces on their toe bones) off the ends of its leg
   chains, unlike the animations and the six other assets; :meth:`_AssetSource._consistent_ik_rest` moves them to
   their animated place first (its feet error was ~8 % of the leg length even standing, now < 0.5 % in Idle/Walk).
3. The clips are in place in the files (a treadmill). For the travelling clips (Walk, Gallop, Gallop_Jump) the body is
   moved forward at the speed of the stance feet's backward slide (median over the low, ground-touching frames), so the
   stance feet are planted on the ground in the result and the clip's root path says "forward".
4. Looped clips (Walk, Gallop, Idle, Idle_2, Idle_Headlow / Idle_2_HeadLow, Eating) are extended to a few cycles
   (:func:`loop_cycles`); when the file's last key is not the first pose again (the gallops end one key before the loop
   closes), the loop period is one key interval longer and the last key interpolates back to the first, so the joins
   are seamless. One-shot clips (Death, Jump_toIdle, Gallop_Jump, Attack*, HitReact*) are kept once.
5. Captions: six per clip, one per style of the paper's caption prompts, from a small table keyed by clip name
   (:mod:`.clip_captions`), with the species word (there was no shared caption module when this was written).

:func:`check_retarget` measures the agreement of foot and head paths (artist bone world positions vs our FK) per
species and clip; ``kirin data check-quaternius [--json]`` prints the table.

The package, by job: :mod:`.gltf_sampling` (step 1), :mod:`.asset_source` (steps 2–4: carriers, the asset source,
:class:`SourceMotion`), :mod:`.retargeting` (the MotionClips, :func:`quaternius_clips`), :mod:`.check` (the retarget
check and its table) and :mod:`.clip_captions` (step 5). The public names are re-exported here.
"""
from __future__ import annotations

from ..quaternius import SPECIES
from .asset_source import (CHECK_POINTS, FEET, FPS, LOOP_MAX_S, LOOP_TARGET_S, LOOPED, TRAVELLING, SourceMotion,
                           body_scale, carrier_bones, loop_cycles, stance_speed)
from .check import check_retarget, check_source, format_table
from .clip_captions import SPECIES_WORDS, captions_for
from .gltf_sampling import world_transforms
from .retargeting import (CATEGORY, LEG_CHAINS, LICENCE, SKELETONS, clip_from_source, clip_id, clip_names,
                          dataset_clips, quaternius_clips, retarget)

__all__ = ["CATEGORY", "CHECK_POINTS", "FEET", "FPS", "LEG_CHAINS", "LICENCE", "LOOPED", "LOOP_MAX_S", "LOOP_TARGET_S",
           "SKELETONS", "SPECIES", "SPECIES_WORDS", "SourceMotion", "TRAVELLING", "body_scale", "captions_for",
           "carrier_bones", "check_retarget", "check_source", "clip_from_source", "clip_id", "clip_names",
           "dataset_clips", "format_table", "loop_cycles", "quaternius_clips", "retarget", "stance_speed", "world_transforms"]
