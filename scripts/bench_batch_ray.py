"""Batch on Ray against the local --workers 2, same machine, same 20 jobs (issue 19 §3 target: within 10 %).

    python scripts/bench_batch_ray.py [--jobs 20] [--workload retarget|generate]

Starts a local Ray cluster (``ray start --head``, 2 CPUs), runs the jobs both ways into fresh folders, alternating
which goes first, and prints the wall times and their ratio. Workloads: ``retarget`` (the default: template dog + a
1 s walk clip → GLB, about 0.15 s of work a job, so Ray's fixed cost of about 1.5 s shows whole) and ``generate``
(template dog + a prompt, 4 s generated with the shipped denoiser, baked and exported → GLB: what a TD's batch
runs)."""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--jobs", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--workload", choices=("retarget", "generate"), default="retarget")
    a = ap.parse_args()
    from kirin_addon import batch_ray
    from kirin_core.body.model import load_default_model
    from kirin_core.motion.clip import MotionClip
    from kirin_core.motion.walk_cycle import walk_cycle
    tmp = Path(tempfile.mkdtemp(prefix="kirin-bench-ray-"))
    m = load_default_model()
    j = m.rest_joints(m.preset("dog"))
    r, t = walk_cycle(j, 1.0, 20)
    MotionClip.from_matrices(20, r, t, j, name="walk").save(tmp / "walk.npz")
    prompts = ("A dog trots forward.", "A dog walks, then sits down.", "A dog gallops and turns left.",
               "A dog wags its tail.")
    job = ((lambda i: {"id": f"dog{i}", "preset": "dog", "motions": ["walk.npz"]}) if a.workload == "retarget" else
           (lambda i: {"id": f"dog{i}", "preset": "dog", "prompts": [prompts[i % len(prompts)]], "seconds": 4,
                       "seed": i}))
    (tmp / "jobs.jsonl").write_text("".join(json.dumps(job(i)) + "\n" for i in range(a.jobs)))
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1", RAY_AUTH_MODE="disabled")
    os.environ["RAY_AUTH_MODE"] = "disabled"
    address = batch_ray.start_local_cluster(cpus=2, port=6393)
    times = {"local --workers 2": [], "ray (2 CPUs)": []}
    try:
        for k in range(a.rounds):
            order = list(times) if k % 2 == 0 else list(times)[::-1]
            for name in order:
                extra = ["--workers", "2"] if name.startswith("local") else ["--ray", address]
                out = tmp / f"out_{k}_{name.split()[0]}"
                t0 = time.perf_counter()
                r = subprocess.run([sys.executable, "-m", "kirin_addon.batch", "--jobs", str(tmp / "jobs.jsonl"),
                                    "--out", str(out), *extra], env=env, capture_output=True, text=True)
                times[name].append(time.perf_counter() - t0)
                assert r.returncode == 0, r.stderr[-1000:]
    finally:
        batch_ray.stop_cluster()
    loc, ray = min(times["local --workers 2"]), min(times["ray (2 CPUs)"])
    for name, ts in times.items():
        print(f"{name:20s} {', '.join(f'{x:.1f}' for x in ts)} s (best {min(ts):.1f} s)")
    print(f"ray / local = {ray / loc:.2f} (target ≤ 1.10), {a.jobs} {a.workload} jobs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
