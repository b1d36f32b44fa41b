"""Generate end to end through the add-on with a tiny denoiser trained here (12 steps on 24 synthetic clips, hash
text/image encoders): the Generate operator bakes one take per variation on the rig, and a batch job with a prompt
writes its files. Quality is meaningless; the plumbing (ONNX path, retarget, bake, takes, batch) is what is tested.
Needs torch for the tiny training (skipped without it)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import bpy
import pytest

import kirin_addon
from kirin_addon import blender_io, takes

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def tiny_denoiser(tmp_path_factory):
    pytest.importorskip("torch", reason="torch is needed to train the tiny test denoiser")
    from tiny_denoiser import make_tiny_denoiser
    return make_tiny_denoiser(tmp_path_factory.mktemp("tinyden"))


def test_generate_operator_bakes_takes(tiny_denoiser, shipped_template):
    kirin_addon.register()
    try:
        j = shipped_template.rest_joints(None)
        arm, mesh = blender_io.rigged_mesh("Kirin", shipped_template.v_template, shipped_template.faces,
                                           shipped_template.weights, j)
        bpy.context.view_layer.objects.active = mesh
        scene = bpy.context.scene
        scene.render.fps = 30
        p = scene.kirin
        from kirin_core.diffusion.sampler import FLIGHT_GUIDANCE
        assert p.jump_guidance == FLIGHT_GUIDANCE                  # the panel's default is the sampler's
        p.prompt, p.seconds, p.variations, p.seed, p.root_motion, p.loop = "a dog trots", 2.0, 2, 3, "IN_PLACE", True
        assert bpy.ops.kirin.generate(model=str(tiny_denoiser)) == {"FINISHED"}
        made = takes.takes_of(arm)
        assert [a.name for a in made] == ["dog_trots_s3_v1", "dog_trots_s3_v2"]          # words, seed, variation
        assert arm.animation_data.action == made[0]
        lo, hi = made[0].frame_range
        assert abs((hi - lo) - 2.0 * 30) <= 2                      # 2 s at the scene's 30 fps (+1 loop frame)
        assert made[0]["kirin_loop"] and made[0]["kirin_prompt"] == "a dog trots"
    finally:
        kirin_addon.unregister()


def test_batch_generation_job(tiny_denoiser, tmp_path):
    (tmp_path / "jobs.jsonl").write_text(json.dumps(
        {"id": "gen", "preset": "dog", "prompts": ["a dog trots", "a dog sits"], "seconds": 1.5,
         "model": str(tiny_denoiser), "formats": ["glb", "fbx"]}) + "\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-m", "kirin_addon.batch", "--jobs", str(tmp_path / "jobs.jsonl"),
                        "--out", str(tmp_path / "out")], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    rep = json.loads((tmp_path / "out" / "report.json").read_text())["jobs"][0]
    assert rep["status"] == "ok" and rep["takes"] == 2 and len(rep["outputs"]) == 4
