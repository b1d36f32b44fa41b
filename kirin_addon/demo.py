"""`kirin demo`: the most complete real job that exists today, through the PyPI ``bpy`` module (or ``blender -b``).

The main job on shipped defaults: the bundled asset is the shipped template's mesh (``models/kirin_quadruped.npz``)
under a species preset, which is auto-rigged like any user mesh (fit, skin transfer, 35-bone armature at the fitted
bind pose); a motion is generated from a default prompt when the denoiser is shipped (else the built-in walk cycle,
said so), its root travel scaled to the fitted legs, baked as one action; then it exports ``OUT/kirin_demo.glb`` (skinned,
animated, 4 influences, Y-up by the exporter) and ``OUT/kirin_demo.fbx`` (no leaf bones, baked), renders
``OUT/kirin_demo.png`` (Cycles CPU, small), then re-imports both files into an empty scene and prints what the GLB
holds. Outputs are written atomically; existing ones are refused unless ``--overwrite``.
"""
from __future__ import annotations

import time
from pathlib import Path

import bpy
import numpy as np

from kirin_core import fileio as _fileio
from kirin_core.body import model as _model
from kirin_core.errors import KirinError
from kirin_core.motion import walk_cycle as _walk
from kirin_core.motion.clip import MotionClip
from kirin_core.pipeline import template_asset

from . import autorig, blender_io, render_utils, takes
from .export import export_fbx, export_glb, inspect_fbx, inspect_glb


DEFAULT_PRESETS = ("horse", "dog", "cow")
GLB_NAME = "kirin_demo.glb"
PNG_NAME = "kirin_demo.png"
FBX_NAME = "kirin_demo.fbx"
DEFAULT_PROMPT = "a horse walks forward"
FPS = 20


def _pick_preset(model, preset: str | None) -> str | None:
    if preset:
        model.preset(preset)                    # raises a clear KirinError if unknown
        return preset
    names = {n.lower(): n for n in model.presets}
    for p in DEFAULT_PRESETS:
        if p in names:
            return names[p]
    return None


def run_demo(out_dir: str | Path = "out", seconds: float = 4.0, overwrite: bool = False, model=None,
             preset: str | None = None, render: bool = True, resolution=(480, 320), samples: int = 16,
             verbose: bool = True) -> dict:
    """The demo job; returns the paths written and the re-import check."""
    t0 = time.perf_counter()
    say = print if verbose else (lambda *a, **k: None)
    if not seconds > 0:
        raise KirinError(f"--seconds must be positive, got {seconds}.")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise KirinError(f"The output {out} is a file; --out takes a folder.")
    out.mkdir(parents=True, exist_ok=True)
    glb, png, fbx = out / GLB_NAME, out / PNG_NAME, out / FBX_NAME
    for p in (glb, fbx, png) if render else (glb, fbx):
        _fileio.check_writable(p, overwrite)

    model = model if model is not None else _model.load_default_model()
    preset = _pick_preset(model, preset)
    asset = template_asset(preset, model)       # the shaped template, standing on z = 0
    verts, joints, name = asset.vertices, asset.joints, asset.name
    length = float(_model.body_length(joints))
    clip, motion = _motion(joints, seconds, say)
    say(f"kirin demo: {model.name} under preset {preset or '(mean shape)'}: {len(verts)} vertices, "
        f"body length {length:.2f} m; {motion}, {clip.num_frames} frames at {FPS} fps.")

    blender_io.empty_scene(fps=FPS)
    scene = bpy.context.scene
    # The bundled asset (the template's mesh under the preset) goes through Auto-Rig like any user mesh: fit, skin
    # transfer, armature at the fitted bind pose. The take goes on as every take does (takes.bake_take: retargeted
    # onto the armature's own skeleton, the root travel scaled to its legs, foot-locked there).
    mesh = blender_io.mesh_object_from_arrays(name, verts, asset.faces)
    t_rig = time.perf_counter()
    arm, rig = autorig.rig_object(mesh, model)
    say(f"  auto-rigged {name}: fit residual {100 * rig.fit.residual:.2f} % of body length, confidence "
        f"{rig.fit.confidence:.2f} ({time.perf_counter() - t_rig:.1f} s)")
    render_utils.assign_material(mesh, render_utils.material("Kirin_coat", (0.42, 0.27, 0.15), roughness=0.7))
    action = takes.bake_take(arm, clip, f"{name}_walk", foot_lock=True)
    export_glb(glb, overwrite, objects=[arm, mesh])
    say(f"  wrote {glb} ({glb.stat().st_size / 1e6:.2f} MB; action {action.name!r}, frames "
        f"{scene.frame_start}–{scene.frame_end})")
    export_fbx(fbx, overwrite, objects=[arm, mesh])
    say(f"  wrote {fbx} ({fbx.stat().st_size / 1e6:.2f} MB; no leaf bones, baked)")

    if render:
        frame = scene.frame_start + (scene.frame_end - scene.frame_start) // 2
        posed = blender_io.evaluated_vertices(mesh, frame)
        render_utils.setup_cycles(scene, *resolution, samples=samples)
        centre = posed.mean(0)
        g = render_utils.add_ground(max(20.0, 20 * length))
        g.location = (centre[0], centre[1], 0.0)
        render_utils.add_sun()
        render_utils.frame_camera(posed, view_dir=(1.0, -0.6, 0.35))
        render_utils.render_to(png, overwrite)
        say(f"  wrote {png} ({resolution[0]}×{resolution[1]}, Cycles CPU, {samples} samples, frame {frame})")

    fbx_info = inspect_fbx(fbx)
    if fbx_info["bones"] != len(blender_io.JOINT_NAMES):
        raise KirinError(f"The exported {fbx} did not re-import with 35 bones.")
    info = inspect_glb(glb)
    say(f"  re-imported {glb.name}: {info['armatures']} armature, {info['bones']} bones, {info['meshes']} skinned mesh "
        f"with {info['vertex_groups']} vertex groups, actions {info['actions']}, {info['frames']} frames")
    if info["bones"] != len(blender_io.JOINT_NAMES) or info["frames"] < 2:
        raise KirinError(f"The exported {glb} did not re-import as a 35-bone animated armature.")
    say(f"kirin demo: done in {time.perf_counter() - t0:.1f} s — {glb}, {fbx}" + (f" and {png}" if render else ""))
    return {"glb": glb, "fbx": fbx, "png": png if render else None, "check": info, "fbx_check": fbx_info,
            "preset": preset, "motion": motion}


def _motion(joints, seconds: float, say) -> tuple[MotionClip, str]:
    """The demo's motion at :data:`FPS`: generated from the default prompt when the denoiser is shipped, else the
    walk cycle on ``joints``."""
    from kirin_core.motion.resample import resample
    from kirin_core.pipeline import clamp_seconds
    from kirin_core.request import GenerationRequest
    try:
        request = GenerationRequest(prompt=DEFAULT_PROMPT, seconds=clamp_seconds(seconds, say=lambda m: None))
        clip = takes.generate_clips(request, say=lambda m: None)[0]
    except KirinError as exc:
        say(f"kirin demo: generation unavailable ({exc}); using the built-in walk cycle.")
        rot, root = _walk.walk_cycle(joints, seconds, fps=FPS)
        return MotionClip.from_matrices(FPS, rot, root, joints, name="walk cycle"), "walk cycle"
    return (clip if clip.fps == FPS else resample(clip, FPS)), f"generated from {DEFAULT_PROMPT!r}"


def cli_demo(args) -> int:
    out = Path(getattr(args, "out", "out"))
    if not getattr(args, "overwrite", False):
        for name in (GLB_NAME, FBX_NAME, PNG_NAME):
            if (out / name).exists():
                raise KirinError(f"{out / name} already exists; pass --overwrite to replace it.")
    run_demo(out_dir=getattr(args, "out", "out"), seconds=float(getattr(args, "seconds", 4.0)),
             overwrite=bool(getattr(args, "overwrite", False)))
    return 0
