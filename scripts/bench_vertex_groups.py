"""Benchmark: writing skin weights as vertex groups — the vectorised path of ``blender_io.write_vertex_groups`` against
the naive per-vertex ``VertexGroup.add`` loop. Prints times and the speed-up ratio.

    .venv/bin/python scripts/bench_vertex_groups.py [--verts 20000] [--repeat 3]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import bpy  # noqa: E402

from kirin_addon import blender_io  # noqa: E402


def smooth_weights(n: int, rng) -> np.ndarray:
    """Weights like a real template: each vertex influenced by 2–4 joints with continuous values."""
    w = np.zeros((n, 35))
    for k in range(3):
        j = rng.integers(0, 35, n)
        w[np.arange(n), j] += rng.random(n) ** (k + 1)
    w[rng.random(n) < 0.4] = 0.0
    w[np.arange(n), rng.integers(0, 35, n)] += np.where(w.sum(1) == 0, 1.0, 0.2)
    return w / w.sum(1, keepdims=True)


def run(method: str, verts, faces, weights, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        blender_io.empty_scene()
        obj = blender_io.mesh_object_from_arrays("bench", verts, faces)
        t0 = time.perf_counter()
        blender_io.write_vertex_groups(obj, weights, method=method)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--verts", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    verts = rng.normal(size=(args.verts, 3))
    faces = np.stack([np.arange(args.verts - 2), np.arange(1, args.verts - 1), np.arange(2, args.verts)], 1)
    weights = smooth_weights(args.verts, rng)
    entries = int((weights > 1e-6).sum())
    results = {m: run(m, verts, faces, weights, args.repeat) for m in ("naive", "batched", "attribute")}
    # Check the fast path writes the same weights as the naive loop.
    blender_io.empty_scene()
    obj = blender_io.mesh_object_from_arrays("check", verts, faces)
    blender_io.write_vertex_groups(obj, weights, method="attribute")
    err = float(np.abs(blender_io.vertex_group_weights(obj) - weights).max())
    print(f"{args.verts} vertices, {entries} (vertex, group) weights, best of {args.repeat}:")
    for m, s in results.items():
        print(f"  {m:9s} {s * 1000:9.1f} ms")
    print(f"  max weight difference of the attribute path: {err:.1e}")
    print(f"ratio naive / attribute = {results['naive'] / results['attribute']:.1f}x "
          f"(naive / batched = {results['naive'] / results['batched']:.1f}x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
