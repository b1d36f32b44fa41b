"""``kirin batch --ray ADDRESS``: the same jobs, the same report, on a Ray cluster (issue 19 §3).

The jobs are dealt into one share per cluster CPU; each share is one Ray task (1 CPU) that starts one Blender worker
process on its node — exactly the worker the local ``--workers N`` starts (``python -m kirin_addon.batch --worker``
with the PyPI bpy, or ``blender -b -P <extension>/batch.py -- --worker``) — and returns that worker's records. So a
job's failure stays that job's (the worker records each job as it ends; a worker that dies fails only its unfinished
jobs, never the batch), outputs are written atomically by the worker itself, and the report is the local one.

What a studio needs: every node sees the jobs file's folder and ``--out`` at the same paths (a shared file system),
and has the worker program: ``--ray-worker`` names it (``blender`` on the nodes' PATH, a full path, or the Python
with the PyPI ``bpy`` and Kirin installed); by default it is what runs this batch. ``--ray auto`` joins the cluster
this machine belongs to (``ray start`` was run here), ``--ray HOST:PORT`` a cluster's head, ``--ray local`` starts a
private one on this machine. An address that does not answer is one sentence and no job is started.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SHARES_PER_CPU = 1
def _records_of(stream: Path) -> list[dict]:
    out = []
    try:
        for line in stream.read_text(encoding="utf-8").splitlines():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                pass
    except OSError:
        pass
    return out


def run_share(jobs: list[dict], command: list[str], env: dict) -> tuple[list[dict], int]:
    """On a node: one worker process on a share of the jobs; (the records it wrote, its exit code)."""
    tmp = Path(tempfile.mkdtemp(prefix="kirin-ray-"))
    try:
        jobs_file, stream = tmp / "jobs.jsonl", tmp / "records.jsonl"
        jobs_file.write_text("".join(json.dumps(j, ensure_ascii=False) + "\n" for j in jobs), encoding="utf-8")
        argv = [a.replace("{jobs}", str(jobs_file)).replace("{report}", str(stream)) for a in command]
        proc = subprocess.run(argv, env={**os.environ, **env}, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return _records_of(stream), proc.returncode
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def worker_command(batch, out: Path, base: Path, overwrite: bool, force: bool, resume: bool,
                   program: str | None = None) -> list[str]:
    """The worker's argv with ``{jobs}`` / ``{report}`` placeholders filled in on the node."""
    cmd = batch._worker_command(Path("{jobs}"), out, Path("{report}"), overwrite, force, resume)
    cmd[cmd.index("--base") + 1] = str(base)
    if program:
        name = Path(program).name.lower()
        if name.startswith("blender"):
            script = Path(__file__).resolve().parent / "batch.py"
            tail = cmd[cmd.index("--jobs"):]
            cmd = [program, "-b", "--python-exit-code", "1", "-P", str(script), "--", *tail]
        else:
            cmd = [program, *cmd[1:]] if cmd[0] == sys.executable else [program, "-m", "kirin_addon.batch",
                                                                        *cmd[cmd.index("--jobs"):]]
    return cmd


def connect(address: str, JobError=RuntimeError):
    """``ray`` connected to ``address`` ("auto", "local", "HOST:PORT"); ``JobError`` (the batch's) in one sentence
    otherwise."""
    try:
        import ray
    except ImportError:
        raise JobError("Ray is not installed in this Python; pip install ray==2.60.0 (or run without --ray).") \
            from None
    if ray.is_initialized():
        return ray
    # The task (run_share, stdlib only) travels by value, so the nodes' Ray workers need neither Kirin on their
    # path nor a runtime environment of their own: a task runs on the workers the cluster keeps started (with a
    # runtime_env carrying PYTHONPATH every batch waited for fresh ones; the worker process it starts gets its
    # PYTHONPATH from run_share's env).
    import ray.cloudpickle
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    kwargs = dict(include_dashboard=False, log_to_driver=False, ignore_reinit_error=True, configure_logging=False)
    if address not in ("auto", "local"):
        host, _, port = address.rpartition(":")
        if not host or not port.isdigit():
            raise JobError(f"--ray takes auto, local or HOST:PORT; got {address!r}.")
        import socket
        try:                                   # (Ray itself retries a dead address for minutes)
            socket.create_connection((host, int(port)), timeout=5.0).close()
        except OSError as exc:
            raise JobError(f"The Ray cluster at {address!r} does not answer ({exc.strerror or exc}); no job was "
                           "started.") from None
    try:
        if address == "local":
            ray.init(num_cpus=os.cpu_count() or 1, **kwargs)
        else:
            ray.init(address=address, **kwargs)
    except Exception as exc:  # noqa: BLE001 — Ray raises ConnectionError, RuntimeError, ValueError …
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise JobError(f"The Ray cluster at {address!r} does not answer ({first[:140]}); no job was started.") \
            from None
    return ray


def run_ray(batch, jobs: list[dict], out: Path, base: Path, overwrite: bool, force: bool, resume: bool, address: str,
            program: str | None = None, say=print) -> list[dict]:
    """The records of ``jobs`` run as Ray tasks. ``batch`` is the calling batch module (its cancel flag, records and
    worker command; it may be running as ``__main__``), whose report this feeds."""
    CANCEL, CANCELLED, FAILED, _record = batch.CANCEL, batch.CANCELLED, batch.FAILED, batch._record
    ray = connect(address, batch.JobError)
    try:
        # one thread per task as it holds one CPU (the local --workers N gives each worker its share the same way)
        env = {**{k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "KIRIN_THREADS")},
               "PYTHONPATH": os.pathsep.join(
            p for p in (str(Path(__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")) if p)}
        command = worker_command(batch, out, base, overwrite, force, resume, program)
        task = ray.remote(num_cpus=1, max_retries=0)(run_share)
        nodes = len([n for n in ray.nodes() if n.get("Alive")])
        cpus = max(int(ray.cluster_resources().get("CPU", 1)), 1)
        # SHARES_PER_CPU shares per CPU: one worker start (Blender + Kirin, about a second) serves several jobs, as
        # with --workers, and a slow share does not hold the others back (one task per job measured 4.4x local)
        n = min(len(jobs), SHARES_PER_CPU * cpus)
        say(f"kirin batch: {len(jobs)} job(s) on the Ray cluster at {address} ({nodes} node(s), {cpus} CPU(s), "
            f"{n} task(s))")
        shares = [[dict(j, _base=str(j.get("_base", base))) for j in jobs[k::n]] for k in range(n)]
        pending = {task.remote(share, command, env): share for share in shares}
        by_id: dict[str, dict] = {}
        while pending and not CANCEL.flag:
            done, _ = ray.wait(list(pending), num_returns=1, timeout=0.2)
            for ref in done:
                share = pending.pop(ref)
                try:
                    recs, code = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 — a task that died on its node
                    recs, code = [], f"{type(exc).__name__}"
                got = {r["id"]: r for r in recs}
                for job in share:
                    by_id[job["id"]] = got.get(job["id"]) or _record(
                        job, FAILED, f"its worker process died on the cluster (exit code {code}).")
        if CANCEL.flag:
            for ref, share in pending.items():
                ray.cancel(ref, force=True)
                for job in share:
                    by_id[job["id"]] = _record(job, CANCELLED)
        return [by_id[j["id"]] for j in jobs]
    finally:
        ray.shutdown()


def start_local_cluster(cpus: int = 2, port: int = 6389, timeout: float = 60.0) -> str:
    """``ray start --head`` on this machine (tests and trials); returns its address. Stop with :func:`stop_cluster`."""
    exe = Path(sys.executable).with_name("ray")
    subprocess.run([str(exe), "start", "--head", f"--num-cpus={cpus}", f"--port={port}", "--include-dashboard=false",
                    "--disable-usage-stats"], check=True, capture_output=True, text=True, timeout=timeout)
    return f"127.0.0.1:{port}"


def stop_cluster() -> None:
    exe = Path(sys.executable).with_name("ray")
    subprocess.run([str(exe), "stop", "--force"], capture_output=True, text=True, timeout=60)
    time.sleep(0.5)
