"""Procedural geometry for the suite's cases: mesh merging (extra triangles marked as added), tapered tubes,
ellipsoids, boxes, capsules, ground grids, and the three non-quadruped meshes the rig must refuse. Plain arrays in,
arrays out, so every case generator shares one set of primitives."""
from __future__ import annotations

import numpy as np

from ...body.rotations import rotation_between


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
