"""Step 2 of the build: the procedural base mesh.

An implicit surface — a smooth union of round cones along the canonical bones, flattened ellipsoidal ears — is
polygonised by surface nets on an x-symmetric grid (≈4k vertices, even, watertight), Taubin-smoothed, made exactly
mirror-symmetric and labelled by body part; the ears are refined twice so that the ear modes have vertices to work
with.
"""
from __future__ import annotations

import numpy as np

from ...body.skeleton import JOINT_NAMES, NUM_JOINTS, bone_child
from ...errors import KirinError
from .geometry import mirror_faces, mirror_map, refine, surface_nets, symmetrise, uniform_laplacian
from .skeleton import JI, PARTS, leaf_tails, part_of_joint, segment_param


def primitive_field(P: np.ndarray, J: np.ndarray, T: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Per-primitive signed distances (N, 35): round cones along the bones, flat ellipsoidal ears."""
    u, dist = segment_param(P, J, T)
    rt = np.array([r[bone_child(j)] if bone_child(j) is not None else 0.6 * r[j] for j in range(NUM_JOINTS)])
    for j in range(NUM_JOINTS):
        if JOINT_NAMES[j] in ("LFoot", "RFoot", "LFootBack", "RFootBack"):
            rt[j] = r[j]
    rad = r[None] * (1 - u) + rt[None] * u
    D = dist - rad
    for name in ("LEar", "REar"):  # ears: ellipsoid, long along the ear, flattened front-to-back
        e, L = ear_coords(P, J, T, name)
        D[:, JI[name]] = (np.linalg.norm(e, axis=1) - 1.0) * 0.16 * L
    return D


def ear_coords(P: np.ndarray, J: np.ndarray, T: np.ndarray, name: str) -> tuple[np.ndarray, float]:
    """Ellipsoid coordinates of points for an ear (|e| = 1 on its surface) and its half-length."""
    j = JI[name]
    c = 0.5 * (J[j] + T[j])
    ax = T[j] - J[j]
    L = np.linalg.norm(ax) * 0.55 + 1e-9
    ax /= np.linalg.norm(ax) + 1e-12
    fwd = np.array([0.0, -1.0, 0.0])
    fwd -= ax * (fwd @ ax)
    fwd /= np.linalg.norm(fwd)
    side = np.cross(ax, fwd)
    q = P - c
    return np.stack([q @ ax / L, q @ side / (0.42 * L), q @ fwd / (0.16 * L)], axis=1), L


def smooth_min(D: np.ndarray, k: float) -> np.ndarray:
    """Smooth minimum over columns (exponential, stable)."""
    m = D.min(axis=1, keepdims=True)
    return (m - k * np.log(np.exp(-(D - m) / k).sum(axis=1, keepdims=True)))[:, 0]


def base_mesh(Jc: np.ndarray, off: np.ndarray, r: np.ndarray, target_vertices: int = 4000):
    """The labelled base mesh around the canonical skeleton: ``(V, F, mirror, label, tails)``."""
    T = leaf_tails(Jc, 1.0, {j: off[j] for j in range(NUM_JOINTS)})
    pts = np.concatenate([Jc, T])
    lo, hi = pts.min(0) - r.max() - 0.05, pts.max(0) + r.max() + 0.05
    lo[0], hi[0] = -max(-lo[0], hi[0]), max(-lo[0], hi[0])

    def field_mesh(h):
        n = np.ceil((hi - lo) / h).astype(int) + 1
        n[0] += (n[0] + 1) % 2  # odd count → a grid plane at x = 0, exactly symmetric coordinates
        axes = [(np.arange(n[c]) - (n[c] - 1) / 2.0) * h + (0.0 if c == 0 else 0.5 * (lo[c] + hi[c])) for c in range(3)]
        G = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        D = np.concatenate([primitive_field(G[i:i + 200000], Jc, T, r) for i in range(0, len(G), 200000)])
        Fv = smooth_min(D, 0.012).reshape(n)
        Fv = np.minimum(Fv, Fv[::-1])  # exact x symmetry
        origin = np.array([axes[0][0], axes[1][0], axes[2][0]])
        return surface_nets(Fv, origin, h)

    h0 = 0.03
    v0, _ = field_mesh(h0)
    h = h0 * np.sqrt(len(v0) / target_vertices)
    # Exact ties can leave the polygonisation at one grid size without a mirror-symmetric triangulation (it happened
    # for a template built without the horse); a grid 1–2 % finer or coarser then serves. The shipped build succeeds
    # at the first size.
    for k, factor in enumerate((1.0, 1.01, 0.99, 1.02, 0.98)):
        try:
            return _finish_base_mesh(*field_mesh(h * factor), Jc, T, r)
        except KirinError:
            if k == 4:
                raise


def _finish_base_mesh(V, F, Jc, T, r):
    """The largest component of the polygonised field, smoothed, exactly mirror-symmetric, labelled by body part."""
    # Keep the largest connected component.
    import trimesh
    mesh = trimesh.Trimesh(V, F, process=True)
    parts = mesh.split(only_watertight=False)
    mesh = max(parts, key=lambda m: len(m.vertices))
    V, F = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
    if mesh.volume < 0:
        F = F[:, ::-1]
    mirror = mirror_map(V, 1e-6)
    L = uniform_laplacian(len(V), F)
    for _ in range(10):  # Taubin smoothing
        V = V - 0.5 * (L @ V)
        V = V + 0.53 * (L @ V)
    V = symmetrise(V, mirror)
    V[mirror == np.arange(len(V)), 0] = 0.0
    D = primitive_field(V, Jc, T, r)
    part = part_of_joint()
    for name in ("LEar", "REar"):  # the flat ellipsoid's field underestimates distances along its axis: an ear
        far = np.linalg.norm(ear_coords(V, Jc, T, name)[0], axis=1) > 1.5  # vertex must be near the ear itself
        D[far, JI[name]] = np.inf
    label = np.array([part[JOINT_NAMES[j]] for j in np.argmin(D, axis=1)])
    swap = {p: p.replace("L", "\0").replace("R", "L").replace("\0", "R") for p in PARTS}
    right = V[:, 0] < 0  # exactly mirrored labels (near-ties of the field could differ between the two sides)
    label[right] = [swap[p] for p in label[mirror[right]]]
    # The ears are small on the grid: refine them twice (1→4 inside, conforming splits around) so that large ear
    # modes (a rabbit's, an elephant's) have vertices to work with.
    F = mirror_faces(V, F, mirror)
    for _ in range(2):
        V, F, label = refine(V, F, label, np.isin(label, ("earL", "earR")))
    mirror = mirror_map(V, 1e-6)
    return V, F, mirror, label, T
