"""Cases with geometry added to the animal (antlers, horns, tusks, long ears, a mane, a saddle), merged into the
mesh as extra triangles and placed from the artist rig of the asset."""
from __future__ import annotations

import numpy as np

from ...body.skeleton import JOINT_INDEX as JI
from .assets import Case, _Asset, _case, _seed
from .shapes import _box, _ellipsoid, _merge, tube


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
