"""`kirin bench rig [--quick] [--json]`: speed of auto-rigging, measured in one run (issue 3's targets).

* End to end on a ~100k-vertex mesh (the template under a preset, Loop-subdivided, posed, written as GLB): Blender
  import → arrays → sample → fit → weights → armature → vertex groups → modifier, with a breakdown. Target < 10 s.
* kNN skin transfer for 1M points (the paper's formula, and the clean mode). Target < 3 s.
* The GLB export of that mesh, the skin written by :mod:`kirin_core.gltf_skin` against Blender's exporter writing
  it, as a ratio measured in the same run.
* Vertex-group writing on the same mesh: the fast path against the naive per-vertex ``VertexGroup.add`` loop, as a
  ratio measured in the same run.

* **The user's command** (issue 18): ``kirin rig MESH --out OUT.glb`` as a user runs it — a new process, Blender
  import, rig, export — timed whole on ~5k, 50k and 300k-vertex meshes (targets: 50k ≤ 3 s, 300k ≤ 10 s; the fit
  ≤ 1.5 s at any size), beside the bare cost of starting such a process (Python + bpy + the add-on's modules)
  measured in the same run.

``--quick`` uses a 30k-vertex mesh and 250k points and times the command on 5k and 50k only, so it finishes in about a
minute.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from . import autorig, blender_io
from .import_mesh import import_mesh_file


def _timed(fn, *a, **k):
    t0 = time.perf_counter()
    out = fn(*a, **k)
    return out, time.perf_counter() - t0


def _bench_mesh(model, target: int, folder: Path) -> Path:
    """The template under the horse preset in a light bind pose, re-triangulated to ~target vertices, as GLB."""
    import trimesh

    from kirin_core.eval import rig_benchmarks as evaluate
    from kirin_core.body import rotations as rot
    from kirin_core import gltf
    rng = np.random.default_rng(0)
    pose = np.broadcast_to(np.eye(3), (35, 3, 3)).copy()
    for j in (7, 8, 11, 12, 17, 18, 21, 22):
        pose[j] = rot.axis_angle_to_matrix(rng.normal(size=3) * 0.1)
    verts, _ = model.pose(pose, "horse" if "horse" in model.presets else None)
    v, f = evaluate.retriangulate(verts, model.faces, target)
    path = folder / f"bench_{len(v)}.glb"
    # Written in glTF's Y-up frame, as an image-to-3D service would deliver it.
    trimesh.Trimesh(v @ gltf.Y_UP_TO_Z_UP, f, process=False).export(str(path))
    return path


COMMAND_TARGETS_S = {50_000: 3.0, 300_000: 10.0}
FIT_TARGET_S = 1.5


def _last_json(text: str) -> dict:
    """The JSON report a `kirin rig --json` run prints last (progress lines may come before it)."""
    start = text.rfind("\n{")
    return json.loads(text[start + 1 if start >= 0 else text.find("{"):])


def time_rig_command(model, sizes: tuple[int, ...], folder: Path) -> dict:
    """Wall time of the whole `kirin rig` process per mesh size, its own stage timings, and the process-start
    baseline (the same interpreter importing bpy and the add-on, nothing else), all in this run."""
    env = dict(os.environ)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import bpy, kirin_addon.rig_cli"], check=True, env=env,
                   capture_output=True, timeout=600)
    rows = {"process_start_s": time.perf_counter() - t0, "meshes": []}
    for n in sizes:
        path = _bench_mesh(model, n, folder)
        out = folder / f"rigged_{n}.glb"
        t0 = time.perf_counter()
        res = subprocess.run([sys.executable, "-m", "kirin_addon.cli", "rig", str(path), "--out", str(out),
                              "--overwrite", "--json", "--force"], env=env, capture_output=True, text=True,
                             timeout=1200)
        wall = time.perf_counter() - t0
        if res.returncode != 0:
            raise RuntimeError(f"kirin rig failed on the {n}-vertex mesh: {res.stderr.strip()[-300:]}")
        rep = _last_json(res.stdout)
        target = COMMAND_TARGETS_S.get(n)
        rows["meshes"].append({"target_vertices": n, "vertices": rep["vertices"], "command_s": wall,
                               "target_s": target, "ratio_to_target": wall / target if target else None,
                               "fit_s": rep["timings_s"]["fit"], "fit_ratio_to_target": rep["timings_s"]["fit"] /
                               FIT_TARGET_S, "stages_s": rep["timings_s"],
                               "ratio_to_process_start": wall / rows["process_start_s"]})
    return rows


def time_export(obj, arm, folder: Path, repeats: int = 3) -> dict:
    """The GLB export of the rigged bench mesh with the skin written by :mod:`kirin_core.gltf_skin` against the
    same export with Blender's exporter writing it (the baseline, same run, alternating; medians)."""
    from contextlib import contextmanager

    from . import export

    @contextmanager
    def blenders_skin(objects, skinned, deform_only=False):
        yield []
    ours, theirs = [], []
    real = export.export_skin.skins_written_after
    try:
        for k in range(repeats):
            export.export_skin.skins_written_after = real
            ours.append(_timed(export.export_glb, folder / "ours.glb", True, [arm, obj])[1])
            export.export_skin.skins_written_after = blenders_skin
            theirs.append(_timed(export.export_glb, folder / "theirs.glb", True, [arm, obj])[1])
    finally:
        export.export_skin.skins_written_after = real
    o, t = float(np.median(ours)), float(np.median(theirs))
    return {"numpy_skin_s": o, "blender_skin_s": t, "ratio": o / t}


def run(quick: bool = False) -> dict:
    from kirin_core.body.model import load_default_model
    model = load_default_model()
    from kirin_core.rig import skin_transfer as skin
    n_mesh = 30_000 if quick else 100_000
    n_knn = 250_000 if quick else 1_000_000
    out: dict = {"mesh_target_vertices": n_mesh, "knn_points": n_knn, "threads": os.cpu_count()}
    with tempfile.TemporaryDirectory() as tmp:
        path = _bench_mesh(model, n_mesh, Path(tmp))
        blender_io.empty_scene()
        t_all = time.perf_counter()
        obj, t_import = _timed(import_mesh_file, path)
        mesh, t_arrays = _timed(autorig.rig_input, obj)
        rig, t_core = _timed(autorig.compute_rig_from_mesh, mesh, model)
        arm, t_apply = _timed(autorig.apply_rig, obj, rig)
        total = time.perf_counter() - t_all
        out["mesh_vertices"] = len(mesh.vertices)
        out["end_to_end_s"] = total
        out["breakdown_s"] = {"import": t_import, "arrays": t_arrays, **rig.timings,
                              "armature_groups_modifier": t_apply}
        out["end_to_end_target_s"] = 10.0
        out["end_to_end_ratio_to_target"] = total / 10.0
        out["fit_residual_pct"] = 100 * rig.fit.residual

        # Vertex groups: fast path vs the naive per-vertex loop, same mesh, same weights.
        w = rig.weights
        for g in list(obj.vertex_groups):
            obj.vertex_groups.remove(g)
        _, t_fast = _timed(blender_io.write_vertex_groups, obj, w, method="auto")
        for g in list(obj.vertex_groups):
            obj.vertex_groups.remove(g)
        _, t_naive = _timed(blender_io.write_vertex_groups, obj, w, method="naive")
        out["vertex_groups_fast_s"] = t_fast
        out["vertex_groups_naive_s"] = t_naive
        out["vertex_groups_speedup"] = t_naive / t_fast

        out["export"] = time_export(obj, arm, Path(tmp))
        out["command"] = time_rig_command(model, (5_000, 50_000) if quick else (5_000, 50_000, 300_000), Path(tmp))

    rng = np.random.default_rng(1)
    pts = rng.normal(size=(n_knn, 3)) * 0.3
    _, t_knn = _timed(skin.knn_weights, pts, rig.fit.vertices, model.weights)
    _, t_limit = _timed(skin.limit_influences, skin.knn_weights(pts[:1], rig.fit.vertices, model.weights)
                        .repeat(n_knn, 0), 4)
    out["knn_paper_s"] = t_knn
    out["knn_target_s"] = 3.0
    out["knn_ratio_to_target"] = t_knn / 3.0
    out["limit_4_influences_s"] = t_limit
    return out


def cli_bench(args) -> int:
    res = run(quick=bool(getattr(args, "quick", False)))
    if getattr(args, "json", False):
        print(json.dumps(res, indent=1))
        return 0
    print(f"Auto-rig benchmark ({'quick' if args.quick else 'full'}; {res['threads']} cores)")
    print(f"  end to end, {res['mesh_vertices']:,}-vertex GLB: {res['end_to_end_s']:.2f} s "
          f"(target {res['end_to_end_target_s']:.0f} s, ratio {res['end_to_end_ratio_to_target']:.2f})")
    for k, v in res["breakdown_s"].items():
        print(f"    {k:<26} {v:7.3f} s")
    cmd = res["command"]
    print(f"  the user's command, `kirin rig MESH --out OUT.glb` (a new process; starting one costs "
          f"{cmd['process_start_s']:.2f} s):")
    for m in cmd["meshes"]:
        tgt = f" (target {m['target_s']:.0f} s, ratio {m['ratio_to_target']:.2f})" if m["target_s"] else ""
        print(f"    {m['vertices']:>8,} vertices: {m['command_s']:6.2f} s{tgt}; fit {m['fit_s']:.2f} s "
              f"(target {FIT_TARGET_S} s, ratio {m['fit_ratio_to_target']:.2f})")
    ex = res["export"]
    print(f"  GLB export of that mesh: {ex['numpy_skin_s']:.2f} s with the skin written by kirin_core.gltf_skin, "
          f"{ex['blender_skin_s']:.2f} s with Blender's exporter writing it (ratio {ex['ratio']:.2f})")
    print(f"  kNN transfer, {res['knn_points']:,} points: {res['knn_paper_s']:.2f} s (target 3 s, ratio "
          f"{res['knn_ratio_to_target']:.2f}); 4-influence limit {res['limit_4_influences_s']:.2f} s")
    print(f"  vertex groups: fast {res['vertex_groups_fast_s']:.3f} s vs naive loop {res['vertex_groups_naive_s']:.3f} s "
          f"→ {res['vertex_groups_speedup']:.1f}× faster")
    return 0
