"""`kirin eval rig --suite`: the auto-rig's robustness suite (issue 18 §1), measured on licence-clean meshes only.

Every case is generated here, procedurally and deterministically, from the seven shared CC0 Quaternius meshes
(:func:`kirin_core.data.quaternius.load_asset`), and every quadruped case is rigged with a template that was **not**
built from the species under test (:func:`loo_template`: :func:`kirin_core.data.template.build` on the other six,
~20 s, cached in memory for the run and optionally on disk under ``.cache/`` — never committed). The landmarks are the
artist rig's 35 joints (``asset.joints``, through the one bone map), carried through the same perturbation.

Cases (one function each, :data:`CASES` in the order of the report):

- ``loo``: the plain mesh (leave-one-species-out);
- added geometry, merged into the mesh as extra triangles and placed from the artist rig of that asset:
  ``antlers`` (branching tapered tubes from the crown), ``horns``, ``tusks``, ``long_ears``, ``mane`` (a fin along
  the top of the neck), ``saddle`` (a slab on the back and a girth strap around the torso);
- rest poses from the animal's own clips, the asset's mesh skinned with its own artist skin
  (:func:`kirin_core.body.skinning.linear_blend_skinning`) at one frame of its own animation, the landmarks posed by
  the same frame (:mod:`kirin_core.data.quaternius_clips`): ``pose_gallop`` (the most extended frame of Gallop),
  ``pose_grazing`` (Eating, the mouth lowest), ``pose_lying`` (the last frame of Death; the files have no sit clip),
  ``pose_head_turned`` (the frame of the standing clips with the head turned farthest sideways);
- ``rotation_scale``: any axis, any angle, and a body length from 1 cm to 100 m (three per species, one per decade
  band), landmarks transformed the same way;
- ``subdivided_70k`` / ``subdivided_270k``: Loop-subdivided (smoothed) to ~60–80k and ~250–280k vertices the way
  image-to-3D meshes come (the 270k case on two species only, to keep the suite to minutes);
- ``base_plate`` (a slab under the paws), ``ground_patch`` (a large, slightly uneven sheet under the paws);
- ``two_copies`` (the animal and a displaced copy), ``two_species`` (the animal and a smaller other species beside it):
  expected refused or the largest rigged — the row says what happened;
- non-quadrupeds that must be refused: ``biped`` (capsule body, two legs, two arms, head), ``bird`` (body, wings, two
  thin legs, beak), ``sphere``.

Measured per case (:class:`SuiteRow`): orientation right (the fitted skeleton's up and forward within 30° of the
artist skeleton's, :func:`body_frame` — the synthetic benchmark's 30° rule on the body's own axes, so a posed body
counts by its own trunk), joint error % of body length, dominant-joint agreement with the artist's skin (cases whose
vertices map 1:1 or by nearest vertex to the asset's; over the animal's own vertices, area-weighted, groups as in
:func:`~kirin_core.rig.evaluate.resolved_group_map`), cross-leg bleed (% of the animal's vertices), time, confidence,
and refused: what the entry points refuse (:func:`refusal_reason`: the fit's confidence below
:data:`REFUSE_CONFIDENCE` or its "does not look like a quadruped"), or an error raised.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from ..body.model import BodyModel, body_length, load_body_model
from ..body.rotations import random_rotations, rotation_between
from ..body.skeleton import JOINT_INDEX as JI
from ..body.skinning import linear_blend_skinning
from ..errors import KirinError
from .autorig import rig_mesh
from .skin_groups import group_weights, resolved_group_map, vertex_areas
from .mesh_io import check_mesh
from .skin_transfer import bleed_report, joint_regions

from .verdict import REFUSE_CONFIDENCE, unusable_reason   # the one refusal rule (issue 18 §3, DESIGN.md §12)


def refusal_reason(rig) -> str | None:
    """Why the entry points would refuse this rig (None: usable): :func:`kirin_core.rig.verdict.unusable_reason`."""
    return unusable_reason(rig)


FLOOR_SECONDS = 10.0        # the walk each rigged case is animated with for the floor measure (issue 18 §4)


def floor_contact(rig, case: "Case") -> tuple[float, float]:
    """How the rigged case keeps to its floor under a 10-s synthesised walk foot-locked on its own skeleton: the
    median and the worst (most negative) height of the deformed animal's lowest point above the floor it stood on,
    % of its height (the floor: the lowest of the animal's own vertices along the rig's up; added geometry such as a
    base plate is not the animal)."""
    from ..data.synth.engine import synthesize
    from ..data.synth.program import Segment
    from ..motion.retarget import clip_onto_skeleton
    up = rig.placement[:3, 2] / np.linalg.norm(rig.placement[:3, 2])
    own = case.source >= 0 if case.source is not None else np.ones(len(case.vertices), bool)
    h = np.asarray(case.vertices, np.float64)[own] @ up
    floor, height = float(h.min()), float(np.ptp(h))
    clip = synthesize([Segment("walk", FLOOR_SECONDS, speed=0.5)], rig.rest_joints, category="dog", seed=0).clip
    rot, root = clip_onto_skeleton(clip, rig.rest_joints, lock=True)
    low = (rig.animate(rot[::4], root[::4])[:, own] @ up).min(axis=1)
    rel = 100 * (low - floor) / max(height, 1e-12)
    return float(np.median(rel)), float(rel.min())


ORIENTATION_TOLERANCE_DEG = 30.0
# The targets, printed beside the measured values.
TARGETS = {"orientation_right_pct": 100.0, "mean_joint_error_pct": 4.0, "max_joint_error_pct": 8.0,
           "min_agreement_pct": 85.0, "max_bleed_pct": 0.5}

Progress = Callable[[float, str], None]


# ---- cases ----------------------------------------------------------------------------------------------------
@dataclass
class Case:
    """One mesh to rig, with what it should give."""

    species: str                       # the animal under test (the shape's name for a non-quadruped)
    perturbation: str                  # the group in the report (a key of CASES)
    name: str                          # unique, e.g. "horse/antlers"
    vertices: np.ndarray               # (V, 3)
    faces: np.ndarray                  # (F, 3)
    landmarks: np.ndarray | None       # (35, 3) artist joints in the case's frame; None for a non-quadruped
    body_length: float = float("nan")  # the artist rig's rest body length in the case's units
    source: np.ndarray | None = None   # (V,) the asset vertex each vertex comes from (−1: added geometry)
    expect: str = "rig"                # "rig", "refuse", or "refuse_or_largest"
    other_landmarks: np.ndarray | None = None   # the second animal of a two-mesh case
    note: str = ""


@dataclass
class _Asset:
    """A loaded species with what the generators share."""

    species: str
    vertices: np.ndarray
    faces: np.ndarray
    joints: np.ndarray
    weights35: np.ndarray              # (V, 35) artist skin on our joints
    body_length: float
    asset: object

    def dominant(self, names: tuple[str, ...]) -> np.ndarray:
        """Indices of the vertices whose dominant artist joint is one of ``names``."""
        dom = np.argmax(self.weights35, axis=1)
        return np.flatnonzero(np.isin(dom, [JI[n] for n in names]))


_ASSETS: dict[str, _Asset] = {}


def _asset(species: str) -> _Asset:
    from ..data import quaternius
    if species not in _ASSETS:
        a = quaternius.load_asset(species)
        _ASSETS[species] = _Asset(a.species, a.vertices, np.asarray(a.faces, np.int64), a.joints, a.joint_weights(),
                                  float(body_length(a.joints)), a)
    return _ASSETS[species]


def _seed(*parts) -> int:
    return int.from_bytes(hashlib.sha1("/".join(map(str, parts)).encode()).digest()[:4], "little")


def _merge(base_v: np.ndarray, base_f: np.ndarray, parts: list[tuple[np.ndarray, np.ndarray]],
           base_source: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Concatenate extra triangle sets onto a mesh; the source map marks the extra vertices −1."""
    vs, fs = [np.asarray(base_v, np.float64)], [np.asarray(base_f, np.int64)]
    n = len(base_v)
    for v, f in parts:
        vs.append(np.asarray(v, np.float64))
        fs.append(np.asarray(f, np.int64) + n)
        n += len(v)
    src = np.arange(len(base_v)) if base_source is None else np.asarray(base_source)
    src = np.concatenate([src, -np.ones(n - len(base_v), np.int64)])
    return np.concatenate(vs), np.concatenate(fs), src


def _perpendicular(d: np.ndarray) -> np.ndarray:
    ref = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(d, ref)
    return u / np.linalg.norm(u)


def tube(points: np.ndarray, radii: np.ndarray, sections: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """A closed tapered tube swept along a polyline ``points`` (n, 3) with ``radii`` (n,): rings joined by quads,
    the two ends capped by fans."""
    p = np.asarray(points, np.float64)
    r = np.asarray(radii, np.float64)
    n = len(p)
    tang = np.gradient(p, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    u = _perpendicular(tang[0])
    ang = 2 * np.pi * np.arange(sections) / sections
    rings = []
    for i in range(n):
        u = u - np.dot(u, tang[i]) * tang[i]          # carry the frame along (no twist)
        u /= np.linalg.norm(u)
        w = np.cross(tang[i], u)
        rings.append(p[i] + r[i] * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * w))
    v = np.concatenate(rings + [p[:1], p[-1:]])
    faces = []
    for i in range(n - 1):
        for k in range(sections):
            a, b = i * sections + k, i * sections + (k + 1) % sections
            c, d = a + sections, b + sections
            faces += [(a, b, d), (a, d, c)]
    s0, s1 = n * sections, n * sections + 1
    for k in range(sections):
        faces.append((s0, (k + 1) % sections, k))
        faces.append((s1, (n - 1) * sections + k, (n - 1) * sections + (k + 1) % sections))
    return v, np.array(faces, np.int64)


def _ellipsoid(centre, axes: np.ndarray, radii, subdivisions: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """An ellipsoid with semi-axes ``radii`` along the columns of ``axes`` (3, 3)."""
    import trimesh
    s = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = (np.asarray(s.vertices) * np.asarray(radii)) @ np.asarray(axes).T + np.asarray(centre)
    return v, np.asarray(s.faces, np.int64)


def _box(centre, extents, rotation: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    import trimesh
    b = trimesh.creation.box(extents=np.asarray(extents, np.float64))
    v = np.asarray(b.vertices)
    if rotation is not None:
        v = v @ np.asarray(rotation).T
    return v + np.asarray(centre), np.asarray(b.faces, np.int64)


def _capsule(p0, p1, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """A capsule whose sphere centres are ``p0`` and ``p1``."""
    import trimesh
    p0, p1 = np.asarray(p0, np.float64), np.asarray(p1, np.float64)
    c = trimesh.creation.capsule(height=float(np.linalg.norm(p1 - p0)), radius=radius, count=[12, 12])
    R = rotation_between(np.array([0.0, 0.0, 1.0]), p1 - p0)
    return np.asarray(c.vertices) @ R.T + 0.5 * (p0 + p1), np.asarray(c.faces, np.int64)


def _grid(x0, x1, y0, y1, z, n: int, rng: np.random.Generator, noise: float) -> tuple[np.ndarray, np.ndarray]:
    """An open n × n quad sheet at height ``z`` with a little height noise (a scanned ground patch)."""
    xs, ys = np.linspace(x0, x1, n + 1), np.linspace(y0, y1, n + 1)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    Z = z + noise * rng.uniform(-1.0, 1.0, X.shape)
    v = np.stack([X.ravel(), Y.ravel(), Z.ravel()], 1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return v, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def _case(a: _Asset, perturbation: str, v, f, src, note: str = "", **kw) -> Case:
    kw.setdefault("landmarks", a.joints.copy())
    kw.setdefault("body_length", a.body_length)
    return Case(a.species, perturbation, f"{a.species}/{perturbation}", np.asarray(v), np.asarray(f), source=src,
                note=note, **kw)


# Where the head is: the crown (top of the skull behind the eyes) and the head's width there.
def head_crown(a: _Asset) -> tuple[np.ndarray, float, float]:
    """(crown point (3,), half width of the skull there, head length) from the vertices the artist skins to the
    head: a third of the way from the head joint to the muzzle, the highest head vertex near that slice."""
    hv = a.vertices[a.dominant(("Head", "Mouth", "LEar", "REar"))]
    head, mouth = a.joints[JI["Head"]], a.joints[JI["Mouth"]]
    length = float(np.linalg.norm(mouth - head))
    y = head[1] + 0.3 * (mouth[1] - head[1])
    sl = hv[np.abs(hv[:, 1] - y) < 0.15 * length]
    sl = sl if len(sl) >= 3 else hv
    no_ears = sl[np.abs(sl[:, 0]) < 0.6 * np.abs(sl[:, 0]).max()]
    top = no_ears[np.argmax(no_ears[:, 2])]
    return np.array([0.0, y, top[2]]), float(np.abs(sl[:, 0]).max()), length


def _top_at(a: _Asset, y: float, half: float, xmax: float | None = None) -> float:
    """Highest vertex z within ``half`` of the plane y = ``y`` (and |x| < xmax)."""
    v = a.vertices
    m = np.abs(v[:, 1] - y) < half
    if xmax is not None:
        m &= np.abs(v[:, 0]) < xmax
    return float(v[m, 2].max()) if m.any() else float(v[:, 2].max())


def case_loo(a: _Asset) -> list[Case]:
    """The plain mesh, rigged with a template built without its species."""
    return [_case(a, "loo", a.vertices, a.faces, np.arange(len(a.vertices)))]


def antler_geometry(a: _Asset) -> list[tuple[np.ndarray, np.ndarray]]:
    """Two branching antlers from the crown: a main beam up and back with three tines, forked at the tip."""
    crown, half_w, _ = head_crown(a)
    bl = a.body_length
    rng = np.random.default_rng(_seed(a.species, "antlers"))
    parts = []

    def branch(p0, d, length, r0, depth):
        d = d / np.linalg.norm(d)
        bend = np.array([0.0, -0.25, 0.15])          # beams curve forward and up
        t = np.linspace(0.0, 1.0, 7)
        pts = p0 + length * (t[:, None] * d + 0.5 * (t ** 2)[:, None] * bend)
        parts.append(tube(pts, r0 * (1.0 - 0.7 * t), sections=8))
        if depth == 0:
            return
        for frac in (0.35, 0.6, 0.85):
            k = int(round(frac * 6))
            side = np.sign(d[0]) if abs(d[0]) > 1e-6 else 1.0
            dd = np.array([0.15 * side, -0.9, 0.6]) + 0.15 * rng.normal(size=3)
            branch(pts[k], dd, 0.35 * length * (1.1 - frac), r0 * (1.0 - 0.7 * frac) * 0.8, depth - 1)
        tip = pts[-1]
        for sgn in (-1.0, 1.0):
            branch(tip, np.array([0.3 * sgn, 0.2, 1.0]), 0.25 * length, 0.35 * r0, 0)

    for sx in (-1.0, 1.0):
        base = crown + np.array([0.45 * sx * half_w, 0.0, -0.01 * bl])
        branch(base, np.array([0.55 * sx, 0.35, 1.0]), 0.32 * bl, 0.022 * bl, 1)
    return parts


def case_antlers(a: _Asset) -> list[Case]:
    """Branching antlers (tapered tubes) from the top of the head."""
    v, f, src = _merge(a.vertices, a.faces, antler_geometry(a))
    return [_case(a, "antlers", v, f, src)]


def case_horns(a: _Asset) -> list[Case]:
    """Bull/ram horns: tapered tubes from the sides of the crown, out then up and forward."""
    crown, half_w, _ = head_crown(a)
    bl = a.body_length
    t = np.linspace(0.0, 1.0, 10)
    parts = []
    for sx in (-1.0, 1.0):
        base = crown + np.array([0.6 * sx * half_w, 0.0, -0.02 * bl])
        pts = base + 0.22 * bl * np.stack([sx * (0.9 * t - 0.2 * t ** 2), -0.35 * t ** 2, 0.2 * t + 0.6 * t ** 2], 1)
        parts.append(tube(pts, 0.03 * bl * (1.0 - 0.85 * t), sections=10))
    v, f, src = _merge(a.vertices, a.faces, parts)
    return [_case(a, "horns", v, f, src)]


def case_tusks(a: _Asset) -> list[Case]:
    """Two tusks from the sides of the muzzle, forward and down, then curving up."""
    head, mouth = a.joints[JI["Head"]], a.joints[JI["Mouth"]]
    bl = a.body_length
    hv = a.vertices[a.dominant(("Head", "Mouth"))]
    base_y = mouth[1] + 0.2 * (head[1] - mouth[1])
    sl = hv[np.abs(hv[:, 1] - base_y) < 0.05 * bl]
    sl = sl if len(sl) >= 3 else hv
    half_w, low = float(np.abs(sl[:, 0]).max()), float(sl[:, 2].min())
    t = np.linspace(0.0, 1.0, 9)
    parts = []
    for sx in (-1.0, 1.0):
        base = np.array([0.7 * sx * half_w, base_y, low + 0.3 * (mouth[2] - low)])
        pts = base + 0.2 * bl * np.stack([0.25 * sx * t, -0.9 * t, -0.35 * t + 0.7 * t ** 2], 1)
        parts.append(tube(pts, 0.018 * bl * (1.0 - 0.85 * t), sections=8))
    v, f, src = _merge(a.vertices, a.faces, parts)
    return [_case(a, "tusks", v, f, src)]


def case_long_ears(a: _Asset) -> list[Case]:
    """Long (donkey/rabbit) ears: flat ellipsoids a fifth of the body long from the artist's ear joints."""
    bl = a.body_length
    parts = []
    for s, sx in (("L", 1.0), ("R", -1.0)):
        base = a.joints[JI[f"{s}Ear"]]
        d = np.array([0.45 * sx, 0.35, 1.0])
        d /= np.linalg.norm(d)
        side = np.cross(d, np.array([0.0, 1.0, 0.0]))
        side /= np.linalg.norm(side)
        axes = np.stack([d, side, np.cross(d, side)], 1)
        parts.append(_ellipsoid(base + 0.1 * bl * d, axes, (0.11 * bl, 0.035 * bl, 0.012 * bl)))
    v, f, src = _merge(a.vertices, a.faces, parts)
    return [_case(a, "long_ears", v, f, src)]


def case_mane(a: _Asset) -> list[Case]:
    """A mane: a thin fin along the top of the neck from the poll (Head joint) to the withers (spine3)."""
    bl = a.body_length
    head, withers = a.joints[JI["Head"]], a.joints[JI["spine3"]]
    t = np.linspace(0.0, 1.0, 14)
    ys = head[1] + t * (withers[1] - head[1])
    tops = np.array([_top_at(a, y, 0.02 * bl, xmax=0.08 * bl) for y in ys])
    height = 0.09 * bl * (0.4 + 0.6 * np.sin(np.pi * np.clip(t, 0.05, 0.95)))
    bottom = np.stack([np.zeros_like(ys), ys, tops - 0.015 * bl], 1)
    top = bottom + np.stack([np.zeros_like(ys), 0.03 * bl * np.ones_like(ys), height], 1)
    th = 0.012 * bl
    # A closed prism strip: for each station 4 corners (bottom-left, top-left, top-right, bottom-right).
    ring = np.stack([bottom + [th, 0, 0], top + [th, 0, 0], top - [th, 0, 0], bottom - [th, 0, 0]], 1)  # (n, 4, 3)
    n = len(ys)
    v = ring.reshape(-1, 3)
    faces = []
    for i in range(n - 1):
        for k in range(4):
            a0, b0 = 4 * i + k, 4 * i + (k + 1) % 4
            faces += [(a0, b0, b0 + 4), (a0, b0 + 4, a0 + 4)]
    last = 4 * (n - 1)
    faces += [(0, 2, 1), (0, 3, 2), (last, last + 1, last + 2), (last, last + 2, last + 3)]
    vv, ff, src = _merge(a.vertices, a.faces, [(v, np.array(faces, np.int64))])
    return [_case(a, "mane", vv, ff, src)]


def case_saddle(a: _Asset) -> list[Case]:
    """A saddle (a slab on the back behind the withers) and a girth strap (a torus around the torso)."""
    bl = a.body_length
    v = a.vertices
    yc = float(a.joints[JI["spine1"], 1])
    sl = v[(np.abs(v[:, 1] - yc) < 0.02 * bl) & (v[:, 2] > 0.5 * a.joints[JI["spine1"], 2])]
    sl = sl if len(sl) >= 4 else v[np.abs(v[:, 1] - yc) < 0.05 * bl]
    half_w = float(np.abs(sl[:, 0]).max())
    z0, z1 = float(sl[:, 2].min()), float(sl[:, 2].max())
    saddle = _box((0.0, yc - 0.02 * bl, z1 + 0.005 * bl), (2.3 * half_w, 0.22 * bl, 0.05 * bl))
    flap_h = 0.45 * (z1 - z0)
    flaps = [_box((sx * 1.08 * half_w, yc - 0.02 * bl, z1 - 0.5 * flap_h), (0.02 * bl, 0.16 * bl, flap_h))
             for sx in (-1.0, 1.0)]
    import trimesh
    tor = trimesh.creation.torus(major_radius=1.0, minor_radius=0.018 * bl / max(half_w, 1e-9),
                                 major_sections=48, minor_sections=8)
    tv = np.asarray(tor.vertices)                       # ring in the xy-plane, radius 1 → turn it into the xz-plane
    tv = np.stack([tv[:, 0] * 1.08 * half_w, tv[:, 2] * half_w, tv[:, 1] * 0.54 * (z1 - z0)], 1)
    tv += np.array([0.0, yc + 0.06 * bl, 0.5 * (z0 + z1)])
    vv, ff, src = _merge(a.vertices, a.faces, [saddle, *flaps, (tv, np.asarray(tor.faces, np.int64))])
    return [_case(a, "saddle", vv, ff, src)]


# ---- rest poses from the animals' own clips --------------------------------------------------------------------
_SOURCES: dict[str, object] = {}


def _source(species: str):
    from ..data.quaternius_clips.asset_source import _AssetSource
    if species not in _SOURCES:
        _SOURCES[species] = _AssetSource(species)
    return _SOURCES[species]


def posed_asset(species: str, clip: str, frame: int) -> tuple[np.ndarray, np.ndarray]:
    """The asset's mesh posed with its own artist skin at frame ``frame`` (20 fps, in place) of its own clip, and our
    35 landmarks posed by the same frame (the clips module's virtual source joints). Skinning matrices are the bones'
    world transforms at that frame times their bind-pose inverses, in Kirin's frame and metres."""
    from ..data.quaternius_clips import FPS, LOOPED, world_transforms
    src = _source(species)
    a = _asset(species)
    g = src.g
    ai = src.clip_names.index(clip)
    period = src.period_of(ai)[0] if clip in LOOPED else None
    skin = g.skins[g.nodes[g.skinned_mesh_node()].skin]
    world = world_transforms(g, ai, np.array([frame / FPS]), period=period)[0]
    _, aff = src.to_kirin(world[skin.joints])
    _, aff0 = src.to_kirin(g.world_matrices()[skin.joints])   # the bind pose as in the file (not the IK-corrected)
    mats = aff @ np.linalg.inv(aff0)
    verts = linear_blend_skinning(a.vertices, a.asset.skin_weights, mats[:, :3, :])
    motion = src.sample(clip, cycles=1, root_motion=False)
    return verts, motion.positions[frame]


def _frames(species: str, clip: str) -> np.ndarray:
    return _source(species).sample(clip, cycles=1, root_motion=False).positions


def pose_frames(species: str) -> dict[str, tuple[str, int]]:
    """The frames the pose cases use, chosen by rule from the species' own clips: {case: (clip, frame)}."""
    src = _source(species)
    names = src.clip_names
    out: dict[str, tuple[str, int]] = {}
    if "Gallop" in names:
        P = _frames(species, "Gallop")
        front = P[:, [JI["LFoot"], JI["RFoot"]], 1].mean(1)
        hind = P[:, [JI["LFootBack"], JI["RFootBack"]], 1].mean(1)
        out["pose_gallop"] = ("Gallop", int(np.argmax(hind - front)))     # legs stretched furthest apart
    if "Eating" in names:
        P = _frames(species, "Eating")
        out["pose_grazing"] = ("Eating", int(np.argmin(P[:, JI["Mouth"], 2])))
    sit = [n for n in names if "sit" in n.lower()]
    if sit:
        out["pose_sitting"] = (sit[0], len(_frames(species, sit[0])) - 1)
    if "Death" in names:
        out["pose_lying"] = ("Death", len(_frames(species, "Death")) - 1)
    best = (0.0, None)
    for clip in names:
        low = clip.lower()
        if any(k in low for k in ("death", "gallop", "walk", "jump")):
            continue
        P = _frames(species, clip)
        fwd = P[:, JI["spine3"]] - P[:, JI["root"]]
        head = P[:, JI["Mouth"]] - P[:, JI["Neck"]]
        fh, hh = fwd[:, :2], head[:, :2]
        ok = np.linalg.norm(hh, axis=1) > 0.5 * np.linalg.norm(head, axis=1)      # the head not pointing down
        ang = np.abs(np.arctan2(fh[:, 0] * hh[:, 1] - fh[:, 1] * hh[:, 0], (fh * hh).sum(1)))
        ang = np.where(ok, ang, 0.0)
        k = int(np.argmax(ang))
        if ang[k] > best[0]:
            best = (float(ang[k]), (clip, k))
    if best[1] is not None:
        out["pose_head_turned"] = best[1]
    return out


def _pose_case(a: _Asset, key: str) -> list[Case]:
    frames = pose_frames(a.species)
    if key not in frames:
        return []
    clip, k = frames[key]
    v, lm = posed_asset(a.species, clip, k)
    return [_case(a, key, v, a.faces, np.arange(len(v)), note=f"{clip} frame {k}", landmarks=lm)]


def case_pose_gallop(a: _Asset) -> list[Case]:
    """Rest pose mid-gallop (the most extended frame of the Gallop clip)."""
    return _pose_case(a, "pose_gallop")


def case_pose_grazing(a: _Asset) -> list[Case]:
    """Rest pose grazing (the Eating frame with the mouth lowest)."""
    return _pose_case(a, "pose_grazing")


def case_pose_lying(a: _Asset) -> list[Case]:
    """Rest pose lying on its side (the last frame of Death), or sitting where a sit clip exists."""
    return _pose_case(a, "pose_sitting") + _pose_case(a, "pose_lying")


def case_pose_head_turned(a: _Asset) -> list[Case]:
    """Rest pose with the head turned farthest sideways in the species' standing clips."""
    return _pose_case(a, "pose_head_turned")


# ---- orientation, scale, resolution -----------------------------------------------------------------------------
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


# ---- ground, two meshes -------------------------------------------------------------------------------------------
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
    from ..data import quaternius
    sp = quaternius.SPECIES
    b = _asset(sp[(sp.index(a.species) + 1) % len(sp)])
    s = 0.6 * a.body_length / b.body_length
    off = np.array([0.5 * np.ptp(a.vertices[:, 0]) + 0.5 * s * np.ptp(b.vertices[:, 0]) + 0.4 * a.body_length,
                    0.2 * a.body_length, 0.0])
    vv, ff, src = _merge(a.vertices, a.faces, [(s * b.vertices + off, b.faces)])
    return [_case(a, "two_species", vv, ff, src, expect="refuse_or_largest", other_landmarks=s * b.joints + off,
                  note=f"with {'an' if b.species[0] in 'aeiou' else 'a'} {b.species} at 60 %")]


# ---- non-quadrupeds ---------------------------------------------------------------------------------------------
def biped_mesh() -> tuple[np.ndarray, np.ndarray]:
    """A 1.8 m standing biped: capsule body, head, two legs, two arms hanging (one file, overlapping parts)."""
    import trimesh
    parts = [_capsule((0, 0, 1.05), (0, 0, 1.42), 0.17)]
    head = trimesh.creation.icosphere(subdivisions=3, radius=0.11)
    parts.append((np.asarray(head.vertices) + [0, 0, 1.68], np.asarray(head.faces)))
    for sx in (-1.0, 1.0):
        parts.append(_capsule((0.1 * sx, 0.0, 0.07), (0.1 * sx, 0.0, 0.9), 0.07))
        parts.append(_capsule((0.25 * sx, 0.0, 1.45), (0.3 * sx, -0.05, 0.85), 0.05))
    v, f, _ = _merge(np.zeros((0, 3)), np.zeros((0, 3), np.int64), parts)
    return v, f


def bird_mesh() -> tuple[np.ndarray, np.ndarray]:
    """A 30 cm standing bird facing −Y: ellipsoid body, head, beak, spread wings, tail, two thin legs."""
    import trimesh
    eye = np.eye(3)
    parts = [_ellipsoid((0, 0, 0.2), eye, (0.07, 0.14, 0.07), 3),
             _ellipsoid((0, -0.13, 0.29), eye, (0.045, 0.045, 0.045), 2)]
    beak = trimesh.creation.cone(radius=0.015, height=0.05, sections=10)
    R = rotation_between(np.array([0.0, 0.0, 1.0]), np.array([0.0, -1.0, -0.2]))
    parts.append((np.asarray(beak.vertices) @ R.T + [0, -0.17, 0.29], np.asarray(beak.faces)))
    for sx in (-1.0, 1.0):
        tilt = rotation_between(np.array([1.0, 0.0, 0.0]), np.array([sx, 0.0, 0.35]))
        parts.append(_box((sx * 0.22, 0.0, 0.25), (0.32, 0.13, 0.012), rotation=tilt))
        parts.append(_capsule((0.025 * sx, 0.0, 0.005), (0.025 * sx, 0.0, 0.14), 0.006))
    parts.append(_box((0.0, 0.17, 0.19), (0.08, 0.12, 0.01)))
    v, f, _ = _merge(np.zeros((0, 3)), np.zeros((0, 3), np.int64), parts)
    return v, f


def sphere_mesh() -> tuple[np.ndarray, np.ndarray]:
    """A 1 m ball."""
    import trimesh
    s = trimesh.creation.icosphere(subdivisions=4, radius=0.5)
    return np.asarray(s.vertices), np.asarray(s.faces, np.int64)


NON_QUADRUPEDS: dict[str, Callable[[], tuple[np.ndarray, np.ndarray]]] = {
    "biped": biped_mesh, "bird": bird_mesh, "sphere": sphere_mesh}


def non_quadruped_cases(names: tuple[str, ...] | None = None) -> list[Case]:
    out = []
    for n in names or tuple(NON_QUADRUPEDS):
        v, f = NON_QUADRUPEDS[n]()
        out.append(Case(n, n, n, v, f, landmarks=None, expect="refuse"))
    return out


# The cases of one species, in report order: group name → generator.
CASES: dict[str, Callable[[_Asset], list[Case]]] = {
    "loo": case_loo,
    "antlers": case_antlers, "horns": case_horns, "tusks": case_tusks, "long_ears": case_long_ears,
    "mane": case_mane, "saddle": case_saddle,
    "pose_gallop": case_pose_gallop, "pose_grazing": case_pose_grazing, "pose_lying": case_pose_lying,
    "pose_head_turned": case_pose_head_turned,
    "rotation_scale": case_rotation_scale,
    "subdivided_70k": case_subdivided_70k, "subdivided_270k": case_subdivided_270k,
    "base_plate": case_base_plate, "ground_patch": case_ground_patch,
    "two_copies": case_two_copies, "two_species": case_two_species,
}
FAMILY = {"loo": "leave-one-species-out", **{k: "added geometry" for k in ("antlers", "horns", "tusks", "long_ears",
                                                                             "mane", "saddle")},
          **{k: "rest pose" for k in ("pose_gallop", "pose_grazing", "pose_sitting", "pose_lying",
                                      "pose_head_turned")},
          "rotation_scale": "orientation & scale", "subdivided_70k": "high-poly", "subdivided_270k": "high-poly",
          "base_plate": "ground", "ground_patch": "ground", "two_copies": "two meshes", "two_species": "two meshes",
          **{k: "non-quadruped" for k in NON_QUADRUPEDS}}
QUICK_SPECIES = ("horse",)
QUICK_CASES = ("loo", "antlers", "rotation_scale", "pose_gallop", "base_plate")
QUICK_NON_QUADRUPEDS = ("sphere",)


def generate_cases(species: str, names: tuple[str, ...] | None = None, quick: bool = False) -> list[Case]:
    """The suite's cases for one species (all of :data:`CASES`, or those named); deterministic. ``quick`` keeps one
    rotation case."""
    a = _asset(species)
    out = []
    for n in names or tuple(CASES):
        if n not in CASES:
            raise KirinError(f"Unknown suite case {n!r}; known: {', '.join(CASES)}.")
        out.extend(case_rotation_scale(a, count=1) if quick and n == "rotation_scale" else CASES[n](a))
    return out


# ---- leave-one-species-out templates -------------------------------------------------------------------------
_TEMPLATES: dict[tuple[str, ...], BodyModel] = {}


def _template_key(species: tuple[str, ...]) -> str:
    """Disk-cache key: the species set plus a digest of the builder's code and the shared data it reads."""
    from ..data import quaternius, template
    h = hashlib.sha1()
    for mod in (template, quaternius):
        h.update(Path(mod.__file__).read_bytes())
    for sp in species:
        p = quaternius.data_dir() / quaternius.FILES[sp]
        h.update(f"{sp}:{p.stat().st_size if p.exists() else 0}".encode())
    return f"{'-'.join(species)}_{h.hexdigest()[:12]}"


def template_without(left_out: tuple[str, ...] | str, cache_dir: str | os.PathLike | None = None) -> BodyModel:
    """The template built from every shared species but ``left_out`` (:func:`kirin_core.data.template.build`),
    cached in memory for the process and, with ``cache_dir``, as ``.npz`` there. Always read back through the
    body-model file format (float32 arrays, as the shipped template is), so cached and fresh builds rig alike."""
    from ..data import quaternius
    from ..data.template import build
    out = (left_out,) if isinstance(left_out, str) else tuple(left_out)
    keep = tuple(s for s in quaternius.SPECIES if s not in out)
    if keep in _TEMPLATES:
        return _TEMPLATES[keep]
    path = Path(cache_dir) / f"template_{_template_key(keep)}.npz" if cache_dir else None
    if path is not None and path.exists():
        model = load_body_model(path)
    else:
        model, _ = build(log=lambda m: None, species=keep)
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            model.save(path, overwrite=True)
            model = load_body_model(path)
        else:
            with tempfile.TemporaryDirectory() as tmp:
                p = model.save(Path(tmp) / "template.npz")
                model = load_body_model(p)
    _TEMPLATES[keep] = model
    return model


loo_template = template_without


def default_cache_dir() -> Path:
    return Path(__file__).resolve().parents[2] / ".cache" / "rig_suite"


# ---- measuring ------------------------------------------------------------------------------------------------
@dataclass
class SuiteRow:
    species: str
    perturbation: str
    case: str
    template: str               # which species the template was built without
    vertices: int
    expect: str
    refused: bool
    confidence: float
    orientation_ok: bool | None
    up_error_deg: float
    forward_error_deg: float
    joint_error_pct: float
    agreement_pct: float        # dominant-joint agreement over the groups the artist rig resolves (area-weighted)
    agreement_all_pct: float    # over all groups
    bleed_pct: float            # cross-leg bleed, % of the animal's vertices
    seconds: float
    outcome: str = ""
    note: str = ""
    error: str = ""
    warnings: list[str] = field(default_factory=list)
    floor_median_pct: float = float("nan")   # a 10-s walk: the lowest point's height above the floor, % of height
    floor_worst_pct: float = float("nan")    # ... its most negative frame (into the floor)


def body_frame(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(forward, up) unit vectors of a 35-joint skeleton's trunk: forward from the hips to the shoulders, up from the
    four paws to the leg tops, made perpendicular to forward. Kirin's rest frame gives (−Y, +Z)."""
    J = np.asarray(joints)
    hips = J[[JI["LLegBack1"], JI["RLegBack1"]]].mean(0)
    shoulders = J[[JI["LLeg1"], JI["RLeg1"]]].mean(0)
    feet = J[[JI["LFoot"], JI["RFoot"], JI["LFootBack"], JI["RFootBack"]]].mean(0)
    f = shoulders - hips
    f = f / max(np.linalg.norm(f), 1e-30)
    u = 0.5 * (hips + shoulders) - feet
    u = u - np.dot(u, f) * f
    return f, u / max(np.linalg.norm(u), 1e-30)


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(float(np.clip(np.dot(a, b), -1.0, 1.0))))


def evaluate_case(case: Case, model: BodyModel, template: str = "") -> SuiteRow:
    """Rig one case with ``model`` and measure it against its landmarks and the artist's skin."""
    nan = float("nan")
    t0 = time.perf_counter()
    try:
        mesh = check_mesh(case.vertices, case.faces, case.name)
        rig = rig_mesh(mesh, model)
    except KirinError as exc:
        return SuiteRow(case.species, case.perturbation, case.name, template, len(case.vertices), case.expect, True,
                        0.0, None, nan, nan, nan, nan, nan, nan, time.perf_counter() - t0, outcome="refused (error)",
                        note=case.note, error=str(exc))
    dt = time.perf_counter() - t0
    conf = float(rig.fit.confidence)
    reason = refusal_reason(rig)
    refused = reason is not None
    ok, up_err, fwd_err, jerr = None, nan, nan, nan
    agree, agree_all, bleed = nan, nan, nan
    outcome = "refused" if refused else "rigged"
    if case.landmarks is not None:
        bl = case.body_length
        jerr = 100 * float(np.linalg.norm(rig.fit.joints - case.landmarks, axis=1).mean() / bl)
        f_fit, u_fit = body_frame(rig.fit.joints)
        f_true, u_true = body_frame(case.landmarks)
        up_err, fwd_err = _angle(u_fit, u_true), _angle(f_fit, f_true)
        ok = bool(up_err < ORIENTATION_TOLERANCE_DEG and fwd_err < ORIENTATION_TOLERANCE_DEG)
        if case.other_landmarks is not None:
            e2 = 100 * float(np.linalg.norm(rig.fit.joints - case.other_landmarks, axis=1).mean() / bl)
            which = ("the first (largest) animal" if jerr < min(e2, 15.0) else
                     "the other animal" if e2 < min(jerr, 15.0) else "both at once (straddled)")
            outcome = ("refused" if refused else "rigged") + f"; fit on {which} ({jerr:.1f} % / {e2:.1f} %)"
    if case.source is not None and case.landmarks is not None:
        a = _asset(case.species)
        idx = np.flatnonzero(case.source >= 0)
        artist = a.weights35[case.source[idx]]
        ours = np.asarray(rig.weights[idx], np.float64)
        covered = artist.sum(1) > 0.5
        area = vertex_areas(case.vertices, np.asarray(case.faces, np.int64))[idx] * covered
        ours_g, theirs_g = np.argmax(group_weights(ours), 1), np.argmax(group_weights(artist), 1)
        merge = resolved_group_map(artist[covered], area[covered])
        agree_all = 100 * float((area * (ours_g == theirs_g)).sum() / area.sum())
        agree = 100 * float((area * (merge[ours_g] == merge[theirs_g])).sum() / area.sum())
        labels = joint_regions()[np.argmax(artist, 1)]
        bleed = 100 * bleed_report(ours, labels)["leg_leg"]
    floor_med, floor_worst = floor_contact(rig, case) if (ok and not refused and case.other_landmarks is None) \
        else (nan, nan)
    return SuiteRow(case.species, case.perturbation, case.name, template, len(case.vertices), case.expect, refused,
                    conf, ok, up_err, fwd_err, jerr, agree, agree_all, bleed, dt, outcome=outcome, note=case.note,
                    error=reason or "", warnings=list(rig.warnings), floor_median_pct=floor_med,
                    floor_worst_pct=floor_worst)


def run_suite(species: tuple[str, ...] | None = None, cases: tuple[str, ...] | None = None,
              non_quadrupeds: tuple[str, ...] | None = None, quick: bool = False,
              cache_dir: str | os.PathLike | None = None, progress: Progress | None = None) -> list[SuiteRow]:
    """Generate and rig the suite: for each species its cases with the template built without it, then the
    non-quadrupeds with each of those templates. ``quick``: :data:`QUICK_SPECIES`, :data:`QUICK_CASES` (one
    rotation case) and the sphere — one template build, well under a minute."""
    from ..data import quaternius
    if quick:
        species = species or QUICK_SPECIES
        cases = cases or QUICK_CASES
        non_quadrupeds = non_quadrupeds or QUICK_NON_QUADRUPEDS
    species = tuple(species or quaternius.SPECIES)
    report = progress or (lambda f, m: None)
    rows: list[SuiteRow] = []
    nq = non_quadruped_cases(non_quadrupeds)
    for i, sp in enumerate(species):
        report(i / len(species), f"template without {sp}")
        model = template_without(sp, cache_dir)
        todo = generate_cases(sp, cases, quick=quick) + nq
        for k, c in enumerate(todo):
            row = evaluate_case(c, model, template=f"without {sp}")
            rows.append(row)
            report((i + (k + 1) / len(todo)) / len(species), f"{c.name}: {_brief(row)}")
    return rows


def _brief(r: SuiteRow) -> str:
    bits = [f"conf {r.confidence:.2f}", "refused" if r.refused else "rigged"]
    if r.orientation_ok is not None:
        bits += [f"orient {'ok' if r.orientation_ok else 'WRONG'}", f"joint err {r.joint_error_pct:.1f} %"]
    return ", ".join(bits) + f", {r.seconds:.1f} s"


# ---- reporting ------------------------------------------------------------------------------------------------
def _finite(xs) -> list[float]:
    return [float(x) for x in xs if x is not None and np.isfinite(x)]


def summarise(rows: list[SuiteRow]) -> list[dict]:
    """One dict per perturbation (in report order): counts, means and worst cases."""
    order = {n: i for i, n in enumerate(list(FAMILY))}
    groups: dict[str, list[SuiteRow]] = {}
    for r in sorted(rows, key=lambda r: order.get(r.perturbation, len(order))):
        groups.setdefault(r.perturbation, []).append(r)
    out = []
    for name, rs in groups.items():
        oriented = [r for r in rs if r.orientation_ok is not None]
        je = [(r.joint_error_pct, r.case) for r in rs if np.isfinite(r.joint_error_pct)]
        ag, bl = _finite(r.agreement_pct for r in rs), _finite(r.bleed_pct for r in rs)
        worst = max(je) if je else (float("nan"), "")
        out.append({
            "family": FAMILY.get(name, ""), "perturbation": name, "cases": len(rs),
            "expect": rs[0].expect,
            "orientation_right_pct": 100 * float(np.mean([r.orientation_ok for r in oriented])) if oriented else None,
            "mean_joint_error_pct": float(np.mean([e for e, _ in je])) if je else None,
            "worst_joint_error_pct": worst[0] if je else None, "worst_case": worst[1],
            "mean_agreement_pct": float(np.mean(ag)) if ag else None,
            "min_agreement_pct": float(np.min(ag)) if ag else None,
            "mean_bleed_pct": float(np.mean(bl)) if bl else None,
            "max_bleed_pct": float(np.max(bl)) if bl else None,
            "mean_confidence": float(np.mean([r.confidence for r in rs])),
            "refused": int(sum(r.refused for r in rs)),
            "mean_seconds": float(np.mean([r.seconds for r in rs])),
        })
    return out


def overall(rows: list[SuiteRow]) -> dict:
    """The issue's targets measured over the whole suite."""
    quad = [r for r in rows if r.expect != "refuse"]
    one = [r for r in quad if r.expect == "rig"]
    je = _finite(r.joint_error_pct for r in one)
    ag = _finite(r.agreement_pct for r in one)
    bl = _finite(r.bleed_pct for r in one)
    fl = [(r.floor_worst_pct, r.floor_median_pct, r.case) for r in one if np.isfinite(r.floor_worst_pct)]
    oriented = [r for r in one if r.orientation_ok is not None]
    loo = [r for r in rows if r.perturbation == "loo"]
    nq = [r for r in rows if r.expect == "refuse"]
    return {
        "quadruped_cases": len(one),
        "orientation_right_pct": 100 * float(np.mean([r.orientation_ok for r in oriented])) if oriented else None,
        "mean_joint_error_pct": float(np.mean(je)) if je else None,
        "max_joint_error_pct": float(np.max(je)) if je else None,
        "cases_over_8pct": int(sum(e > 8.0 for e in je)),
        "loo_max_joint_error_pct": max(_finite(r.joint_error_pct for r in loo), default=None),
        "min_agreement_pct": float(np.min(ag)) if ag else None,
        "mean_agreement_pct": float(np.mean(ag)) if ag else None,
        "max_bleed_pct": float(np.max(bl)) if bl else None,
        "floor_cases": len(fl),
        "floor_worst_pct": min(fl)[0] if fl else None, "floor_worst_case": min(fl)[2] if fl else "",
        "floor_max_median_pct": max(abs(m) for _, m, _ in fl) if fl else None,
        "floor_within_1pct": int(sum(w > -1.0 and abs(m) < 1.0 for w, m, _ in fl)),
        "quadrupeds_refused": int(sum(r.refused for r in one)),
        # Silent failures: accepted although the skeleton is wrong (orientation, or joint error over 8 %) — and the
        # converse, refused although the rig is within the 8 % with the right orientation.
        "accepted_but_wrong": [r.case for r in quad if not r.refused and _bad(r)],
        "refused_but_right": [r.case for r in one if r.refused and not _bad(r)],
        "non_quadrupeds_refused": f"{sum(r.refused for r in nq)}/{len(nq)}",
        "refuse_confidence": REFUSE_CONFIDENCE,
    }


def _bad(r: SuiteRow) -> bool:
    return r.orientation_ok is False or not (r.joint_error_pct <= 8.0)


def _f(x, fmt: str = "{:.1f}") -> str:
    return "—" if x is None or (isinstance(x, float) and not np.isfinite(x)) else fmt.format(x)


def format_markdown(rows: list[SuiteRow], detail: bool = True) -> str:
    """The suite as markdown: a table per perturbation (means and worst case), the targets, and the per-case rows."""
    lines = ["| family | perturbation | cases | orientation right | joint error mean % | worst % (case) | "
             "agreement mean % (min) | bleed mean % (max) | confidence mean | refused | s / case |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in summarise(rows):
        worst = f"{_f(s['worst_joint_error_pct'])} ({s['worst_case'].split('/')[0]})" \
            if s["worst_joint_error_pct"] is not None else "—"
        agree = f"{_f(s['mean_agreement_pct'])} ({_f(s['min_agreement_pct'])})" \
            if s["mean_agreement_pct"] is not None else "—"
        bleed = f"{_f(s['mean_bleed_pct'], '{:.2f}')} ({_f(s['max_bleed_pct'], '{:.2f}')})" \
            if s["mean_bleed_pct"] is not None else "—"
        orient = _f(s["orientation_right_pct"], "{:.0f} %")
        refused = f"{s['refused']}/{s['cases']}" + (" (must be all)" if s["expect"] == "refuse" else "")
        lines.append(f"| {s['family']} | {s['perturbation']} | {s['cases']} | {orient} | "
                     f"{_f(s['mean_joint_error_pct'])} | {worst} | {agree} | {bleed} | "
                     f"{_f(s['mean_confidence'], '{:.2f}')} | {refused} | {_f(s['mean_seconds'])} |")
    o = overall(rows)
    lines += ["", "Over all single-animal quadruped cases, against the issue's targets:", "",
              "| measure | suite | target |", "|---|---|---|",
              f"| orientation right | {_f(o['orientation_right_pct'], '{:.0f} %')} | 100 % |",
              f"| mean joint error | {_f(o['mean_joint_error_pct'])} % | ≤ 4 % |",
              f"| worst joint error | {_f(o['max_joint_error_pct'])} % ({o['cases_over_8pct']} cases over 8 %) | "
              "≤ 8 % |",
              f"| leave-one-species-out, worst species | {_f(o['loo_max_joint_error_pct'])} % | ≤ 4 % |",
              f"| dominant-joint agreement, min (mean) | {_f(o['min_agreement_pct'])} % "
              f"({_f(o['mean_agreement_pct'])} %) | ≥ 85 % |",
              f"| cross-leg bleed, max | {_f(o['max_bleed_pct'], '{:.2f}')} % | ≤ 0.5 % |",
              f"| floor, 10-s walk on every rigged case: within 1 % of height (median frame, deepest frame) | "
              f"{o['floor_within_1pct']}/{o['floor_cases']}; deepest {_f(o['floor_worst_pct'], '{:.2f}')} % "
              f"({o['floor_worst_case']}), largest median offset {_f(o['floor_max_median_pct'], '{:.2f}')} % | "
              "all |",
              f"| quadrupeds refused (confidence < {REFUSE_CONFIDENCE:.2f} or not-a-quadruped) | "
              f"{o['quadrupeds_refused']}/{o['quadruped_cases']} | 0 |",
              f"| non-quadrupeds refused | {o['non_quadrupeds_refused']} | all |",
              f"| accepted although wrong (orientation, or joint error > 8 %) | {len(o['accepted_but_wrong'])} "
              f"{_cases(o['accepted_but_wrong'])} | 0 |",
              f"| refused although right (≤ 8 %, oriented) | {len(o['refused_but_right'])}/"
              f"{o['quadruped_cases']} | 0 |"]
    if detail:
        lines += ["", "Per case:", "",
                  "| case | template | vertices | orient (up°/fwd°) | joint error % | agreement % | bleed % | "
                  "floor % (median / deepest) | confidence | outcome | s | note |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in rows:
            orient = "—" if r.orientation_ok is None else \
                f"{'ok' if r.orientation_ok else '**wrong**'} ({r.up_error_deg:.0f}/{r.forward_error_deg:.0f})"
            note = r.note + (f" {r.error}" if r.outcome == "refused (error)" else "")
            floor = "—" if not np.isfinite(r.floor_median_pct) else \
                f"{r.floor_median_pct:+.2f} / {r.floor_worst_pct:+.2f}"
            lines.append(f"| {r.case} | {r.template} | {r.vertices:,} | {orient} | {_f(r.joint_error_pct)} | "
                         f"{_f(r.agreement_pct)} | {_f(r.bleed_pct, '{:.2f}')} | {floor} | {r.confidence:.2f} | "
                         f"{r.outcome} | {r.seconds:.1f} | {note} |")
    return "\n".join(lines)


def _cases(names: list[str]) -> str:
    return f"({', '.join(names)})" if names else ""


def _clean(x):
    if isinstance(x, float) and not np.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_clean(v) for v in x]
    return x


def to_json(rows: list[SuiteRow]) -> str:
    """Rows, per-perturbation summary and the overall figures as JSON (NaN → null)."""
    return json.dumps(_clean({"refuse_confidence": REFUSE_CONFIDENCE, "targets": TARGETS,
                              "overall": overall(rows), "summary": summarise(rows),
                              "rows": [asdict(r) for r in rows]}), indent=1)


def cli_suite(args) -> int:
    """`kirin eval rig --suite [--quick] [--json]`: print the suite's markdown (or JSON). Templates are cached under
    ``.cache/rig_suite``; progress goes to stderr."""
    quick = bool(getattr(args, "quick", False))

    def progress(f, m):
        print(f"[{100 * f:5.1f} %] {m}", file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    rows = run_suite(quick=quick, cache_dir=default_cache_dir(), progress=progress)
    if getattr(args, "json", False):
        print(to_json(rows))
    else:
        print(format_markdown(rows))
        print(f"\n{len(rows)} cases in {time.perf_counter() - t0:.0f} s.")
    return 0


__all__ = ["CASES", "Case", "NON_QUADRUPEDS", "REFUSE_CONFIDENCE", "SuiteRow", "body_frame", "cli_suite",
           "evaluate_case", "format_markdown", "generate_cases", "loo_template", "non_quadruped_cases",
           "posed_asset", "run_suite", "summarise", "template_without", "to_json"]
