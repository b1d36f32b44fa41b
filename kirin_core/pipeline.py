"""The main job's steps shared by every entry point (CLI, the add-on's operators and takes, batch, the demo).

DESIGN.md §1: one orchestration of mesh → rig → generate → retarget → clip that the CLI, the batch entry and the
operators all call. The Blender side only adds what needs Blender (import, armature, baking); the steps here are
bpy-free and torch-free:

* :func:`template_asset` — the shipped template under a shape preset as a rigged mesh's arrays, standing on the
  floor (Add Template, a batch job's ``preset`` and the demo all build it here);
* :func:`load_motion` — a MotionClip from our ``.npz`` or a BVH (retargeted onto the 35 joints);
* :func:`generate` — a :class:`~kirin_core.request.GenerationRequest` (checked once, where the CLI, the batch or the
  operator made it) → MotionClips through the ONNX run-time path: the prompt's non-quadrupeds and over-the-limit
  speeds and turns rewritten (said so), the length clamped to :data:`MIN_SECONDS`–:data:`MAX_SECONDS` (said so),
  then encode → sample → decode; the generator is loaded on demand when none is given;
* :func:`generate_clips` — the same from loose arguments (it makes the request);
* :func:`cli_generate` — ``kirin generate``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .errors import KirinError, Note
from .request import (MAX_CANDIDATES, MAX_FLIGHT_GUIDANCE, MAX_FPS, MAX_GUIDANCE, MAX_SECONDS, MAX_SEED,
                      MAX_STEPS, MAX_VARIATIONS, MIN_SECONDS, GenerationRequest, check_fps, check_generation_inputs)

MOTION_SUFFIXES = (".npz", ".bvh")


@dataclass(frozen=True)
class TemplateAsset:
    """The template as a rigged mesh, in arrays: ``vertices`` (V, 3) and ``joints`` (35, 3) of the shaped template
    moved up or down so its lowest vertex is at z = 0 (the floor), ``faces`` (F, 3), LBS ``weights`` (V, 35)."""

    name: str
    preset: str | None
    vertices: np.ndarray
    faces: np.ndarray
    weights: np.ndarray
    joints: np.ndarray


def template_asset(preset: str | None = None, model=None) -> TemplateAsset:
    """The shipped template (or ``model``) under shape ``preset`` (None or "" = the mean shape) as a rigged mesh's
    arrays, standing on the floor; named ``Kirin_<preset>`` (``Kirin_template`` for the mean shape). An unknown
    preset is one sentence naming the known ones."""
    if model is None:
        from .body.model import load_default_model
        model = load_default_model()
    preset = (preset or "").strip() or None
    verts = model.shaped_vertices(model.preset(preset) if preset else None)
    joints = model.rest_joints(vertices=verts)
    lift = np.array([0.0, 0.0, float(verts[:, 2].min())])
    return TemplateAsset(name=f"Kirin_{preset or 'template'}", preset=preset, vertices=verts - lift,
                         faces=np.asarray(model.faces), weights=np.asarray(model.weights), joints=joints - lift)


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
            from .body.model import template_rest_joints
            return bvh.import_bvh(p, rest_joints=template_rest_joints(None))
    raise KirinError(f"{p.name} is not a motion file Kirin reads (.npz clip or .bvh).")


def clamp_seconds(seconds: float, say: Callable[[str], None] = print) -> float:
    """A finite length clamped to :data:`MIN_SECONDS`–:data:`MAX_SECONDS`, the change said in one sentence."""
    s = float(seconds)
    if s > MAX_SECONDS:
        say(f"kirin: {s:g} s is longer than the model's {MAX_SECONDS:g} s; generating {MAX_SECONDS:g} s.")
        return MAX_SECONDS
    if s < MIN_SECONDS:
        say(f"kirin: {s:g} s is shorter than {MIN_SECONDS:g} s; generating {MIN_SECONDS:g} s.")
        return MIN_SECONDS
    return s


def generate(request: GenerationRequest, generator=None, *, model: str | os.PathLike | None = None,
             skeleton="generated", say: Callable[[str], None] = print, lock: bool = True,
             progress: Callable[[float, str], None] | None = None,
             compose: bool = True, fps: float | None = None) -> tuple[list, object]:
    """A checked request → ``request.variations`` MotionClips with ``generator`` (a loaded
    :class:`kirin_core.diffusion.generate.Generator`; loaded from ``model`` when None), foot-locked unless ``lock``
    is False (:mod:`kirin_core.motion.footlock`). A prompt of actions one after another ("trots, then lies down")
    is sampled as one window per action, joined (:mod:`kirin_core.diffusion.prompt_sequence`), unless ``compose``
    is False. ``fps`` (None: the model's 20) is the written clips' frame rate: they are re-timed onto it and locked
    on its frames.

    ``progress(fraction, message)`` is called as the work advances: encoding the conditions (to 5 %), every
    denoising step (to 85 %), decoding each clip (to 100 %) — see :data:`GENERATE_STAGES`. It may raise to cancel.

    Returns (clips, conditions) — the conditions say which mode ran (text, image or text+image)."""
    from .diffusion.prompt_animals import quadruped_prompt
    from .diffusion.prompt_limits import limited_prompt
    from .diffusion.prompt_sequence import sequence_parts
    if generator is None:
        from .diffusion.generate import Generator
        generator = Generator(model)
    r = request
    prompt = limited_prompt(quadruped_prompt(r.prompt, say), say)
    seconds = clamp_seconds(r.seconds, say)
    report = progress or (lambda f, m: None)
    (c0, c1), (s0, s1), (d0, d1) = GENERATE_STAGES.values()
    report(c0, "encoding the prompt" + (" and the image" if r.image else ""))
    cond = generator.conditions(prompt, r.image, say)
    report(c1, "sampling motion")
    parts = sequence_parts(prompt, seconds) if compose else None
    if parts:                          # one action after another: a window each, joined (diffusion/prompt_sequence)
        say(Note(f"kirin: {len(parts)} actions one after another, {parts[0][1]:.1f} s each: "
                 + " / ".join(repr(p) for p, _ in parts)))
        from .diffusion.direct import sequence_features
        feats = sequence_features(generator, parts, seed=r.seed, image=r.image, guidance=r.guidance,
                                  say=say, variations=r.variations, steps=r.steps, method=r.method,
                                  flight_guidance=r.flight_guidance, candidates=r.candidates,
                                  progress=lambda d, n: report(s0 + (s1 - s0) * d / n, f"sampling action "
                                                               f"{min(int(d) + 1, n)}/{n}"))
    else:
        feats = generator.features(cond, seconds, seed=r.seed, guidance=r.guidance, variations=r.variations,
                                   steps=r.steps, method=r.method, flight_guidance=r.flight_guidance,
                                   candidates=r.candidates, say=say,
                                   progress=lambda i, n: report(s0 + (s1 - s0) * i / n, f"sampling step {i}/{n}"))
    report(d0, "decoding the motion")
    clips = generator.clips(feats, skeleton, prompt=prompt, lock=lock, fps=fps,
                            progress=lambda k, n: report(d0 + (d1 - d0) * k / n, f"decoded take {k}/{n}"))
    return clips, cond


def generate_clips(generator, prompt: str | None, image: str | os.PathLike | None = None, seconds: float = 4.0,
                   seed: int = 0, guidance: float | None = None, variations: int = 1, steps: int | None = None,
                   skeleton="generated", say: Callable[[str], None] = print, lock: bool = True,
                   method: str | None = None, flight_guidance: float | None = None,
                   progress: Callable[[float, str], None] | None = None,
                   compose: bool = True, candidates: int | None = None,
                   fps: float | None = None) -> tuple[list, object]:
    """:func:`generate` from loose arguments: makes the :class:`GenerationRequest` (its checks) and runs it."""
    request = GenerationRequest(prompt=prompt, image=image or None, seconds=seconds, seed=seed, guidance=guidance,
                                variations=variations, steps=steps, flight_guidance=flight_guidance, method=method,
                                candidates=candidates)
    return generate(request, generator, skeleton=skeleton, say=say, lock=lock, progress=progress, compose=compose,
                    fps=fps)


# The share of :func:`generate`'s progress each stage spans. Measured with the shipped model, one thread, 6 s and
# 2 variations: encoding 0.03 s, 50 sampling steps 2.5 s (0.04–0.11 s each), decoding + foot lock 0.46 s.
GENERATE_STAGES = {"encode": (0.0, 0.05), "sample": (0.05, 0.85), "decode": (0.85, 1.0)}


def cli_generate(args) -> int:
    """``kirin generate``: the request from the arguments (checked before anything loads), every output path checked,
    then the model loaded and the clips written."""
    import sys

    from .diffusion.generate import Generator, output_paths, save_clip
    from .fileio import check_writable

    def say(msg: str) -> None:
        print(msg, file=sys.stderr)
    request = GenerationRequest(prompt=args.prompt, image=args.image, seconds=args.seconds, seed=args.seed,
                                guidance=args.guidance, variations=args.variations, steps=args.steps,
                                flight_guidance=getattr(args, "flight_guidance", None),
                                method=getattr(args, "method", None), candidates=getattr(args, "candidates", None))
    fps = None if getattr(args, "fps", None) is None else check_fps(args.fps)
    paths = output_paths(args.out, request.variations)
    for p in paths:                    # every output checked before the model loads and minutes of sampling
        check_writable(p, args.overwrite, make_parents=True)
    clips, cond = generate(request, Generator(args.model), skeleton=args.skeleton, say=say,
                           lock=not args.no_foot_lock, compose=not getattr(args, "whole_prompt", False), fps=fps)
    for c, p in zip(clips, paths):
        p.parent.mkdir(parents=True, exist_ok=True)
        save_clip(c, p, args.overwrite)
    what = ", ".join(str(p) for p in paths)
    print(f"{what}: {len(clips)} clip(s) of {clips[0].duration:.2f} s ({cond.mode}, seed {request.seed}).")
    return 0


# (the request's bounds and check are re-exported: the batch schema and kirin_core.diffusion.direct read them here)
__all__ = ["GENERATE_STAGES", "MAX_CANDIDATES", "MAX_FLIGHT_GUIDANCE", "MAX_FPS", "MAX_GUIDANCE", "MAX_SECONDS",
           "MAX_SEED", "MAX_STEPS", "MAX_VARIATIONS", "MIN_SECONDS", "MOTION_SUFFIXES", "GenerationRequest",
           "TemplateAsset", "check_fps", "check_generation_inputs", "clamp_seconds", "cli_generate", "generate",
           "generate_clips", "load_motion", "template_asset"]
