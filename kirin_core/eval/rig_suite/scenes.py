"""Cases of the animal in a scene: on a base plate or a ground patch, and two animals in one file (a copy, or a
smaller other species) — expected refused or the largest rigged."""
from __future__ import annotations

import numpy as np

from .assets import Case, _Asset, _asset, _case, _seed
from .shapes import _box, _grid, _merge


def case_base_plate(a: _Asset) -> list[Case]:
    """A display base: a slab under the paws, 1.3 × the footprint, its top just above the soles (the paws sink in)."""
    v = a.vertices
    lo, hi = v.min(0), v.max(0)
    h = hi[2] - lo[2]
    ext = (1.3 * (hi[0] - lo[0]) + 0.1 * a.body_length, 1.15 * (hi[1] - lo[1]), 0.04 * h)
    top = lo[2] + 0.01 * h
    plate = _box((0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), top - 0.5 * ext[2]), ext)
    vv, ff, src = _merge(v, a.faces, [plate])
    return [_case(a, "base_plate", vv, ff, src)]


def case_ground_patch(a: _Asset) -> list[Case]:
    """A ground patch: an open, slightly uneven sheet 2.5 body lengths square under the paws (as scans come)."""
    v = a.vertices
    lo, hi = v.min(0), v.max(0)
    h = hi[2] - lo[2]
    c = 0.5 * (lo + hi)
    half = 1.25 * a.body_length
    rng = np.random.default_rng(_seed(a.species, "ground"))
    g = _grid(c[0] - half, c[0] + half, c[1] - half, c[1] + half, lo[2] + 0.008 * h, 30, rng, 0.006 * h)
    vv, ff, src = _merge(v, a.faces, [g])
    return [_case(a, "ground_patch", vv, ff, src)]


def case_two_copies(a: _Asset) -> list[Case]:
    """Two animals in one file: the mesh and a copy beside it (side by side, a little ahead)."""
    v = a.vertices
    off = np.array([0.75 * a.body_length + np.ptp(v[:, 0]), -0.25 * a.body_length, 0.0])
    vv, ff, src = _merge(v, a.faces, [(v + off, a.faces)])
    return [_case(a, "two_copies", vv, ff, src, expect="refuse_or_largest", other_landmarks=a.joints + off,
                  note="two equal animals")]


def case_two_species(a: _Asset) -> list[Case]:
    """Two animals in one file: the mesh and the next species, scaled to 60 % of its body length, beside it."""
    from ...data import quaternius
    sp = quaternius.SPECIES
    b = _asset(sp[(sp.index(a.species) + 1) % len(sp)])
    s = 0.6 * a.body_length / b.body_length
    off = np.array([0.5 * np.ptp(a.vertices[:, 0]) + 0.5 * s * np.ptp(b.vertices[:, 0]) + 0.4 * a.body_length,
                    0.2 * a.body_length, 0.0])
    vv, ff, src = _merge(a.vertices, a.faces, [(s * b.vertices + off, b.faces)])
    return [_case(a, "two_species", vv, ff, src, expect="refuse_or_largest", other_landmarks=s * b.joints + off,
                  note=f"with {'an' if b.species[0] in 'aeiou' else 'a'} {b.species} at 60 %")]
