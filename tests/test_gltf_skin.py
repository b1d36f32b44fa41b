"""kirin_core.gltf_skin's influence selection (the GLB rewrite itself is tested against Blender's exporter in
tests/bpy/test_export.py)."""
from __future__ import annotations

import numpy as np

from kirin_core.gltf_skin import top_influences


def test_top_four_influences_normalised_small_ones_dropped():
    # vertex 0: six joints; vertex 1: one joint and a negligible one; vertex 2: nothing.
    vertex = np.array([0, 0, 0, 0, 0, 0, 1, 1])
    joint = np.array([3, 5, 7, 9, 11, 13, 2, 4])
    weight = np.array([0.05, 0.30, 0.10, 0.25, 0.20, 0.10, 0.8, 5e-5])
    j, w = top_influences(vertex, joint, weight, 3)
    assert j.shape == w.shape == (3, 4)
    assert list(j[0]) == [5, 9, 11, 7] or list(j[0]) == [5, 9, 11, 13]       # 0.10 tie: either is the fourth
    assert np.isclose(w[0].sum(), 1.0) and np.allclose(w[0], np.array([0.30, 0.25, 0.20, 0.10]) / 0.85)
    assert j[1, 0] == 2 and np.allclose(w[1], [1, 0, 0, 0])
    assert not w[2].any()


def test_entries_in_any_order_give_the_same_influences():
    rng = np.random.default_rng(0)
    vertex = rng.integers(0, 50, 600)
    joint = rng.integers(0, 35, 600)
    weight = rng.random(600)
    j1, w1 = top_influences(vertex, joint, weight, 50)
    p = rng.permutation(600)
    j2, w2 = top_influences(vertex[p], joint[p], weight[p], 50)
    assert np.allclose(w1, w2)
    assert np.all(np.diff(w1, axis=1) <= 1e-12)                             # largest first
    assert np.allclose(w1.sum(1)[np.bincount(vertex, minlength=50) > 0], 1.0)
