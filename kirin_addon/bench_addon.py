"""`kirin bench addon [--quick] [--json]`: the add-on's speed targets (issue 6), measured in one run.

* enable: a fresh Python imports the add-on package and registers it (bpy already imported; the add-on defers numpy
  and kirin_core to its operators). Target < 0.3 s.
* bake: 10 s of motion at 30 fps (300 frames) on the 35 bones through ``blender_io.bake_motion``. Target < 50 ms.
* batch: 20 jobs (template-derived meshes auto-rigged + a clip retargeted + GLB; one of them a corrupt mesh that must
  fail alone) with ``--workers 2`` against ``--workers 1``, both as the real command in a subprocess. Target ≥ 1.6×.
* demo: the main job end to end — rig a ~50k-vertex mesh, a 4 s motion (generated when the denoiser is shipped,
  else the built-in walk cycle, said so), bake, GLB export. Target < 20 s.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import bpy
import numpy as np

from kirin_core.errors import KirinError
from kirin_core.request import GenerationRequest

from . import autorig, blender_io, export, takes
from .bench_rig import _bench_mesh
from .import_mesh import import_mesh_file

ROOT = Path(__file__).resolve().parents[1]


def _env(threads: int | None = None) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    if threads:
        env["OMP_NUM_THREADS"] = str(threads)
    return env


def bench_enable(repeats: int = 3) -> float:
    code = ("import time, bpy; t=time.perf_counter(); import kirin_addon; kirin_addon.register(); "
            "print('T', time.perf_counter()-t); kirin_addon.unregister()")
    best = float("inf")
    for _ in range(repeats):
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), timeout=120)
        line = [ln for ln in r.stdout.splitlines() if ln.startswith("T ")]
        if not line:
            raise RuntimeError(f"enable benchmark failed: {r.stderr[-500:]}")
        best = min(best, float(line[-1].split()[1]))
    return best


def bench_bake(repeats: int = 5) -> float:
    from kirin_core.body.model import load_default_model
    model = load_default_model()
    blender_io.empty_scene(fps=30)
    scene = bpy.context.scene
    arm = blender_io.build_armature("Bench", model.rest_joints(None))
    from kirin_core.body import rotations as rot
    rng = np.random.default_rng(0)
    mats = rot.axis_angle_to_matrix(rng.normal(size=(300, 35, 3)) * 0.2)
    root = rng.normal(size=(300, 3)) * 0.01
    best = float("inf")
    for i in range(repeats):
        t0 = time.perf_counter()
        blender_io.bake_motion(arm, mats, root, fps=30, action_name=f"bench{i}")
        best = min(best, time.perf_counter() - t0)
    return best


def bench_batch(folder: Path, n_jobs: int = 20, mesh_vertices: int = 3000) -> dict:
    from kirin_core.body.model import load_default_model
    from kirin_core.motion.clip import MotionClip
    model = load_default_model()
    mesh = _bench_mesh(model, mesh_vertices, folder)
    from kirin_core.motion import walk_cycle as walk
    j = model.rest_joints(None)
    r, t = walk.walk_cycle(j, 2.0, 20)
    MotionClip.from_matrices(20, r, t, j, name="walk").save(folder / "walk.npz")
    (folder / "corrupt.glb").write_bytes(b"glTF\x02\x00\x00\x00garbage")
    lines = []
    for i in range(n_jobs):
        m = "corrupt.glb" if i == n_jobs // 2 else mesh.name
        lines.append(json.dumps({"id": f"job{i:02d}", "mesh": m, "motions": ["walk.npz"], "formats": ["glb"]}))
    (folder / "jobs.jsonl").write_text("\n".join(lines) + "\n")
    res = {"jobs": n_jobs, "mesh_vertices": mesh_vertices}
    import resource
    for w in (1, 2):
        out = folder / f"out{w}"
        ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-m", "kirin_addon.batch", "--jobs", str(folder / "jobs.jsonl"),
                            "--out", str(out), "--workers", str(w)], capture_output=True, text=True,
                           env=_env(), timeout=1800)
        res[f"workers{w}_s"] = time.perf_counter() - t0
        ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
        # cores the run actually got (CPU seconds / wall seconds): on a shared machine this shows whether the
        # second worker found a free core at all
        res[f"workers{w}_cores_used"] = cpu / res[f"workers{w}_s"]
        rep = json.loads((out / "report.json").read_text())
        bad = [x for x in rep["jobs"] if x["status"] != "ok"]
        res[f"workers{w}_failed"] = [f"{x['id']}: {x['error']}" for x in bad]
        res[f"workers{w}_exit"] = p.returncode
    res["speedup"] = res["workers1_s"] / res["workers2_s"]
    res["target_speedup"] = 1.6
    return res


def bench_demo(folder: Path, vertices: int = 50_000) -> dict:
    from kirin_core.body.model import load_default_model
    from kirin_core.motion.clip import MotionClip
    from kirin_core.motion.walk_cycle import walk_cycle
    model = load_default_model()
    mesh = _bench_mesh(model, vertices, folder)
    t0 = time.perf_counter()
    blender_io.empty_scene(fps=30)
    scene = bpy.context.scene
    obj = import_mesh_file(mesh)
    arm, rig = autorig.rig_object(obj, model)
    t_rig = time.perf_counter() - t0
    t1 = time.perf_counter()
    try:
        clip = takes.generate_clips(GenerationRequest(prompt="a horse walks forward", seconds=4.0),
                                    say=lambda m: None)[0]
        motion = "generated"
    except KirinError as exc:
        j = model.rest_joints(None)
        r, t = walk_cycle(j, 4.0, 20)
        clip = MotionClip.from_matrices(20, r, t, j, name="walk")
        motion = f"walk cycle (generation unavailable: {exc})"
    t_motion = time.perf_counter() - t1
    t2 = time.perf_counter()
    action = takes.bake_take(arm, clip, "demo")
    t_bake = time.perf_counter() - t2
    t3 = time.perf_counter()
    export.export_glb(folder / "demo.glb", objects=[arm, obj])
    t_export = time.perf_counter() - t3
    total = time.perf_counter() - t0
    return {"mesh_vertices": len(obj.data.vertices), "motion": motion, "frames": int(action.frame_range[1]),
            "rig_s": t_rig, "motion_s": t_motion, "bake_s": t_bake, "export_s": t_export, "total_s": total,
            "target_s": 20.0}


def run(quick: bool = False) -> dict:
    out = {"cores": os.cpu_count(), "blender": bpy.app.version_string}
    out["enable_s"] = bench_enable()
    out["enable_target_s"] = 0.3
    out["bake_10s_30fps_s"] = bench_bake()
    out["bake_target_s"] = 0.05
    with tempfile.TemporaryDirectory(prefix="kirin-bench-") as tmp:
        out["demo"] = bench_demo(Path(tmp), 20_000 if quick else 50_000)
        out["batch"] = bench_batch(Path(tmp), 6 if quick else 20)
    return out


def cli_bench(args) -> int:
    as_json = bool(getattr(args, "json", False))
    if as_json:             # Blender's own log lines (exporters, importers) go to stderr, the JSON alone to stdout
        sys.stdout.flush()
        saved = os.dup(1)
        os.dup2(2, 1)
    try:
        res = run(quick=bool(getattr(args, "quick", False)))
    finally:
        if as_json:
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)
    if as_json:
        print(json.dumps(res, indent=1))
        return 0
    b, d = res["batch"], res["demo"]
    print(f"Add-on benchmark (Blender {res['blender']}, {res['cores']} cores)")
    print(f"  enable the add-on:           {1000 * res['enable_s']:.0f} ms (target 300 ms)")
    print(f"  bake 10 s at 30 fps, 35 bones: {1000 * res['bake_10s_30fps_s']:.1f} ms (target 50 ms)")
    print(f"  demo job: {d['mesh_vertices']:,}-vertex rig {d['rig_s']:.1f} s + motion {d['motion_s']:.2f} s + bake "
          f"{d['bake_s']:.2f} s + GLB {d['export_s']:.2f} s = {d['total_s']:.1f} s (target 20 s); motion: {d['motion']}")
    print(f"  batch {b['jobs']} jobs: 1 worker {b['workers1_s']:.1f} s ({b['workers1_cores_used']:.2f} cores used), "
          f"2 workers {b['workers2_s']:.1f} s ({b['workers2_cores_used']:.2f} cores used) → {b['speedup']:.2f}× "
          f"(target 1.6×)")
    for line in b["workers2_failed"]:
        print(f"    failed (expected: the one corrupt mesh): {line}")
    return 0
