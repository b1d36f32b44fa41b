"""The batch entry (``python -m kirin_addon.batch``, the PyPI bpy module) in subprocesses: good jobs write atomic
GLB/FBX files, a corrupt mesh / a broken line / an unavailable generation fail alone with one sentence each,
report.json, exit code, --overwrite, --workers 2."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def jobs(tmp_path_factory, shipped_template):
    from kirin_core.motion.bvh import write_bvh
    from kirin_core.motion.clip import MotionClip
    from kirin_core.motion.walk_cycle import walk_cycle
    d = tmp_path_factory.mktemp("batch")
    j = shipped_template.rest_joints(shipped_template.preset("dog"))
    r, t = walk_cycle(j, 1.0, 20)
    clip = MotionClip.from_matrices(20, r, t, j, name="walk")
    clip.save(d / "walk.npz")
    write_bvh(clip, d / "trot.bvh")
    (d / "bad.obj").write_text("this is not a mesh\nf 9 9 9\n")
    lines = [json.dumps({"id": "horse", "preset": "horse", "motions": ["walk.npz", "trot.bvh"],
                         "formats": ["glb", "fbx"]}),
             json.dumps({"id": "corrupt", "mesh": "bad.obj", "motions": ["walk.npz"]}),
             '{"id": "broken" "preset": ',
             json.dumps({"id": "gen", "preset": "dog", "prompt": "a dog trots forward", "seconds": 2}),
             json.dumps({"id": "cow", "preset": "cow", "motions": ["walk.npz"], "engine": "godot", "loop": True})]
    (d / "jobs.jsonl").write_text("\n".join(lines) + "\n")
    return d


def _batch(jobs_dir: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "kirin_addon.batch", "--jobs", str(jobs_dir / "jobs.jsonl"),
                           "--out", str(out), *extra], capture_output=True, text=True, env=env, timeout=600)


def _generation_available() -> bool:
    return (ROOT / "models" / "kirin_denoiser.onnx").exists()


def test_batch_jobs_fail_alone(jobs, tmp_path):
    out = tmp_path / "out"
    r = _batch(jobs, out)
    assert r.returncode == 1, r.stdout[-3000:] + r.stderr[-3000:]
    rep = json.loads((out / "report.json").read_text())
    st = {j["id"]: j for j in rep["jobs"]}
    assert [j["id"] for j in rep["jobs"]] == ["horse", "corrupt", "line3", "gen", "cow"]
    assert st["horse"]["status"] == "ok" and len(st["horse"]["outputs"]) == 4
    assert st["cow"]["status"] == "ok"
    assert st["corrupt"]["status"] == "failed" and "bad.obj" in st["corrupt"]["error"]
    assert st["line3"]["status"] == "failed" and st["line3"]["error"].startswith("line 3 of jobs.jsonl")
    if not _generation_available():
        assert st["gen"]["status"] == "failed" and "denoiser" in st["gen"]["error"]
    for e in (st["corrupt"]["error"], st["line3"]["error"]):
        assert "\n" not in e and "Traceback" not in e
    assert "FAILED corrupt: " in r.stderr
    files = sorted(p.name for p in (out / "horse").iterdir())
    assert files == ["horse_trot.fbx", "horse_trot.glb", "horse_walk.fbx", "horse_walk.glb"]
    assert not [p for p in out.rglob(".*") if p.is_file()]                 # no temporary leftovers

    # existing outputs are never replaced without --overwrite: a job whose files are all there is skipped (not a
    # failure), and the first report is kept as report.prev.json …
    first = json.loads((out / "report.json").read_text())
    mtime = (out / "horse" / "horse_walk.glb").stat().st_mtime_ns
    r2 = _batch(jobs, out)
    rep2 = {j["id"]: j for j in json.loads((out / "report.json").read_text())["jobs"]}
    assert rep2["horse"]["status"] == "skipped (exists)" and len(rep2["horse"]["outputs"]) == 4
    assert rep2["corrupt"]["status"] == "failed"
    assert json.loads((out / "report.prev.json").read_text()) == first
    assert (out / "horse" / "horse_walk.glb").stat().st_mtime_ns == mtime
    # … and are with it
    r3 = _batch(jobs, out, "--overwrite")
    rep3 = {j["id"]: j for j in json.loads((out / "report.json").read_text())["jobs"]}
    assert rep3["horse"]["status"] == "ok"
    assert (out / "horse" / "horse_walk.glb").stat().st_mtime_ns != mtime


def test_batch_two_workers_same_report(jobs, tmp_path):
    out = tmp_path / "out"
    r = _batch(jobs, out, "--workers", "2")
    assert r.returncode == 1
    rep = json.loads((out / "report.json").read_text())
    assert rep["workers"] == 2
    assert [(j["id"], j["status"]) for j in rep["jobs"]][:3] == [("horse", "ok"), ("corrupt", "failed"),
                                                                 ("line3", "failed")]
    # horse: 2 takes as GLB + FBX, the motion-file job 1 GLB, and the prompt job 1 GLB when a denoiser is shipped
    n_glb = 3 + (1 if _generation_available() else 0)
    assert len(list(out.rglob("*.glb"))) == n_glb and len(list(out.rglob("*.fbx"))) == 2


def test_batch_bad_arguments(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-m", "kirin_addon.batch", "--jobs", str(tmp_path / "none.jsonl"),
                        "--out", str(tmp_path / "o")], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2 and "does not exist" in r.stderr


@pytest.mark.skipif(not _generation_available(), reason="needs the shipped denoiser")
def test_batch_flight_guidance_key(tmp_path):
    """``flight_guidance`` passes through a generation job (0 = off); a negative one fails that job alone."""
    lines = [json.dumps({"id": "off", "preset": "dog", "prompt": "a dog jumps over a log", "seconds": 1,
                         "flight_guidance": 0, "formats": ["glb"]}),
             json.dumps({"id": "neg", "preset": "dog", "prompt": "a dog jumps over a log", "seconds": 1,
                         "flight_guidance": -1, "formats": ["glb"]})]
    (tmp_path / "jobs.jsonl").write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    r = _batch(tmp_path, out)
    assert r.returncode == 1, r.stdout[-3000:] + r.stderr[-3000:]
    st = {j["id"]: j for j in json.loads((out / "report.json").read_text())["jobs"]}
    assert st["off"]["status"] == "ok" and len(st["off"]["outputs"]) == 1
    assert st["neg"]["status"] == "failed" and "\"flight_guidance\" must be from 0 to" in st["neg"]["error"]


def test_batch_direct_take_with_bone_names_and_ground_bone(tmp_path):
    """A job's "direct" spec (prompt segments joined) becomes its take "direct"; "bone_names" and "ground" reach the
    export; bad values fail that job alone."""
    if not _generation_available():
        pytest.skip("the shipped denoiser is not in models/")
    spec = {"segments": [{"prompt": "A dog trots forward.", "seconds": 3}, {"prompt": "The dog sits.", "seconds": 2}]}
    lines = [json.dumps({"id": "seq", "preset": "dog", "direct": spec, "bone_names": "unreal", "ground": "in_place",
                         "formats": ["glb"], "fps": 20}),
             json.dumps({"id": "badground", "preset": "dog", "direct": spec, "ground": "sideways"}),
             json.dumps({"id": "baddirect", "preset": "dog", "direct": {"path": [[0, 0]], "marks": []}}),
             json.dumps({"id": "both", "preset": "dog", "direct": spec, "prompt": "a dog"})]
    (tmp_path / "jobs.jsonl").write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    r = _batch(tmp_path, out)
    rep = {j["id"]: j for j in json.loads((out / "report.json").read_text())["jobs"]}
    assert rep["seq"]["status"] == "ok", rep["seq"]
    glb = out / "seq" / "seq_direct.glb"
    assert glb.exists() and json.loads((out / "seq" / "seq_direct.bonemap.json").read_text())["bones"]["LFoot"] \
        == "FrontFoot_l"
    import struct
    data = glb.read_bytes()
    doc = json.loads(data[20:20 + struct.unpack_from("<I", data, 12)[0]])
    names = {n.get("name") for n in doc["nodes"]}
    assert {"ground", "FrontFoot_l", "HindFoot_r"} <= names
    counts = [doc["accessors"][smp["input"]]["count"] for smp in doc["animations"][0]["samplers"]]
    assert len(doc["animations"]) == 1 and max(counts) == 100        # 3 s + 2 s at 20 fps, one take
    assert "ground" in rep["badground"]["error"] and rep["badground"]["status"] == "failed"
    assert "exactly one of" in rep["baddirect"]["error"]
    assert "one of" in rep["both"]["error"]
    assert r.returncode == 1
