"""Cancel in the real Blender 4.3 (issue 20): ``blender -b -P <extension>/batch.py -- --workers 2`` — two
``blender -b`` workers — stops on SIGINT within 2 s with the workers gone, report.json "cancelled" and nothing left;
after a SIGKILL of the parent the workers stop by themselves and the next run (``--resume``) removes the leftovers
and finishes. The runs happen inside the real-Blender root (tests/real/batch_cancel.py)."""
from __future__ import annotations

import json
import os
import subprocess

import pytest

from conftest import ROOT, TOOL, WORK, missing_wheels


@pytest.fixture(scope="module")
def clip():
    from kirin_core.body.model import load_default_model
    from kirin_core.motion.clip import MotionClip
    from kirin_core.motion.walk_cycle import walk_cycle
    m = load_default_model()
    j = m.rest_joints(None)
    r, t = walk_cycle(j, 1.0, 20)
    path = WORK / "cancel_walk.npz"
    MotionClip.from_matrices(20, r, t, j, name="walk").save(path, overwrite=True)
    return "/project/" + path.relative_to(ROOT).as_posix()


def _inside(kill: bool, folder: str, clip: str) -> dict:
    env = dict(os.environ)
    r = subprocess.run([str(TOOL), "sh", "--", f"KILL={int(kill)} python3 /project/tests/real/batch_cancel.py "
                        f"/project/build/real/{folder} {clip}"], cwd=ROOT, capture_output=True, text=True,
                       timeout=600, env=env)
    lines = {ln.split(" ", 1)[0]: json.loads(ln.split(" ", 1)[1]) for ln in r.stdout.splitlines()
             if ln.startswith(("RESULT ", "RESUME "))}
    assert set(lines) == {"RESULT", "RESUME"}, r.stdout[-3000:] + r.stderr[-3000:]
    assert "Traceback" not in r.stdout and "Traceback" not in r.stderr, r.stdout[-3000:]
    return lines


@pytest.mark.parametrize("kill", [False, True], ids=["SIGINT", "SIGKILL-parent"])
def test_real_blender_batch_cancel(installed, real_blender, clip, kill):
    assert installed["install"].returncode == 0
    res = _inside(kill, "cancel_kill" if kill else "cancel_int", clip)
    run, resume = res["RESULT"], res["RESUME"]
    assert len(run["workers"]) == 2 and run["alive"] == [] and run["workers_gone_s"] <= 3.0, run
    if kill:
        assert run["rc"] == -9 and any(p.startswith("kirin-batch-") for p in run["left"]), run
    else:
        assert run["rc"] == 130 and run["stop_s"] <= 3.0 and run["left"] == [], run
        assert run["status"] == "cancelled" and run["ok"] + run["cancelled"] == 14, run
    assert resume["rc"] == 0 and resume["status"] == "complete" and resume["failed"] == 0, resume
    assert resume["ok"] + resume["skipped"] == 14, resume
    left = [p for p in (WORK / ("cancel_kill" if kill else "cancel_int") / "out").rglob("*")
            if p.name.startswith("kirin-batch-") or (p.is_file() and p.name.startswith("."))]
    assert left == [], left
    # The batch empties the scene before each job without resetting the preferences (read_factory_settings did: the
    # extension was disabled and Blender removed its wheels, under the next process importing onnxruntime).
    assert missing_wheels() == [], missing_wheels()
