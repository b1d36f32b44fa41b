"""The batch's processes (:mod:`kirin_addon.batch`): job statuses and records, cancelling on SIGINT/SIGTERM (and when
the parent batch is gone), and ``--workers N``: the jobs split over N subprocesses, each in its own process group,
streaming its records; their reports merged. No bpy at import."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

OK, FAILED, SKIPPED, CANCELLED = "ok", "failed", "skipped (exists)", "cancelled"
TEMP_DIR_PREFIX = "kirin-batch-"
TEMP_DIR_MARKER = ".kirin-batch"               # the file inside every kirin-batch-* folder this module makes
REPORT, PREV_REPORT = "report.json", "report.prev.json"
STOP_GRACE_S = 1.5                             # SIGTERM → SIGKILL for a worker that has not stopped


# ---- cancel -------------------------------------------------------------------------------------------------------
class _Cancel:
    """SIGINT/SIGTERM → ``flag``; in a process that runs jobs itself the first signal also raises KeyboardInterrupt
    (so the job in progress unwinds through its ``finally`` clean-ups); later signals are ignored while the report
    is written (a bounded moment)."""
    def __init__(self):
        self.flag = False
        self.raise_now = False
        self.signum = None
        self.quiet = False          # a worker: once cancelled, its output is noise (Blender prints the interrupt
                                    # it caught inside an operator as a traceback); the batch reports the cancel

    def handler(self, signum, frame):
        if self.flag:
            return
        self.flag, self.signum = True, signum
        if self.quiet:
            try:
                null = os.open(os.devnull, os.O_WRONLY)
                os.dup2(null, 1)
                os.dup2(null, 2)
            except OSError:
                pass
        if self.raise_now:
            self.raise_now = False
            raise KeyboardInterrupt

    def install(self) -> dict:
        saved = {}
        for s in (signal.SIGINT, signal.SIGTERM):
            try:
                saved[s] = signal.signal(s, self.handler)
            except (ValueError, OSError):      # not the main thread (an embedding caller): leave signals alone
                pass
        return saved


CANCEL = _Cancel()


def _watch_parent(parent: int) -> None:
    """A worker stops (as if cancelled) when the batch that started it is gone — killed with SIGKILL, say."""
    def loop():
        while True:
            time.sleep(0.25)
            if os.getppid() != parent:
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(STOP_GRACE_S)       # still here (an operator swallowed the interrupt): stop for sure;
                os._exit(130)                  # the next run removes what this leaves

    threading.Thread(target=loop, name="kirin-batch-parent-watch", daemon=True).start()


def _record(job: dict, status: str, error: str | None = None, outputs=None) -> dict:
    return {"id": job["id"], "line": job.get("_line"), "status": status, "outputs": [str(p) for p in outputs or []],
            "error": error}


# ---- the workers ---------------------------------------------------------------------------------------------------
def _worker_command(jobs_file: Path, out: Path, report: Path, overwrite: bool, force: bool,
                    resume: bool) -> list[str]:
    import bpy
    args = ["--jobs", str(jobs_file), "--out", str(out), "--workers", "1", "--report", str(report),
            "--base", str(jobs_file.parent)]
    args += ["--overwrite"] * overwrite + ["--force"] * force + ["--resume"] * resume
    if bpy.app.binary_path and Path(bpy.app.binary_path).name.lower().startswith("blender"):
        script = Path(__file__).with_name("batch.py").resolve()      # the batch entry, run as Blender's script
        return [bpy.app.binary_path, "-b", "--python-exit-code", "1", "-P", str(script), "--",
                *args, "--worker"]
    return [sys.executable, "-m", f"{__package__}.batch", *args, "--worker"]


def _read_stream(path: Path) -> list[dict]:
    recs = []
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError:
        return recs
    for line in lines:
        try:
            recs.append(json.loads(line))
        except json.JSONDecodeError:          # the last line of a killed worker
            pass
    return recs


_KILL = getattr(signal, "SIGKILL", None)       # (Windows has none: Popen.kill there)


def _signal_group(proc: subprocess.Popen, sig) -> None:
    """``sig`` to the worker's process group (POSIX; the worker and anything it started), else to the worker."""
    try:
        if os.name == "posix" and sig is not None:
            os.killpg(proc.pid, sig)
        elif sig == signal.SIGTERM:
            proc.terminate()
        else:
            proc.kill()
    except (ProcessLookupError, PermissionError, OSError):
        pass


def run_parallel(jobs: list[dict], out: Path, base: Path, overwrite: bool, workers: int, force: bool = False,
                 resume: bool = False, lock_fd: int | None = None) -> list[dict]:
    """Split the jobs round-robin over ``workers`` subprocesses (each in its own process group, each streaming its
    records to a file as its jobs end); merge in job order. On cancel every worker's group gets SIGTERM, then SIGKILL
    after :data:`STOP_GRACE_S`; jobs without a record are ``cancelled``."""
    tmp = Path(tempfile.mkdtemp(prefix=TEMP_DIR_PREFIX, dir=out))
    procs = []
    try:
        (tmp / TEMP_DIR_MARKER).write_text(json.dumps({"pid": os.getpid(), "started": time.time()}))
        env = dict(os.environ)
        threads = str(max(1, (os.cpu_count() or 1) // workers))
        for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "KIRIN_THREADS"):
            env[k] = threads
        root = str(Path(__file__).resolve().parents[1])
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        env["KIRIN_BATCH_PARENT"] = str(os.getpid())
        popen_kw: dict = {"env": env}
        if os.name == "posix":
            popen_kw["start_new_session"] = True       # the terminal's Ctrl-C reaches the parent; it stops them
            if lock_fd is not None:
                popen_kw["pass_fds"] = (lock_fd,)      # the lock on DIR lives as long as any worker does
        else:
            popen_kw["creationflags"] = getattr(subprocess, "CREATE_NEW_PROCESS_GROUP", 0)
        for w in range(workers):
            if CANCEL.flag:
                break
            part = [dict(j, _base=str(j.get("_base", base))) for j in jobs[w::workers]]
            if not part:
                continue
            jf = tmp / f"jobs_{w}.jsonl"
            jf.write_text("".join(json.dumps(j, ensure_ascii=False) + "\n" for j in part), encoding="utf-8")
            rp = tmp / f"records_{w}.jsonl"
            procs.append((subprocess.Popen(_worker_command(jf, out, rp, overwrite, force, resume), **popen_kw),
                          rp, part))
        while not CANCEL.flag and any(p.poll() is None for p, _, _ in procs):
            time.sleep(0.05)
        if CANCEL.flag:
            for p, _, _ in procs:
                if p.poll() is None:
                    _signal_group(p, signal.SIGTERM)
            deadline = time.monotonic() + STOP_GRACE_S
            while time.monotonic() < deadline and any(p.poll() is None for p, _, _ in procs):
                time.sleep(0.05)
        for p, _, _ in procs:
            if p.poll() is None:
                _signal_group(p, _KILL)
            p.wait()
        records = []
        for p, rp, part in procs:
            got = {r["id"]: r for r in _read_stream(rp)}
            for j in part:
                if j["id"] in got:
                    records.append(got[j["id"]])
                elif CANCEL.flag:
                    records.append(_record(j, CANCELLED))
                else:
                    records.append(_record(j, FAILED, f"its worker process died (exit code {p.returncode})."))
        sent = {j["id"] for _, _, part in procs for j in part}
        records += [_record(j, CANCELLED) for j in jobs if j["id"] not in sent]
    finally:
        for p, _, _ in procs:
            if p.poll() is None:
                _signal_group(p, _KILL)
                p.wait()
        shutil.rmtree(tmp, ignore_errors=True)
    return records
