"""The floor at the scene's rate (issue 18 §4): a generated gallop baked by ``bake_take`` with Foot Lock in a 24-fps
scene keeps the animal's lowest point on the floor it stood on at every keyed frame — the clip is re-timed onto the
scene's frames before the lock (locked at 20 fps first, its swinging paws dipped 3.5 % of a body length under)."""
from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np
import pytest

from kirin_addon import blender_io, takes

ROOT = Path(__file__).resolve().parents[2]


def test_a_gallop_baked_at_24_fps_stays_on_the_floor(shipped_template):
    if not (ROOT / "models" / "kirin_denoiser.onnx").exists():
        pytest.skip("the shipped denoiser is not in models/")
    from kirin_core.diffusion.generate import Generator
    from kirin_core.pipeline import generate_clips
    clip = generate_clips(Generator(threads=1), "A dog gallops forward.", None, 3.0, seed=0, say=lambda m: None,
                          lock=False)[0][0]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 24, 1.0
    model = shipped_template
    verts = model.shaped_vertices("dog")
    joints = model.rest_joints(vertices=verts)
    floor = verts[:, 2].min()
    verts, joints = verts - [0, 0, floor], joints - [0, 0, floor]
    arm, mesh = blender_io.rigged_mesh("Dog", verts, model.faces, model.weights, joints)
    action = takes.bake_take(arm, clip, "gallop", foot_lock=True)
    keys = sorted({int(k.co[0]) for k in blender_io.action_fcurves(action)[0].keyframe_points})
    assert len(keys) == int(np.floor((clip.num_frames - 1) * 24 / 20 + 0.5)) + 1
    height = float(np.ptp(verts[:, 2]))
    low = np.array([blender_io.evaluated_vertices(mesh, f)[:, 2].min() for f in keys[::2]]) / height
    assert low.min() > -0.01, (low.min(), keys[int(np.argmin(low)) * 2])      # within 1 % of its height
