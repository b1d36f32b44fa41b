"""``kirin batch --ray`` (issue 19 §3) on a local Ray cluster started by the test (``ray start --head``, 2 CPUs): the
same jobs give the same report as the local run (the good ones ok with their files, the bad one failed alone in one
sentence); an address that does not answer is one sentence, exit 2, nothing written."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytest.importorskip("ray", reason="ray is not installed")


def _batch(jobs: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1", RAY_AUTH_MODE="disabled")
    return subprocess.run([sys.executable, "-m", "kirin_addon.batch", "--jobs", str(jobs), "--out", str(out), *extra],
                          capture_output=True, text=True, env=env, timeout=600)


@pytest.fixture(scope="module")
def cluster():
    from kirin_addon import batch_ray
    os.environ["RAY_AUTH_MODE"] = "disabled"
    try:
        address = batch_ray.start_local_cluster(cpus=2, port=6391)
    except (subprocess.SubprocessError, OSError) as exc:
        pytest.skip(f"cannot start a local Ray cluster here: {exc}")
    yield address
    batch_ray.stop_cluster()


@pytest.fixture
def jobs(tmp_path, shipped_template):
    from kirin_core.motion.clip import MotionClip
    from kirin_core.motion.walk_cycle import walk_cycle
    j = shipped_template.rest_joints(shipped_template.preset("dog"))
    r, t = walk_cycle(j, 1.0, 20)
    MotionClip.from_matrices(20, r, t, j, name="walk").save(tmp_path / "walk.npz")
    lines = [{"id": f"dog{i}", "preset": "dog", "motions": ["walk.npz"], "formats": ["glb", "fbx"]} for i in range(3)]
    lines.append({"id": "bad", "mesh": "missing.obj", "motions": ["walk.npz"]})
    (tmp_path / "jobs.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    return tmp_path / "jobs.jsonl"


def test_batch_on_a_ray_cluster_gives_the_local_report(cluster, jobs, tmp_path):
    r = _batch(jobs, tmp_path / "ray", "--ray", cluster)
    assert r.returncode == 1, r.stdout[-2000:] + r.stderr[-2000:]
    rep = json.loads((tmp_path / "ray" / "report.json").read_text())
    assert rep["ray"] == cluster and [j["id"] for j in rep["jobs"]] == ["dog0", "dog1", "dog2", "bad"]
    st = {j["id"]: j for j in rep["jobs"]}
    assert all(st[f"dog{i}"]["status"] == "ok" and len(st[f"dog{i}"]["outputs"]) == 2 for i in range(3))
    assert st["bad"]["status"] == "failed" and "missing.obj" in st["bad"]["error"]
    local = _batch(jobs, tmp_path / "local", "--workers", "2")
    loc = {j["id"]: j for j in json.loads((tmp_path / "local" / "report.json").read_text())["jobs"]}
    assert {k: v["status"] for k, v in st.items()} == {k: v["status"] for k, v in loc.items()}
    for i in range(3):
        a, b = (tmp_path / "ray" / f"dog{i}" / f"dog{i}_walk.glb"), (tmp_path / "local" / f"dog{i}" / f"dog{i}_walk.glb")
        assert a.stat().st_size == b.stat().st_size                        # the same file from either
    again = _batch(jobs, tmp_path / "ray", "--ray", cluster)                 # a re-run skips what exists
    assert all(j["status"] in ("skipped (exists)", "failed")
               for j in json.loads((tmp_path / "ray" / "report.json").read_text())["jobs"])
    assert again.returncode == 1


def test_a_ray_address_that_does_not_answer_is_one_sentence(jobs, tmp_path):
    r = _batch(jobs, tmp_path / "never", "--ray", "127.0.0.1:1")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "does not answer" in lines[0] and "no job was started" in lines[0]
    assert not (tmp_path / "never").exists()
    r = _batch(jobs, tmp_path / "never", "--ray", "nonsense")
    assert r.returncode == 2 and "HOST:PORT" in r.stderr
