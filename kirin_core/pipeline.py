"""The main job's steps shared by every entry point (CLI, the add-on's operators and takes, batch, the demo).

DESIGN.md §1: one orchestration of mesh → rig → generate → retarget → clip that the CLI, the batch entry and the
operators all call. The Blender side only adds what needs Blender (import, armature, baking); the steps here are
bpy-free and torch-free:

* :func:`load_motion` — a MotionClip from our ``.npz`` or a BVH (retargeted onto the 35 joints);
* :func:`generate_clips` — prompt (+ image) → MotionClips through the ONNX run-time path, with every bad-input
  rule of ``kirin generate`` in one place (empty prompt and no image, guidance ≤ 0, variations < 1, lengths
  clamped to 1–10 s with a message, long prompts truncated with a message, a missing image);
* :func:`rig_mesh` and :func:`clip_onto_rig` — the auto-rig and the retarget of a clip onto a rig's skeleton.
"""
from __future__ import annotations

import math
import os
from typing import Callable

from .errors import KirinError

MOTION_SUFFIXES = (".npz", ".bvh")


def load_motion(path: str | os.PathLike):
    """A MotionClip from our clip ``.npz`` or a BVH file (a BVH whose skeleton does not cover our 35 joints is put on
    the template's rest skeleton)."""
    from .fileio import check_input_file
    p = check_input_file(path, "motion")
    suffix = p.suffix.lower()
    if suffix == ".npz":
        from .motion.clip import load_clip
        return load_clip(p)
    if suffix == ".bvh":
        from .motion import bvh
        try:
            return bvh.import_bvh(p)
        except KirinError:
            from .body.model import load_default_model
            return bvh.import_bvh(p, rest_joints=load_default_model().rest_joints(None))
    raise KirinError(f"{p.name} is not a motion file Kirin reads (.npz clip or .bvh).")


# Bounds of the numeric settings (issue 20: guidance 1e9 sent the root 45 km in 2 s, 1000 variations ran for minutes
# and gigabytes). Guidance far above the 1.5 the shipped model is tuned at only exaggerates; 16 variations is a
# generous batch for one request; seeds are numpy's 32-bit seeds; steps are the 1000 training steps at most.
MAX_GUIDANCE = 20.0
MAX_FLIGHT_GUIDANCE = 20.0
MAX_VARIATIONS = 16
MAX_SEED = 2 ** 32 - 1
MAX_STEPS = 1000


def _number(value, name: str, integer: bool = False) -> float:
    """``value`` as a finite number, or one sentence naming the setting."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise KirinError(f"The {name} must be a number; got {value!r}.") from None
    if not math.isfinite(v) or (integer and v != int(v)):
        raise KirinError(f"The {name} must be a finite {'whole ' if integer else ''}number; got {value!r}.")
    return v


def check_generation_inputs(prompt: str | None, image: str | os.PathLike | None = None,
                            guidance: float | None = None, variations: int = 1,
                            flight_guidance: float | None = None, seed: int | None = None,
                            steps: int | None = None) -> str:
    """The bad-input rules of generation, checked before any model is loaded; returns the normalised prompt."""
    if prompt is not None and not isinstance(prompt, str):
        raise KirinError(f"The prompt must be text, not {type(prompt).__name__}.")
    prompt = " ".join((prompt or "").split())
    if image:
        from .fileio import check_input_file
        check_input_file(image, "image")
    if not prompt and not image:
        raise KirinError("The prompt is empty and there is no image; give a prompt or an image of the animal.")
    if guidance is not None and not 0 < _number(guidance, "guidance scale") <= MAX_GUIDANCE:
        raise KirinError(f"The guidance scale must be above 0 and at most {MAX_GUIDANCE:g}; got {guidance}.")
    if flight_guidance is not None and not 0 <= _number(flight_guidance, "flight guidance") <= MAX_FLIGHT_GUIDANCE:
        raise KirinError(f"The flight guidance must be from 0 to {MAX_FLIGHT_GUIDANCE:g}; got {flight_guidance}.")
    if not 1 <= _number(variations, "number of variations", integer=True) <= MAX_VARIATIONS:
        raise KirinError(f"The number of variations must be from 1 to {MAX_VARIATIONS}; got {variations}.")
    if seed is not None and not 0 <= _number(seed, "seed", integer=True) <= MAX_SEED:
        raise KirinError(f"The seed must be a whole number from 0 to {MAX_SEED}; got {seed}.")
    if steps is not None and not 1 <= _number(steps, "number of sampling steps", integer=True) <= MAX_STEPS:
        raise KirinError(f"The number of sampling steps must be from 1 to {MAX_STEPS}; got {steps}.")
    return prompt


def generate_clips(generator, prompt: str | None, image: str | os.PathLike | None = None, seconds: float = 4.0,
                   seed: int = 0, guidance: float | None = None, variations: int = 1, steps: int | None = None,
                   skeleton="generated", say: Callable[[str], None] = print, lock: bool = True,
                   method: str | None = None, flight_guidance: float | None = None,
                   progress: Callable[[float, str], None] | None = None) -> tuple[list, object]:
    """Prompt (+ image) → ``variations`` MotionClips with a loaded :class:`kirin_core.diffusion.generate.Generator`,
    foot-locked unless ``lock`` is False (:mod:`kirin_core.motion.footlock`).

    ``progress(fraction, message)`` is called as the work advances: encoding the conditions (to 5 %), every
    denoising step (to 85 %), decoding each clip (to 100 %) — see :data:`GENERATE_STAGES`. It may raise to cancel.

    Returns (clips, conditions) — the conditions say which mode ran (text, image or text+image)."""
    from .diffusion.generate import clamp_seconds

    from .diffusion.prompt_animals import quadruped_prompt
    from .diffusion.prompt_limits import limited_prompt
    prompt = quadruped_prompt(check_generation_inputs(prompt, image, guidance, variations, flight_guidance, seed,
                                                      steps), say)
    prompt = limited_prompt(prompt, say)
    seconds = clamp_seconds(seconds, say)
    report = progress or (lambda f, m: None)
    (c0, c1), (s0, s1), (d0, d1) = GENERATE_STAGES.values()
    report(c0, "encoding the prompt" + (" and the image" if image else ""))
    cond = generator.conditions(prompt, image or None, say)
    report(c1, "sampling motion")
    feats = generator.features(cond, seconds, seed=int(seed), guidance=guidance, variations=int(variations),
                               steps=steps, method=method, flight_guidance=flight_guidance,
                               progress=lambda i, n: report(s0 + (s1 - s0) * i / n, f"sampling step {i}/{n}"))
    report(d0, "decoding the motion")
    clips = generator.clips(feats, skeleton, prompt=prompt, lock=lock,
                            progress=lambda k, n: report(d0 + (d1 - d0) * k / n, f"decoded take {k}/{n}"))
    return clips, cond


# The share of :func:`generate_clips`' progress each stage spans. Measured with the shipped model, one thread, 6 s and
# 2 variations: encoding 0.03 s, 50 sampling steps 2.5 s (0.04–0.11 s each), decoding + foot lock 0.46 s.
GENERATE_STAGES = {"encode": (0.0, 0.05), "sample": (0.05, 0.85), "decode": (0.85, 1.0)}


def rig_mesh(mesh, model=None, **kwargs):
    """Auto-rig a checked mesh (:mod:`kirin_core.rig.autorig`) with the shipped template by default."""
    from .rig.autorig import rig_mesh as _rig
    if model is None:
        from .body.model import load_default_model
        model = load_default_model()
    return _rig(mesh, model, **kwargs)


def clip_onto_rig(clip, rest_joints, in_place: bool = False):
    """Local rotations and root translation of ``clip`` on a skeleton (leg-length-scaled root motion)."""
    from .motion.retarget import clip_onto_skeleton
    return clip_onto_skeleton(clip, rest_joints, in_place=in_place)
