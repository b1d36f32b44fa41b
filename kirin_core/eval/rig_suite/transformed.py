"""Cases of the same animal transformed: any rotation and a body length from 1 cm to 100 m (landmarks moved the
same way), and Loop-subdivided to the vertex counts image-to-3D meshes come with."""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from ...body.rotations import random_rotations
from .assets import Case, _Asset, _case, _seed


def case_rotation_scale(a: _Asset, count: int = 3) -> list[Case]:
    """Random rotation (uniform axis, angle uniform in [0, π]) and a body length log-uniform within one band per case
    of [1 cm, 100 m] (1–10 cm, 10 cm–10 m, 10–100 m), shifted; landmarks transformed the same way."""
    rng = np.random.default_rng(_seed(a.species, "rotation_scale"))
    bands = [(-2.0, -1.0), (-1.0, 1.0), (1.0, 2.0)]
    out = []
    for k in range(count):
        R = random_rotations((), rng)
        lo, hi = bands[k % len(bands)]
        target = 10.0 ** rng.uniform(lo, hi)
        s = target / a.body_length
        t = rng.normal(size=3) * 2.0 * target
        v = s * a.vertices @ R.T + t
        lm = s * a.joints @ R.T + t
        angle = math.degrees(float(np.arccos(np.clip(0.5 * (np.trace(R) - 1.0), -1.0, 1.0))))
        c = _case(a, "rotation_scale", v, a.faces, np.arange(len(v)), landmarks=lm, body_length=s * a.body_length,
                  note=f"body {_fmt_len(target)}, rotated {angle:.0f}°")
        c.name = f"{a.species}/rotation_scale_{k}"
        out.append(c)
    return out


def _fmt_len(m: float) -> str:
    return f"{100 * m:.1f} cm" if m < 1.0 else f"{m:.1f} m"


def subdivided(a: _Asset, iterations: int) -> Case:
    """Loop subdivision (which smooths as it refines); each vertex maps to its nearest asset vertex."""
    import trimesh
    v, f = trimesh.remesh.subdivide_loop(a.vertices, a.faces, iterations=iterations)
    src = cKDTree(a.vertices).query(v)[1]
    return _case(a, "", v, f, src, note=f"{len(v):,} vertices")


def case_subdivided_70k(a: _Asset) -> list[Case]:
    """Loop-subdivided three times (~60–80k vertices)."""
    c = subdivided(a, 3)
    c.perturbation, c.name = "subdivided_70k", f"{a.species}/subdivided_70k"
    return [c]


SUBDIVIDED_270K_SPECIES = ("horse", "wolf")


def case_subdivided_270k(a: _Asset) -> list[Case]:
    """Loop-subdivided four times (~250–280k vertices); only for :data:`SUBDIVIDED_270K_SPECIES`."""
    if a.species not in SUBDIVIDED_270K_SPECIES:
        return []
    c = subdivided(a, 4)
    c.perturbation, c.name = "subdivided_270k", f"{a.species}/subdivided_270k"
    return [c]
