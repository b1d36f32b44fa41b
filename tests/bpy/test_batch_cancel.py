"""Batch under stress (issue 20), with real subprocesses of ``python -m kirin_addon.batch``: SIGINT/SIGTERM on a
batch with 2 workers stops the workers within 2 s, writes report.json (what finished, the rest "cancelled") and
leaves no temporary file; SIGKILL of the parent stops its workers by themselves and the next run removes what was
left (only what holds Kirin's markers); re-running skips complete jobs; --resume writes only the missing takes and
the previous report is kept as report.prev.json; Unicode ids are kept."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ENV = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")


@pytest.fixture(scope="module")
def clips(tmp_path_factory, shipped_template):
    from kirin_core.motion.clip import MotionClip
    from kirin_core.motion.walk_cycle import walk_cycle
    d = tmp_path_factory.mktemp("clips")
    j = shipped_template.rest_joints(shipped_template.preset("dog"))
    for name, n in (("walk", 20), ("trot", 12)):
        r, t = walk_cycle(j, 1.0, n)
        MotionClip.from_matrices(n, r, t, j, name=name).save(d / f"{name}.npz")
    return d


def _jobs(folder: Path, clips: Path, n: int, extra: list[dict] = ()) -> Path:
    lines = [{"id": f"j{i:02d}", "preset": "dog", "motions": [str(clips / "walk.npz")]} for i in range(n)]
    p = folder / "jobs.jsonl"
    p.write_text("".join(json.dumps(j, ensure_ascii=False) + "\n" for j in [*lines, *extra]), encoding="utf-8")
    return p


def _start(jobs: Path, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "kirin_addon.batch", "--jobs", str(jobs), "--out", str(out),
                             *extra], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=ENV)


def _run(jobs: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "kirin_addon.batch", "--jobs", str(jobs), "--out", str(out),
                           *extra], capture_output=True, text=True, env=ENV, timeout=300)


def _children(pid: int) -> list[int]:
    kids = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                ppid = int((p / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            if ppid == pid:
                kids.append(int(p.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        return (Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]) not in ("Z", "X")
    except OSError:
        return False


def _wait_first_ok(proc: subprocess.Popen) -> list[str]:
    seen = []
    for line in proc.stdout:
        seen.append(line)
        if ": ok in" in line:
            return seen
    raise AssertionError("the batch ended before a job finished:\n" + "".join(seen[-40:]))


def _leftovers(out: Path) -> list[str]:
    return sorted(str(p.relative_to(out)) for p in out.rglob("*")
                  if p.name.startswith("kirin-batch-") or (p.is_file() and p.name.startswith(".")))


pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads worker pids from /proc")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_cancel_stops_workers_and_writes_the_report(sig, clips, tmp_path):
    jobs, out = _jobs(tmp_path, clips, 14), tmp_path / "out"
    proc = _start(jobs, out, "--workers", "2")
    _wait_first_ok(proc)
    workers = _children(proc.pid)
    assert len(workers) == 2, workers
    t0 = time.monotonic()
    proc.send_signal(sig)
    tail = proc.stdout.read()
    proc.wait(timeout=30)
    stopped = time.monotonic() - t0
    while any(_alive(w) for w in workers) and time.monotonic() - t0 < 5:
        time.sleep(0.02)
    gone = time.monotonic() - t0
    assert proc.returncode == 130, tail[-3000:]
    assert not [w for w in workers if _alive(w)], "a worker outlived the cancelled batch"
    assert stopped <= 3.0 and gone <= 3.0, (stopped, gone)            # target 2 s; slack for a loaded CI
    rep = json.loads((out / "report.json").read_text())
    assert rep["status"] == "cancelled" and len(rep["jobs"]) == 14
    st = [j["status"] for j in rep["jobs"]]
    assert set(st) <= {"ok", "cancelled"} and "cancelled" in st and "ok" in st
    assert rep["ok"] + rep["cancelled"] == 14
    for j in rep["jobs"]:                                 # a finished job's file is there, whole
        if j["status"] == "ok":
            assert len(j["outputs"]) == 1 and Path(j["outputs"][0]).read_bytes()[:4] == b"glTF"
    assert _leftovers(out) == []
    # the cancelled jobs wrote nothing (not even an empty folder)
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == sorted(j["id"] for j in rep["jobs"]
                                                                        if j["status"] == "ok")
    # --resume finishes the rest; the finished ones are skipped, the cancelled report is kept
    r = _run(jobs, out, "--workers", "2", "--resume")
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    rep2 = json.loads((out / "report.json").read_text())
    assert rep2["status"] == "complete" and rep2["failed"] == 0 and rep2["cancelled"] == 0
    assert rep2["skipped"] == rep["ok"] and rep2["ok"] == rep["cancelled"]
    assert json.loads((out / "report.prev.json").read_text())["status"] == "cancelled"


def test_killed_parent_workers_stop_and_next_run_cleans(clips, tmp_path):
    jobs, out = _jobs(tmp_path, clips, 14), tmp_path / "out"
    proc = _start(jobs, out, "--workers", "2")
    _wait_first_ok(proc)
    workers = _children(proc.pid)
    proc.kill()
    proc.wait()
    t0 = time.monotonic()
    while any(_alive(w) for w in workers) and time.monotonic() - t0 < 5:
        time.sleep(0.02)
    assert not [w for w in workers if _alive(w)] and time.monotonic() - t0 <= 2.0
    left = _leftovers(out)
    assert any(p.startswith("kirin-batch-") for p in left), left
    # what a killed export leaves: a zero-byte hidden temporary file with Kirin's marker; a user's own hidden file
    # and a user's folder named like ours but without the marker are not Kirin's and stay
    (out / "j13").mkdir(exist_ok=True)
    (out / "j13" / ".j13_walk.kirin-tmp-abcd1234.glb").write_bytes(b"")
    (out / "j13" / ".notes.glb").write_bytes(b"mine")
    (out / "kirin-batch-mine").mkdir()
    # a folder that is no job's of this run: another Kirin command may be writing there now, so only a marked
    # temporary file older than an hour goes
    (out / "elsewhere").mkdir()
    (out / "elsewhere" / ".x.kirin-tmp-fresh123.glb").write_bytes(b"")
    old = out / "elsewhere" / ".y.kirin-tmp-old12345.glb"
    old.write_bytes(b"")
    os.utime(old, (time.time() - 7200, time.time() - 7200))
    r = _run(jobs, out, "--workers", "2")
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "removed" in r.stdout
    assert _leftovers(out) == ["elsewhere/.x.kirin-tmp-fresh123.glb", "j13/.notes.glb", "kirin-batch-mine"]
    rep = json.loads((out / "report.json").read_text())
    assert {j["status"] for j in rep["jobs"]} <= {"ok", "skipped (exists)"} and rep["ok"] + rep["skipped"] == 14
    assert len([p for p in out.rglob("*.glb") if not p.name.startswith(".")]) == 14


def test_rerun_skips_resume_fills_and_keeps_reports(clips, tmp_path):
    extra = [{"id": "two", "preset": "dog", "motions": [str(clips / "walk.npz"), str(clips / "trot.npz")],
              "formats": ["glb", "fbx"]},
             {"id": "狼 ü-1", "preset": "wolf", "motions": [str(clips / "trot.npz")]}]
    jobs, out = _jobs(tmp_path, clips, 1, extra), tmp_path / "out"
    r = _run(jobs, out)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    first = json.loads((out / "report.json").read_text())
    assert (out / "狼 ü-1" / "狼 ü-1_trot.glb").is_file()                      # the id kept as written
    assert [j["id"] for j in first["jobs"]] == ["j00", "two", "狼 ü-1"]
    # a plain re-run: every job skipped, not failed; the first report is kept
    r = _run(jobs, out)
    assert r.returncode == 0 and "FAILED" not in r.stderr, r.stderr[-2000:]
    rep = json.loads((out / "report.json").read_text())
    assert [j["status"] for j in rep["jobs"]] == ["skipped (exists)"] * 3
    assert rep["jobs"][1]["takes"] == 2 and rep["jobs"][1]["from_previous_run"]      # merged from the first run
    assert json.loads((out / "report.prev.json").read_text()) == first
    # a job with only some of its files: failed (one sentence) without --resume …
    keep = out / "two" / "two_walk.glb"
    mtime = keep.stat().st_mtime_ns
    (out / "two" / "two_trot.fbx").unlink()
    r = _run(jobs, out)
    assert r.returncode == 1
    two = json.loads((out / "report.json").read_text())["jobs"][1]
    assert two["status"] == "failed" and "--resume" in two["error"] and "\n" not in two["error"]
    assert not (out / "two" / "two_trot.fbx").exists()
    # … and --resume writes only the missing one
    r = _run(jobs, out, "--resume")
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    two = json.loads((out / "report.json").read_text())["jobs"][1]
    assert two["status"] == "ok" and two["outputs"] == [str(out / "two" / "two_trot.fbx")]
    assert keep.stat().st_mtime_ns == mtime and (out / "two" / "two_trot.fbx").read_bytes().startswith(b"Kaydara")
    # --overwrite redoes everything; with --resume it is refused
    r = _run(jobs, out, "--overwrite", "--resume")
    assert r.returncode == 2 and "exclude each other" in r.stderr
    r = _run(jobs, out, "--overwrite")
    assert r.returncode == 0 and keep.stat().st_mtime_ns != mtime
    assert _leftovers(out) == []


def test_second_batch_on_the_same_folder_is_refused(clips, tmp_path):
    jobs, out = _jobs(tmp_path, clips, 10), tmp_path / "out"
    proc = _start(jobs, out, "--workers", "2")
    _wait_first_ok(proc)
    r = _run(jobs, out)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=30)
    assert r.returncode == 2 and "Another kirin batch is writing" in r.stderr, r.stderr


def test_a_job_whose_file_landed_as_the_batch_was_cancelled_is_reported_ok(clips, tmp_path):
    """The race a loaded machine showed: a worker stopped after its job's file was in place but before its record
    was written. The report then said "cancelled" while the folder held the finished file. The parent now mends such
    a record from what this run wrote (complete files modified since it started); older files do not count."""
    from kirin_addon import batch
    from kirin_addon.batch_workers import CANCELLED, OK, _record
    jobs_file, out = _jobs(tmp_path, clips, 2), tmp_path / "out"
    jobs = batch.read_jobs(jobs_file)
    started = time.time()
    landed = out / "j00" / "j00_walk.glb"
    landed.parent.mkdir(parents=True)
    landed.write_bytes(b"glTF" + bytes(60))                   # a whole file's header (written by rename)
    rec = batch._finished_anyway(jobs[0], _record(jobs[0], CANCELLED), out, tmp_path, started)
    assert rec["status"] == OK and rec["outputs"] == [str(landed)] and "cancelled" in rec["note"]
    # a file from before this run (an --overwrite run cancelled before reaching it) is not this job's doing
    old = out / "j01" / "j01_walk.glb"
    old.parent.mkdir(parents=True)
    old.write_bytes(b"glTF" + bytes(60))
    os.utime(old, (started - 60, started - 60))
    assert batch._finished_anyway(jobs[1], _record(jobs[1], CANCELLED), out, tmp_path, started)["status"] == CANCELLED
    # a record that is not cancelled is left alone
    assert batch._finished_anyway(jobs[0], _record(jobs[0], OK, outputs=[landed]), out, tmp_path, 0.0)["status"] == OK
