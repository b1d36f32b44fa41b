"""The template as a rigged mesh, built once (issue 21): Add Template, a batch job's ``preset`` and the demo all take
it from :func:`kirin_core.pipeline.template_asset`, and all three stand it on the floor (Add Template did not)."""
from __future__ import annotations

import json

import bpy
import numpy as np
import pytest

from kirin_core import pipeline


def _world_vertices(obj) -> np.ndarray:
    bpy.context.view_layer.update()
    co = np.empty(len(obj.data.vertices) * 3)
    obj.data.vertices.foreach_get("co", co)
    m = np.array(obj.matrix_world)
    return co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]


@pytest.fixture
def calls(monkeypatch):
    seen = []
    real = pipeline.template_asset

    def spy(*a, **k):
        seen.append(a[0] if a else k.get("preset"))
        return real(*a, **k)
    monkeypatch.setattr(pipeline, "template_asset", spy)
    return seen


def test_template_asset_stands_on_the_floor(shipped_template):
    for preset in (None, "dog", "horse", "cat"):
        a = pipeline.template_asset(preset)
        v = shipped_template.shaped_vertices(preset)
        lift = v[:, 2].min()
        assert a.vertices[:, 2].min() == 0.0 and a.name == f"Kirin_{preset or 'template'}"
        np.testing.assert_array_equal(a.joints, shipped_template.rest_joints(vertices=v) - [0.0, 0.0, lift])
        np.testing.assert_array_equal(a.vertices[:, :2], v[:, :2])


def test_add_template_stands_on_the_floor_at_the_cursor(shipped_template, calls):
    import kirin_addon
    kirin_addon.register()
    try:
        bpy.context.scene.cursor.location = (0.5, -1.0, 0.25)
        assert bpy.ops.kirin.add_template(preset="dog") == {"FINISHED"}
    finally:
        kirin_addon.unregister()
    mesh = next(o for o in bpy.context.scene.objects if o.type == "MESH")
    assert calls == ["dog"]
    assert abs(_world_vertices(mesh)[:, 2].min() - 0.25) < 1e-5


def test_a_batch_preset_job_stands_on_the_floor(shipped_template, calls, tmp_path):
    from kirin_addon import batch
    from kirin_core.motion.clip import MotionClip
    from kirin_core.motion.walk_cycle import walk_cycle
    j = shipped_template.rest_joints("dog")
    r, t = walk_cycle(j, 1.0, 20)
    MotionClip.from_matrices(20, r, t, j, name="walk").save(tmp_path / "walk.npz")
    job = json.loads(json.dumps({"id": "dog", "preset": "dog", "motions": ["walk.npz"], "formats": ["glb"]}))
    batch.check_job(job)
    rec = batch.run_job(job, tmp_path / "out", tmp_path, overwrite=False, say=lambda *a, **k: None)
    assert rec["status"] == batch.OK, rec
    mesh = next(o for o in bpy.context.scene.objects if o.type == "MESH")
    assert calls == ["dog"]
    assert abs(_world_vertices(mesh)[:, 2].min()) < 1e-5


def test_the_demo_asset_stands_on_the_floor(shipped_template, monkeypatch, tmp_path):
    from kirin_addon import demo
    seen, lows = [], []

    class Enough(Exception):
        pass

    def rig_object(mesh, model):                   # the asset as it goes into Auto-Rig; the rest is test_demo's
        lows.append(_world_vertices(mesh)[:, 2].min())
        raise Enough()
    real = demo.template_asset
    monkeypatch.setattr(demo, "template_asset", lambda *a, **k: seen.append(a[0]) or real(*a, **k))
    monkeypatch.setattr(demo.autorig, "rig_object", rig_object)
    with pytest.raises(Enough):
        demo.run_demo(tmp_path, seconds=1.0, render=False, verbose=False)
    assert seen == ["horse"] and abs(lows[0]) < 1e-5
