"""Same-run A/B of the user's `kirin rig` command against an earlier commit's core (issue 18 §5): on a loaded machine
only ratios measured in alternation mean anything.

`python scripts/bench_rig_command_ab.py BASE_REF [--sizes 5000,50000,300000] [--rounds 3]`

The baseline is ``git archive BASE_REF kirin_core`` in a temporary folder, put first on ``PYTHONPATH`` (so the add-on
and Blender are the same for both; a ref from before the add-on's CLI moved to ``kirin_addon/cli.py``, 31dcfb0, needs
today's ``kirin_core/cli.py`` copied over it). Meshes as `kirin bench rig` makes them (the template under the horse
preset in a light pose, re-triangulated, written Y-up as GLB). Each round runs base then new for every size, a new
process each; reported per size: medians of wall time, the process's CPU time (user + sys) and the report's stage
timings, and the median of the per-pair ratios new / base.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def bench_mesh(n: int, folder: Path) -> Path:
    import trimesh

    from kirin_core import gltf
    from kirin_core.body.model import load_default_model
    from kirin_core.body.rotations import axis_angle_to_matrix
    from kirin_core.eval import rig_benchmarks as evaluate
    model = load_default_model()
    rng = np.random.default_rng(0)
    pose = np.broadcast_to(np.eye(3), (35, 3, 3)).copy()
    for j in (7, 8, 11, 12, 17, 18, 21, 22):
        pose[j] = axis_angle_to_matrix(rng.normal(size=3) * 0.1)
    verts, _ = model.pose(pose, "horse")
    v, f = evaluate.retriangulate(verts, model.faces, n)
    path = folder / f"bench_{n}.glb"
    trimesh.Trimesh(v @ gltf.Y_UP_TO_Z_UP, f, process=False).export(str(path))
    return path


def run_once(mesh: Path, out: Path, pythonpath: str) -> dict:
    env = {**os.environ, "PYTHONPATH": pythonpath, "OMP_NUM_THREADS": "1"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run([shutil.which("kirin") or "kirin", "rig", str(mesh), "--out", str(out), "--overwrite",
                          "--json", "--force"], env=env, capture_output=True, text=True, timeout=1800)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if res.returncode != 0:
        raise RuntimeError(res.stderr.strip()[-400:])
    rep = json.loads(res.stdout[res.stdout.find("{"):])
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall": wall, "cpu": cpu, **rep["timings_s"]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("base_ref")
    ap.add_argument("--sizes", default="5000,50000,300000")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        base = tmp / "base"
        base.mkdir()
        tar = subprocess.run(["git", "archive", args.base_ref, "kirin_core"], cwd=ROOT, capture_output=True,
                             check=True).stdout
        tarfile.open(fileobj=BytesIO(tar)).extractall(base)
        (base / "models").symlink_to(ROOT / "models")
        meshes = {n: bench_mesh(n, tmp) for n in sizes}
        paths = {"base": f"{base}{os.pathsep}{ROOT}", "new": str(ROOT)}
        rows: dict[tuple[int, str], list[dict]] = {}
        for _ in range(args.rounds):
            for n in sizes:
                for which in ("base", "new"):
                    rows.setdefault((n, which), []).append(run_once(meshes[n], tmp / f"{which}.glb", paths[which]))
    for n in sizes:
        b, w = rows[(n, "base")], rows[(n, "new")]
        line = f"{n:>7,} vertices:"
        for key in ("wall", "cpu", "fit", "weights", "import", "export"):
            mb, mn = np.median([x[key] for x in b]), np.median([x[key] for x in w])
            ratio = np.median([y[key] / x[key] for x, y in zip(b, w)])
            line += f"  {key} {mb:.2f} -> {mn:.2f} s (x{ratio:.2f})"
        print(line + f"  [{len(b)} pairs]", flush=True)


if __name__ == "__main__":
    main()
