"""Directing takes in Blender (issue 23): a take keeps its source clip (saved with the .blend), so part of it can be
re-done and two takes joined, each as a new take baked on the rig; the rest of a re-done take is the same motion."""
from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np
import pytest

from kirin_addon import blender_io, takes
from kirin_core.request import GenerationRequest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def rig(shipped_template):
    if not (ROOT / "models" / "kirin_denoiser.onnx").exists():
        pytest.skip("the shipped denoiser is not in models/")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.fps = 20
    verts = shipped_template.shaped_vertices("husky")
    joints = shipped_template.rest_joints(vertices=verts)
    arm, mesh = blender_io.rigged_mesh("Dog", verts, shipped_template.faces, shipped_template.weights, joints)
    return arm, mesh


def _pose_track(arm, action, frames):
    takes.use_take(arm, action)
    out = []
    for f in frames:
        bpy.context.scene.frame_set(int(f))
        out.append([np.array(pb.matrix) for pb in arm.pose.bones])
    return np.array(out)


def test_redo_a_range_and_join_two_takes(rig, tmp_path):
    arm, mesh = rig
    walk = takes.generate_clips(GenerationRequest(prompt="A dog walks forward.", seconds=5.0, seed=1),
                                say=lambda m: None)[0]
    sit = takes.generate_clips(GenerationRequest(prompt="A dog sits down.", seconds=3.0, seed=2),
                               say=lambda m: None)[0]
    a = takes.bake_take(arm, walk, "walk")
    b = takes.bake_take(arm, sit, "sit")
    back = takes.take_clip(a)
    np.testing.assert_allclose(back.rotations, walk.rotations, atol=1e-6)
    np.testing.assert_allclose(back.root_translation, walk.root_translation, atol=1e-5)
    # the clip survives a save and a reload of the .blend
    path = tmp_path / "s.blend"
    name = arm.name
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    arm = bpy.data.objects[name]
    a, b = bpy.data.actions["walk"], bpy.data.actions["sit"]
    assert takes.take_clip(a).num_frames == walk.num_frames

    redo = takes.direct_take(arm, {"prompt": "A dog trots forward.", "seed": 5,
                                   "redo": {"clip": "walk", "from": 2.0, "to": 3.0}}, "walk_redo",
                             takes={"walk": a}, say=lambda m: None)
    assert redo.get("kirin_take") and redo.name in [t.name for t in takes.takes_of(arm)]
    early = np.arange(1, 30)                     # before 2 s − the ease: the same motion on the rig
    np.testing.assert_allclose(_pose_track(arm, redo, early), _pose_track(arm, a, early), atol=2e-3)
    mid = np.arange(45, 56)
    assert np.abs(_pose_track(arm, redo, mid) - _pose_track(arm, a, mid)).max() > 1e-2

    joined = takes.direct_take(arm, {"prompt": "The dog slows down and sits.", "seconds": 2.0,
                                     "join": {"first": "walk", "then": "sit"}}, "walk_then_sit",
                               takes={"walk": a, "sit": b}, say=lambda m: None)
    lo, hi = joined.frame_range
    assert int(hi - lo) + 1 == walk.num_frames + 40 + sit.num_frames
    from kirin_core.errors import KirinError
    bpy.data.actions["sit"].pop("kirin_clip_rotations")
    with pytest.raises(KirinError, match="no source clip"):
        takes.direct_take(arm, {"join": {"first": "walk", "then": "sit"}}, "x", takes={"walk": a, "sit": b})
