"""`kirin bench batch [--jobs 100] [--corrupt 0.1] [--workers 2] [--rounds 2] [--json] [--quick]`: the batch soak
benchmark (issue 20).

Runs the real batch command (``python -m kirin_addon.batch``, a subprocess) on ``--jobs`` tiny jobs (the shipped
template under the "dog" preset + a 1-second walk clip → one GLB each), a ``--corrupt`` share of them broken in
four ways (a random-bytes clip, a folder given as a clip, a schema error, a missing mesh), ``--rounds`` times into
the same output folder (``--overwrite`` from the second round). Every ``--sample`` seconds it reads the resident
memory (VmRSS, /proc) of the batch and of each worker process, and it timestamps each finished job from the batch's
output. Reported per round: wall time, peak memory (batch + workers), the workers' memory growth per job (least
squares over the samples after the first 10 % of the jobs, MB per job, and that slope times the jobs: "growth over
the run"), that exactly the corrupt jobs failed, and what stayed behind (``kirin-batch-*`` folders, hidden
temporary files, the output folder's size); over the rounds, the growth of the output folder and of the system
temp folder. Targets: no growth (≤ 5 MB over 100 jobs), exactly the corrupt jobs failed, nothing left behind.
Linux only (reads /proc).
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from kirin_core.errors import KirinError

ROOT = Path(__file__).resolve().parents[1]
JOB_LINE = re.compile(r"kirin batch: job (.+?): (ok|FAILED|cancelled|skipped)")


def _rss_mb(pid: int) -> float | None:
    try:
        for ln in Path(f"/proc/{pid}/status").read_text().splitlines():
            if ln.startswith("VmRSS:"):
                return int(ln.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        return None
    return None


def _descendants(pid: int) -> list[int]:
    kids: dict[int, list[int]] = {}
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                ppid = int((p / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            kids.setdefault(ppid, []).append(int(p.name))
    out, todo = [], [pid]
    while todo:
        for c in kids.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def make_jobs(folder: Path, n: int, corrupt: float) -> tuple[Path, set[str]]:
    """``n`` jobs in ``folder/jobs.jsonl``; returns the file and the ids of the corrupt ones."""
    from kirin_core.body.model import load_default_model
    from kirin_core.motion.clip import MotionClip
    from kirin_core.motion.walk_cycle import walk_cycle
    m = load_default_model()
    j = m.rest_joints(m.preset("dog"))
    r, t = walk_cycle(j, 1.0, 20)
    MotionClip.from_matrices(20, r, t, j, name="walk").save(folder / "walk.npz", overwrite=True)
    (folder / "rand.npz").write_bytes(os.urandom(2048))
    (folder / "a_folder.npz").mkdir(exist_ok=True)
    k = max(1, round(n * corrupt)) if corrupt > 0 else 0
    bad_at = {round(i * n / k) + n // (2 * k) for i in range(k)} if k else set()
    kinds = [{"motions": ["rand.npz"]}, {"motions": ["a_folder.npz"]}, {"motions": ["walk.npz"], "fps": 0},
             {"mesh": "no_such_mesh.glb", "motions": ["walk.npz"]}]
    lines, bad = [], set()
    for i in range(n):
        job = {"id": f"soak{i:03d}", "preset": "dog", "motions": ["walk.npz"]}
        if i in bad_at:
            kind = kinds[len(bad) % len(kinds)]
            job.update(kind)
            if "mesh" in kind:
                job.pop("preset")
            bad.add(job["id"])
        lines.append(json.dumps(job))
    p = folder / "jobs.jsonl"
    p.write_text("\n".join(lines) + "\n")
    return p, bad


def _dir_size(d: Path) -> int:
    return sum(p.stat().st_size for p in d.rglob("*") if p.is_file()) if d.exists() else 0


def _leftovers(out: Path) -> list[str]:
    return sorted(str(p.relative_to(out)) for p in out.rglob("*")
                  if p.name.startswith("kirin-batch-") or (p.is_file() and p.name.startswith(".")))


def _slope(xs: list[float], ys: list[float]) -> float:
    n = len(xs)
    if n < 3:
        return float("nan")
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx if sxx > 0 else float("nan")


def run_round(jobs: Path, out: Path, workers: int, overwrite: bool, sample_s: float, n_jobs: int) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    cmd = [sys.executable, "-m", "kirin_addon.batch", "--jobs", str(jobs), "--out", str(out), "--workers",
           str(workers)] + (["--overwrite"] if overwrite else [])
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    done: list[float] = []
    samples: list[tuple[float, int, float, dict]] = []       # (t, jobs done, batch MB, {worker pid: MB})
    stop = threading.Event()

    def sampler():
        while not stop.is_set():
            w = {k: _rss_mb(k) for k in _descendants(proc.pid)}
            p = _rss_mb(proc.pid)
            if p is not None:
                samples.append((time.monotonic() - t0, len(done), p, {k: v for k, v in w.items() if v}))
            stop.wait(sample_s)
    th = threading.Thread(target=sampler, daemon=True)
    th.start()
    tail = []
    for line in proc.stdout:
        if JOB_LINE.search(line):
            done.append(time.monotonic() - t0)
        tail.append(line)
        tail = tail[-50:]
    proc.wait()
    wall = time.monotonic() - t0
    stop.set()
    th.join()
    rep_path = out / "report.json"
    report = json.loads(rep_path.read_text()) if rep_path.exists() else {"jobs": []}
    # the steady part: after the first 10 % of the jobs, while every worker runs; each worker's memory against the
    # jobs finished (by all), the slopes summed = MB of growth per job of the batch
    n_w = max((len(s[3]) for s in samples), default=0)
    warm = [s for s in samples if s[1] >= max(2, n_jobs // 10) and len(s[3]) == n_w and n_w > 0]
    pids = sorted({k for s in warm for k in s[3]})
    slopes = [_slope([s[1] for s in warm if k in s[3]], [s[3][k] for s in warm if k in s[3]]) for k in pids]
    slope = sum(slopes) if slopes and all(x == x for x in slopes) else float("nan")
    tot = [sum(s[3].values()) for s in warm]
    return {"exit_code": proc.returncode, "wall_s": round(wall, 2),
            "peak_total_mb": round(max((s[2] + sum(s[3].values()) for s in samples), default=0.0), 1),
            "peak_workers_mb": round(max((sum(s[3].values()) for s in samples), default=0.0), 1),
            "peak_batch_mb": round(max((s[2] for s in samples), default=0.0), 1),
            "samples": len(samples),
            "steady_samples": len(warm),
            "workers_mb_steady_first_last": [round(tot[0], 1), round(tot[-1], 1)] if tot else None,
            "growth_mb_per_job": round(slope, 4) if slope == slope else None,
            "growth_mb_over_run": round(slope * n_jobs, 2) if slope == slope else None,
            "failed": sorted(j["id"] for j in report["jobs"] if j["status"] == "failed"),
            "ok": sum(j["status"] == "ok" for j in report["jobs"]),
            "leftovers": _leftovers(out), "out_mb": round(_dir_size(out) / 2 ** 20, 2),
            "tail": "".join(tail[-5:]) if proc.returncode not in (0, 1) else ""}


def bench_batch(n_jobs: int = 100, corrupt: float = 0.1, workers: int = 2, rounds: int = 2,
                sample_s: float = 1.0) -> dict:
    tmp_root = Path(tempfile.gettempdir())
    before_tmp = {p.name for p in tmp_root.iterdir()}
    with tempfile.TemporaryDirectory(prefix="kirin-soak-") as d:
        d = Path(d)
        jobs, bad = make_jobs(d, n_jobs, corrupt)
        out = d / "out"
        runs = [run_round(jobs, out, workers, r > 0, sample_s, n_jobs) for r in range(rounds)]
        for r in runs:
            r["exactly_the_corrupt_failed"] = set(r["failed"]) == bad
        res = {"jobs": n_jobs, "corrupt": len(bad), "workers": workers, "rounds": runs,
               "out_mb_growth_over_rounds": round(runs[-1]["out_mb"] - runs[0]["out_mb"], 3),
               "report_prev_kept": (out / "report.prev.json").exists()}
    res["tmp_entries_left"] = sorted(n for n in {p.name for p in tmp_root.iterdir()} - before_tmp
                                     if n.startswith("kirin"))
    return res


def cli_bench(args) -> int:
    quick = getattr(args, "quick", False)
    n = 20 if quick else int(getattr(args, "jobs", None) or 100)
    rounds = 1 if quick else int(getattr(args, "rounds", None) or 2)
    if not 2 <= n <= 10000:
        raise KirinError(f"--jobs must be from 2 to 10000; got {n}.")
    if not 1 <= rounds <= 20:
        raise KirinError(f"--rounds must be from 1 to 20; got {rounds}.")
    corrupt = float(getattr(args, "corrupt", None) if getattr(args, "corrupt", None) is not None else 0.1)
    if not 0 <= corrupt < 1:
        raise KirinError(f"--corrupt must be a share from 0 to below 1; got {corrupt}.")
    workers = int(getattr(args, "workers", None) or 2)
    if not 1 <= workers <= 64:
        raise KirinError(f"--workers must be from 1 to 64; got {workers}.")
    if not Path("/proc/self/status").exists():
        raise KirinError("kirin bench batch reads memory from /proc; it runs on Linux only.")
    res = bench_batch(n, corrupt, workers, rounds)
    if getattr(args, "json", False):
        print(json.dumps(res, indent=1))
        return 0
    print(f"batch soak: {res['jobs']} jobs ({res['corrupt']} corrupt), --workers {res['workers']}, "
          f"{len(res['rounds'])} round(s)")
    print(f"{'round':>5} {'exit':>4} {'wall s':>7} {'peak MB':>8} {'workers MB':>10} {'MB/job':>8} "
          f"{'MB/run':>7} {'failed=corrupt':>14} {'left':>4} {'out MB':>7}")
    for i, r in enumerate(res["rounds"], 1):
        print(f"{i:>5} {r['exit_code']:>4} {r['wall_s']:>7.1f} {r['peak_total_mb']:>8.0f} "
              f"{r['peak_workers_mb']:>10.0f} {r['growth_mb_per_job'] or float('nan'):>8.3f} "
              f"{r['growth_mb_over_run'] or float('nan'):>7.2f} {str(r['exactly_the_corrupt_failed']):>14} "
              f"{len(r['leftovers']):>4} {r['out_mb']:>7.1f}")
    print(f"output folder growth over the rounds: {res['out_mb_growth_over_rounds']:.3f} MB; report.prev.json kept: "
          f"{res['report_prev_kept']}; new entries left in {tempfile.gettempdir()}: {len(res['tmp_entries_left'])}")
    return 0
