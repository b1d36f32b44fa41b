"""Builder of the shipped licence-clean template ``models/kirin_quadruped.npz`` (DESIGN.md §3), and its evaluation.

Run ``kirin template build [--out PATH] [--overwrite]`` (or ``python -m kirin_core.data.template``); it is
deterministic and takes well under a minute. Method:

1. **Canonical skeleton**: the seven CC0 Quaternius species (:mod:`kirin_core.data.quaternius`) give our 35 rest joints
   through the one bone map; they are normalised to unit body length, averaged and made exactly left/right symmetric.
2. **Procedural base mesh**: an implicit surface — a smooth union of round cones along the canonical bones (radii
   measured on the species meshes: the median distance of each bone's skinned vertices to the bone), flattened
   ellipsoidal ears — polygonised by naive *surface nets* on an x-symmetric grid (≈4k vertices, even, watertight),
   Taubin-smoothed and made exactly mirror-symmetric. Every vertex knows its body part (the primitive it belongs to).
3. **LBS weights** on the base: inverse-distance (power 6) to the bone segments, restricted per body part (a leg can only
   take its own chain and the spine joint it hangs from, torso vertices only take the leg of their side), Laplacian
   smoothed, pruned below 1e-3, and only the dominant leg chain kept per vertex (no cross-leg bleeding).
4. **Registration** onto each species: a skeleton-driven warp (each vertex follows its bones from the canonical to the
   species skeleton, cross-sections scaled by the body-length ratio), then non-rigid ICP (bidirectional closest points
   with normal compatibility, uniform-Laplacian regularisation towards the warped shape with a decreasing stiffness,
   one sparse factorisation per iteration), then mirror-symmetrised. This puts all seven species in correspondence.
5. **Shape space**: ``v_template`` = the mean of the registered species; 6 PCA directions of the species (unit-variance
   β, every species reproduced exactly), ``size`` (+10 % per unit, scaling about the ground point under the root), and
   eleven named proportion modes built by skeleton-driven deformations of the template (front/hind leg length, body
   length, neck length, head size, snout length, tail length, girth, ear size, leg thickness, tail thickness) and
   three target modes that reach a shape at 1 (``ear_length``: a rabbit's ear, ``ear_flap``: an elephant's ear,
   ``trunk``). The ears are refined twice in the base mesh so that these have vertices to work with.
6. **J_regressor**: each joint is a non-negative weighted mean of vertices that surround it (the nearest one of the
   allowed body parts in each of 26 direction cones) that reproduces the template joint (NNLS with a pull towards
   uniform weights), so joints move with shape.
7. **Keypoints** as vertex sets and **presets**: the 7 species, the paper's 23 categories and SMAL's 5 families; those
   without a mesh are composed from species presets, ``size`` and proportion modes (see :data:`COMPOSED`).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.optimize import nnls
from scipy.sparse.linalg import factorized
from scipy.spatial import cKDTree

from ..body.model import BodyModel, body_length, default_model_path, load_body_model
from ..body.skeleton import JOINT_INDEX, JOINT_NAMES, MIRROR_PAIRS, NUM_JOINTS, PARENTS, bone_child
from ..errors import KirinError
from . import quaternius as qz

JI = JOINT_INDEX
TORSO = ("root", "pelvis0", "spine", "spine0", "spine1", "spine2", "spine3")
TAIL = tuple(f"Tail{k}" for k in range(1, 8))
LEGS = {f"{s}{p}": tuple(f"{s}{n}" for n in names) for s in "LR"
        for p, names in (("F", ("Leg1", "Leg2", "Leg3", "Foot")), ("H", ("LegBack1", "LegBack2", "LegBack3", "FootBack")))}
# Body parts: name → the joints whose primitives form it, and the joints its vertices may be weighted to.
PARTS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "torso": (TORSO, TORSO + ("Neck", "Tail1", "LLeg1", "RLeg1", "LLegBack1", "RLegBack1")),
    "head": (("Neck", "Head", "Mouth"), ("spine3", "Neck", "Head", "Mouth", "LEar", "REar")),
    "tail": (TAIL, ("root", "pelvis0") + TAIL),
    **{f"ear{s}": ((f"{s}Ear",), ("Head", f"{s}Ear")) for s in "LR"},
    **{f"leg{k}": (v, (("spine2", "spine3") if k[1] == "F" else ("root", "pelvis0")) + v) for k, v in LEGS.items()},
}
SPECIES_DIRS = 6
SIZE_UNIT = 0.10
MODES = ("front_leg_length", "hind_leg_length", "body_length", "neck_length", "head_size", "snout_length",
         "tail_length", "girth", "ear_size", "leg_thickness", "tail_thickness", "ear_length", "ear_flap", "trunk")
KEYPOINTS = ("nose", "left_eye", "right_eye", "left_ear_tip", "right_ear_tip", "withers", "tail_base", "tail_tip",
             "left_front_paw", "right_front_paw", "left_back_paw", "right_back_paw", "left_elbow", "right_elbow",
             "left_knee", "right_knee")


# ---------------------------------------------------------------------------------------------------------------------
# geometry helpers
def _mirror_joints(J: np.ndarray) -> np.ndarray:
    """Exactly symmetric joints: left = mean(left, mirrored right), right = mirrored left, centre on x = 0."""
    J = J.copy()
    M = np.array([-1.0, 1.0, 1.0])
    paired = set()
    for a, b in MIRROR_PAIRS:
        ia, ib = JI[a], JI[b]
        left = 0.5 * (J[ia] + J[ib] * M)
        J[ia], J[ib] = left, left * M
        paired |= {ia, ib}
    for j in range(NUM_JOINTS):
        if j not in paired:
            J[j, 0] = 0.0
    return J


def _leaf_tails(J: np.ndarray, scale: float, offsets: dict[int, np.ndarray]) -> np.ndarray:
    """Bone tails (35, 3): the child joint, or for leaves head + a canonical offset × scale."""
    T = np.zeros_like(J)
    for j in range(NUM_JOINTS):
        c = bone_child(j)
        T[j] = J[c] if c is not None else J[j] + scale * offsets[j]
    return T


def _segment_param(P: np.ndarray, A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For points (N, 3) and segments (K, 3)-(K, 3): parameters u (N, K) in [0, 1] and distances (N, K)."""
    d = B - A
    L2 = np.maximum(np.sum(d * d, axis=1), 1e-18)
    u = np.clip(np.einsum("nkc,kc->nk", P[:, None, :] - A[None], d) / L2, 0, 1)
    closest = A[None] + u[..., None] * d[None]
    return u, np.linalg.norm(P[:, None, :] - closest, axis=2)


def skeleton_warp(V: np.ndarray, W: np.ndarray, J0: np.ndarray, T0: np.ndarray, J1: np.ndarray, T1: np.ndarray,
                  radial: np.ndarray | float = 1.0) -> np.ndarray:
    """Move vertices with their bones: v' = Σ_j w_j [p'_j(u) + s_j (v − p_j(u))] for bones J→T (0) → (1)."""
    radial = np.broadcast_to(np.asarray(radial, np.float64), (NUM_JOINTS,))
    active = np.flatnonzero(W.sum(0) > 0)
    u, _ = _segment_param(V, J0[active], T0[active])
    p0 = J0[active][None] + u[..., None] * (T0 - J0)[active][None]
    p1 = J1[active][None] + u[..., None] * (T1 - J1)[active][None]
    moved = p1 + radial[active][None, :, None] * (V[:, None, :] - p0)
    return np.einsum("nk,nkc->nc", W[:, active], moved)


def _uniform_laplacian(n: int, faces: np.ndarray) -> sp.csr_matrix:
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.concatenate([e, e[:, ::-1]])
    A = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    A.data[:] = 1.0
    deg = np.asarray(A.sum(1)).ravel()
    return (sp.identity(n) - sp.diags(1.0 / np.maximum(deg, 1)) @ A).tocsr()


def _vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    n = np.zeros_like(V)
    for k in range(3):
        np.add.at(n, F[:, k], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def sample_surface(V: np.ndarray, F: np.ndarray, count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Area-uniform random surface points and their face normals (deterministic for a seed)."""
    rng = np.random.default_rng(seed)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    cr = np.cross(b - a, c - a)
    area = np.linalg.norm(cr, axis=1)
    fi = rng.choice(len(F), size=count, p=area / area.sum())
    r1, r2 = rng.random(count), rng.random(count)
    s = np.sqrt(r1)
    pts = (1 - s)[:, None] * a[fi] + (s * (1 - r2))[:, None] * b[fi] + (s * r2)[:, None] * c[fi]
    return pts, cr[fi] / np.maximum(area[fi], 1e-18)[:, None]


# ---------------------------------------------------------------------------------------------------------------------
# surface nets
def surface_nets(F: np.ndarray, origin: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Polygonise the zero level of a sampled field (negative inside) into a triangle mesh (naive surface nets)."""
    inside = F < 0
    nx, ny, nz = F.shape
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    cin = np.stack([inside[i:nx - 1 + i, j:ny - 1 + j, k:nz - 1 + k] for i, j, k in corners], axis=-1)
    active = cin.any(-1) & ~cin.all(-1)
    cells = np.argwhere(active)
    index = -np.ones(active.shape, np.int64)
    index[tuple(cells.T)] = np.arange(len(cells))
    edges = [(a, b) for a in range(8) for b in range(a + 1, 8) if np.abs(corners[a] - corners[b]).sum() == 1]
    acc = np.zeros((len(cells), 3))
    cnt = np.zeros(len(cells))
    for a, b in edges:
        pa, pb = cells + corners[a], cells + corners[b]
        fa, fb = F[tuple(pa.T)], F[tuple(pb.T)]
        x = (fa < 0) != (fb < 0)
        t = np.where(x, fa / np.where(x, fa - fb, 1.0), 0.0)
        acc += np.where(x[:, None], pa + t[:, None] * (pb - pa), 0.0)
        cnt += x
    verts = origin + h * acc / np.maximum(cnt, 1)[:, None]
    quads = []
    for axis in range(3):
        o1, o2 = [a for a in range(3) if a != axis]
        sl = [slice(None)] * 3
        sl[axis] = slice(0, -1)
        lo = inside[tuple(sl)]
        sl[axis] = slice(1, None)
        hi = inside[tuple(sl)]
        cross = lo != hi
        for s in (o1, o2):  # the quad needs cells on both sides
            sl2 = [slice(None)] * 3
            sl2[s] = 0
            cross[tuple(sl2)] = False
            sl2[s] = -1
            cross[tuple(sl2)] = False
        e = np.argwhere(cross)
        out_lo = lo[tuple(e.T)]  # inside at the low end → outward normal +axis

        def cell(d1, d2):
            c = e.copy()
            c[:, o1] -= d1
            c[:, o2] -= d2
            return index[tuple(c.T)]
        q = np.stack([cell(1, 1), cell(0, 1), cell(0, 0), cell(1, 0)], axis=1)
        if axis == 1:  # (o1, o2) = (x, z) is clockwise seen from +y
            q = q[:, ::-1]
        q = np.where(out_lo[:, None], q, q[:, ::-1])
        quads.append(q)
    q = np.concatenate(quads)
    d1 = np.linalg.norm(verts[q[:, 0]] - verts[q[:, 2]], axis=1)
    d2 = np.linalg.norm(verts[q[:, 1]] - verts[q[:, 3]], axis=1)
    t1 = np.where((d1 <= d2)[:, None], q[:, [0, 1, 2]], q[:, [0, 1, 3]])
    t2 = np.where((d1 <= d2)[:, None], q[:, [0, 2, 3]], q[:, [1, 2, 3]])
    return verts, np.concatenate([t1, t2]).astype(np.int64)


def _mirror_map(V: np.ndarray, tol: float) -> np.ndarray:
    d, m = cKDTree(V).query(V * np.array([-1.0, 1.0, 1.0]))
    if d.max() > tol:
        raise KirinError(f"The base mesh is not mirror-symmetric (a vertex is {d.max():.2g} from its mirror image).")
    return m


def _symmetrise(V: np.ndarray, mirror: np.ndarray) -> np.ndarray:
    return 0.5 * (V + V[mirror] * np.array([-1.0, 1.0, 1.0]))


# ---------------------------------------------------------------------------------------------------------------------
# build steps
def _canonical(assets: list[qz.QuaterniusAsset]):
    """Canonical normalised joints, leaf offsets and per-bone radii (unit body length)."""
    Js, offs, radii = [], [], []
    for a in assets:
        bl = float(body_length(a.joints))
        J = a.joints.copy()
        J[:, 1] -= a.joints[JI["root"], 1]
        J /= bl
        V = a.vertices.copy()
        V[:, 1] -= a.joints[JI["root"], 1]
        V /= bl
        jw = a.joint_weights()
        dom = np.argmax(jw, axis=1)
        off = np.zeros((NUM_JOINTS, 3))
        for j in range(NUM_JOINTS):
            if bone_child(j) is None:
                idx = np.flatnonzero(dom == j)
                name = JOINT_NAMES[j]
                if name.endswith("Ear") and len(idx) and any(b.startswith("Ear") for b in a.bone_names):
                    far = idx[np.argmax(np.linalg.norm(V[idx] - J[j], axis=1))]
                    off[j] = 0.85 * (V[far] - J[j])
                elif name.endswith("Ear"):
                    off[j] = np.nan
                elif name == "Tail7":
                    off[j] = J[j] - J[JI["Tail6"]]
                elif name == "Mouth":
                    off[j] = np.array([0.0, -0.02, 0.0])
                else:  # feet: a short forward toe
                    off[j] = np.array([0.0, -0.04, 0.0])
        T = _leaf_tails(J, 1.0, {j: np.nan_to_num(off[j]) for j in range(NUM_JOINTS)})
        u, dist = _segment_param(V, J, T)
        r = np.full(NUM_JOINTS, np.nan)
        for j in range(NUM_JOINTS):
            idx = np.flatnonzero((dom == j) & (jw[np.arange(len(V)), dom] > 0.6))
            if len(idx) >= 4:
                r[j] = np.median(dist[idx, j])
        Js.append(J)
        offs.append(off)
        radii.append(r)
    Jc = _mirror_joints(np.mean(Js, axis=0))
    off = np.nanmean(np.stack(offs), axis=0)
    r = np.nanmean(np.stack(radii), axis=0)
    for a, b in MIRROR_PAIRS:
        off[JI[b]] = off[JI[a]] * np.array([-1, 1, 1])
        r[JI[a]] = r[JI[b]] = np.nanmean([r[JI[a]], r[JI[b]]])
    for j in range(NUM_JOINTS):  # fill bones without skinned vertices from their parent
        if not np.isfinite(r[j]):
            r[j] = r[PARENTS[j]] if PARENTS[j] >= 0 else 0.12
    r[[JI[n] for n in TORSO]] = np.maximum(r[[JI[n] for n in TORSO]], 0.09)
    for n in ("root", "pelvis0", "spine"):  # the rump is as deep as the chest
        r[JI[n]] = max(r[JI[n]], 0.9 * r[JI["spine2"]])
    return Jc, off, r


def _primitive_field(P: np.ndarray, J: np.ndarray, T: np.ndarray, r: np.ndarray):
    """Per-primitive signed distances (N, 35): round cones along the bones, flat ellipsoidal ears."""
    u, dist = _segment_param(P, J, T)
    rt = np.array([r[bone_child(j)] if bone_child(j) is not None else 0.6 * r[j] for j in range(NUM_JOINTS)])
    for j in range(NUM_JOINTS):
        if JOINT_NAMES[j] in ("LFoot", "RFoot", "LFootBack", "RFootBack"):
            rt[j] = r[j]
    rad = r[None] * (1 - u) + rt[None] * u
    D = dist - rad
    for name in ("LEar", "REar"):  # ears: ellipsoid, long along the ear, flattened front-to-back
        e, L = _ear_coords(P, J, T, name)
        D[:, JI[name]] = (np.linalg.norm(e, axis=1) - 1.0) * 0.16 * L
    return D


def _ear_coords(P, J, T, name):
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


def _smin(D: np.ndarray, k: float) -> np.ndarray:
    """Smooth minimum over columns (exponential, stable)."""
    m = D.min(axis=1, keepdims=True)
    return (m - k * np.log(np.exp(-(D - m) / k).sum(axis=1, keepdims=True)))[:, 0]


def _base_mesh(Jc, off, r, target_vertices=4000):
    T = _leaf_tails(Jc, 1.0, {j: off[j] for j in range(NUM_JOINTS)})
    pts = np.concatenate([Jc, T])
    lo, hi = pts.min(0) - r.max() - 0.05, pts.max(0) + r.max() + 0.05
    lo[0], hi[0] = -max(-lo[0], hi[0]), max(-lo[0], hi[0])

    def field_mesh(h):
        n = np.ceil((hi - lo) / h).astype(int) + 1
        n[0] += (n[0] + 1) % 2  # odd count → a grid plane at x = 0, exactly symmetric coordinates
        axes = [(np.arange(n[c]) - (n[c] - 1) / 2.0) * h + (0.0 if c == 0 else 0.5 * (lo[c] + hi[c])) for c in range(3)]
        G = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        D = np.concatenate([_primitive_field(G[i:i + 200000], Jc, T, r) for i in range(0, len(G), 200000)])
        Fv = _smin(D, 0.012).reshape(n)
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
    mirror = _mirror_map(V, 1e-6)
    L = _uniform_laplacian(len(V), F)
    for _ in range(10):  # Taubin smoothing
        V = V - 0.5 * (L @ V)
        V = V + 0.53 * (L @ V)
    V = _symmetrise(V, mirror)
    V[mirror == np.arange(len(V)), 0] = 0.0
    D = _primitive_field(V, Jc, T, r)
    part_of_joint = {j: p for p, (js, _) in PARTS.items() for j in js}
    for name in ("LEar", "REar"):  # the flat ellipsoid's field underestimates distances along its axis: an ear
        far = np.linalg.norm(_ear_coords(V, Jc, T, name)[0], axis=1) > 1.5  # vertex must be near the ear itself
        D[far, JI[name]] = np.inf
    label = np.array([part_of_joint[JOINT_NAMES[j]] for j in np.argmin(D, axis=1)])
    swap = {p: p.replace("L", "\0").replace("R", "L").replace("\0", "R") for p in PARTS}
    right = V[:, 0] < 0  # exactly mirrored labels (near-ties of the field could differ between the two sides)
    label[right] = [swap[p] for p in label[mirror[right]]]
    # The ears are small on the grid: refine them twice (1→4 inside, conforming splits around) so that large ear
    # modes (a rabbit's, an elephant's) have vertices to work with.
    F = _mirror_faces(V, F, mirror)
    for _ in range(2):
        V, F, label = _refine(V, F, label, np.isin(label, ("earL", "earR")))
    mirror = _mirror_map(V, 1e-6)
    return V, F, mirror, label, T


def _mirror_faces(V, F, mirror):
    """The same mesh with the triangles wholly on the right replaced by the mirror images of those wholly on the left
    (surface nets splits a quad by its shorter diagonal, and exact ties can split mirrored quads differently)."""
    left, right = (V[F][:, :, 0] > 0).all(1), (V[F][:, :, 0] < 0).all(1)
    G = np.concatenate([F[~right], mirror[F[left]][:, ::-1]])
    if len(G) != len(F):
        raise KirinError("The base mesh's triangles could not be made mirror-symmetric.")
    e = np.sort(np.concatenate([G[:, [0, 1]], G[:, [1, 2]], G[:, [2, 0]]]), axis=1)
    _, cnt = np.unique(e, axis=0, return_counts=True)
    if np.any(cnt != 2):
        raise KirinError("The base mesh's triangles could not be made mirror-symmetric.")
    return G


def _refine(V, F, label, mask):
    """Split every edge of the triangles whose three vertices are in ``mask`` (red-green refinement, conforming).

    Triangles with three split edges become four, with one become two, with two become three (the shorter diagonal,
    so mirrored triangles split alike). New vertices are edge midpoints and take their edge's label."""
    tri = mask[F].all(1)
    e = np.sort(np.concatenate([F[tri][:, [0, 1]], F[tri][:, [1, 2]], F[tri][:, [2, 0]]]), axis=1)
    e = np.unique(e, axis=0)
    mid = {(int(a), int(b)): len(V) + k for k, (a, b) in enumerate(e)}
    V = np.concatenate([V, 0.5 * (V[e[:, 0]] + V[e[:, 1]])])
    label = np.concatenate([label, label[e[:, 0]]])

    def m(a, b):
        return mid.get((min(a, b), max(a, b)))
    out = []
    for a, b, c in F.tolist():
        ms = [m(a, b), m(b, c), m(c, a)]
        n = sum(x is not None for x in ms)
        if n == 0:
            out.append((a, b, c))
        elif n == 3:
            x, y, z = ms
            out += [(a, x, z), (x, b, y), (z, y, c), (x, y, z)]
        else:
            k = next(i for i in range(3) if (ms[i] is not None) and (n == 1 or ms[(i + 1) % 3] is not None))
            p, q, r = [(a, b, c)[(k + i) % 3] for i in range(3)]
            if n == 1:
                x = m(p, q)
                out += [(p, x, r), (x, q, r)]
            else:  # p-q and q-r split, r-p not
                x, y = m(p, q), m(q, r)
                if np.linalg.norm(V[p] - V[y]) <= np.linalg.norm(V[r] - V[x]):
                    out += [(x, q, y), (p, x, y), (p, y, r)]
                else:
                    out += [(x, q, y), (p, x, r), (x, y, r)]
    return V, np.asarray(out, np.int64), label


def _allowed(V, label, J):
    """(V, 35) which joints each vertex may be weighted to: the joints of its body part (see PARTS)."""
    allowed = np.zeros((len(V), NUM_JOINTS), bool)
    for p, (_, js) in PARTS.items():
        allowed[np.ix_(label == p, [JI[n] for n in js])] = True
    return allowed


def _weights(V, F, label, J, T, mirror):
    _, dist = _segment_param(V, J, T)
    W = (dist + 0.01) ** -6.0
    # Side gating: left joints only on the left half (smoothly), right joints on the right.
    xs = 0.5 * np.abs(J[JI["LLeg1"], 0])
    for a, b in MIRROR_PAIRS:
        W[:, JI[a]] *= np.clip(V[:, 0] / xs, 0, 1) ** 2
        W[:, JI[b]] *= np.clip(-V[:, 0] / xs, 0, 1) ** 2
    allowed = _allowed(V, label, J)
    W = np.where(allowed, W, 0.0)
    W /= W.sum(1, keepdims=True)
    Lp = _uniform_laplacian(len(V), F)
    for _ in range(8):
        W = W - 0.5 * (Lp @ W)
        W = np.where(allowed, np.maximum(W, 0), 0.0)
        W /= W.sum(1, keepdims=True)
    return _clean_weights(W, mirror, len(V))


def _clean_weights(W, mirror, n):
    """Only the dominant leg chain per vertex, tiny weights pruned, exact left/right symmetry, no legs on the midline."""
    chains = [[JI[n] for n in v] for v in LEGS.values()]
    tot = np.stack([W[:, c].sum(1) for c in chains], axis=1)
    keep = np.argmax(tot, axis=1)
    for k, c in enumerate(chains):
        W[np.ix_(keep != k, c)] = 0.0
    W[W < 1e-3] = 0.0
    W /= W.sum(1, keepdims=True)
    perm = np.arange(NUM_JOINTS)
    for a, b in MIRROR_PAIRS:
        perm[JI[a]], perm[JI[b]] = JI[b], JI[a]
    W = 0.5 * (W + W[mirror][:, perm])  # exact symmetry of the weights
    # Symmetrising can pair a chain with its mirror on midline vertices: keep the dominant chain again (a mirror
    # pair of vertices picks mirrored chains), and midline vertices take no leg at all.
    tot = np.stack([W[:, c].sum(1) for c in chains], axis=1)
    keep = np.argmax(tot, axis=1)
    for k, c in enumerate(chains):
        W[np.ix_(keep != k, c)] = 0.0
    W[np.ix_(mirror == np.arange(n), sum(chains, []))] = 0.0
    return W / W.sum(1, keepdims=True)


def artist_votes(registered: list[np.ndarray], assets: list[qz.QuaterniusAsset]) -> tuple[np.ndarray, np.ndarray]:
    """Each artist's skin weights carried onto the template: ``votes`` (S, V, G), species s's artist weights (mapped
    to our joints by the bone map, summed over :data:`~kirin_core.rig.evaluate.SHARED_GROUPS`) at the template
    vertices of its in-place registration ``registered[s]`` (inverse squared distance over the 4 nearest skinned
    asset vertices), and ``resolved`` (S, G), which groups each artist rig resolves
    (:func:`~kirin_core.rig.evaluate.resolved_groups`, by the asset's vertex areas: the cow has no ear bones, the
    wolf's ear bones own no skin)."""
    from ..rig.evaluate import group_weights, resolved_groups, vertex_areas

    votes, resolved = [], []
    for X, a in zip(registered, assets):
        jw = a.joint_weights()
        covered = jw.sum(1) > 0.5
        gw = group_weights(jw[covered])
        d, i = cKDTree(a.vertices[covered]).query(X, k=4)
        alpha = 1.0 / (d * d + 1e-10)
        alpha /= alpha.sum(1, keepdims=True)
        votes.append(np.einsum("vk,vkg->vg", alpha, gw[i]))
        resolved.append(resolved_groups(jw[covered], vertex_areas(a.vertices, a.faces)[covered]))
    return np.stack(votes), np.stack(resolved)


def vote_consensus(votes: np.ndarray, resolved: np.ndarray) -> np.ndarray:
    """(V, G) the artists' mean group weights from :func:`artist_votes`, where a rig that lacks a group's bones has no
    say on the vertices the fully resolved rigs (all of them if none is) give to that group."""
    full = resolved.all(1)
    reference = votes[full].mean(0) if full.any() else votes.mean(0)
    say = resolved[:, np.argmax(reference, axis=1)]                          # (S, V): species s resolves v's group
    count = say.sum(0)
    return np.where(count[:, None] > 0, (votes * say[..., None]).sum(0) / np.maximum(count, 1)[:, None], reference)


def _artist_informed_weights(W, F, label, J, mirror, registered, assets):
    """Re-divide the procedural weights among the joint groups the artists' rigs resolve (the auto-rig evaluation's
    :data:`~kirin_core.rig.evaluate.SHARED_GROUPS`), following where the seven artists put their skin boundaries.

    Each registered species lends its artist weights (mapped to our joints by the bone map) to the template vertices
    it is in correspondence with (inverse-distance over 4 nearest asset vertices); the group weights are averaged over
    species and Laplacian-smoothed, and within a group the procedural weights decide how it splits among our joints
    (so spine, spine1 and the tail joints the artists lack still bend). Two corrections to a plain average:

    * a rig that lacks a group's bones (the cow has no ear bones) has no say where that group lies: it does not vote
      on the vertices that the rigs which have those bones give to that group;
    * where the artists agree a vertex belongs to a group outside its procedural body part (the thigh and upper-arm
      segments reach higher up the flank than the primitives' legs: 2.1 % of the template's area, weighted to the hip
      instead of the stifle), the vertex may take the joints of that group's body part too.

    Body-part, side and leg-chain constraints and symmetry are enforced again afterwards."""
    from ..rig.evaluate import SHARED_GROUPS

    n = len(W)
    members = [[JI[m] for m in grp] for grp in SHARED_GROUPS]
    G = vote_consensus(*artist_votes(registered, assets))
    Lp = _uniform_laplacian(n, F)
    for _ in range(4):
        G = np.maximum(G - 0.5 * (Lp @ G), 0.0)
    G /= np.maximum(G.sum(1, keepdims=True), 1e-12)
    allowed = _allowed(np.zeros((n, 3)), label, J)
    part_of_joint = {j: p for p, (js, _) in PARTS.items() for j in js}
    part_allowed = {p: np.isin(np.arange(NUM_JOINTS), [JI[m] for m in js]) for p, (_, js) in PARTS.items()}
    group_part = [part_of_joint[SHARED_GROUPS[g][0]] for g in range(len(SHARED_GROUPS))]
    dom = np.argmax(G, axis=1)
    for g, p in enumerate(group_part):
        allowed[dom == g] |= part_allowed[p]
    out = np.zeros_like(W)
    for g, idx in enumerate(members):
        share = W[:, idx] * allowed[:, idx]
        tot = share.sum(1, keepdims=True)
        fallback = allowed[:, idx] / np.maximum(allowed[:, idx].sum(1, keepdims=True), 1)
        split = np.where(tot > 1e-9, share / np.maximum(tot, 1e-12), fallback)
        out[:, idx] = G[:, g:g + 1] * split
    out = np.where(allowed, out, 0.0)
    bad = out.sum(1) < 1e-6
    out[bad] = W[bad]
    out /= out.sum(1, keepdims=True)
    return _clean_weights(out, mirror, n)


def _register(X0, F, W, Jc, Tc, asset, off, iters=30):
    """Skeleton-driven warp then non-rigid ICP of the base onto one species (metres)."""
    bl = float(body_length(asset.joints))
    Js = asset.joints
    Ts = _leaf_tails(Js, bl, {j: off[j] for j in range(NUM_JOINTS)})
    X = skeleton_warp(X0, W, Jc, Tc, Js, Ts, radial=bl)
    Xref = X.copy()
    P, N = sample_surface(asset.vertices, asset.faces, 20000, seed=1)
    tree = cKDTree(P)
    L = _uniform_laplacian(len(X), F)
    LtL = (L.T @ L).tocsc()
    delta = L @ Xref
    n = len(X)
    for it in range(iters):
        alpha = 30.0 * (0.02 / 30.0) ** (it / (iters - 1))
        nx = _vertex_normals(X, F)
        d, i = tree.query(X)
        wf = ((nx * N[i]).sum(1) > 0.2).astype(np.float64)
        C = P[i]
        t2 = cKDTree(X)
        d2, j = t2.query(P)
        ok = (nx[j] * N).sum(1) > 0.2
        wb = np.bincount(j[ok], minlength=n).astype(np.float64)
        B = np.zeros((n, 3))
        for c in range(3):
            B[:, c] = np.bincount(j[ok], weights=P[ok, c], minlength=n)
        B = np.where(wb[:, None] > 0, B / np.maximum(wb, 1)[:, None], 0.0)
        wb = np.minimum(wb, 3.0) * 0.5
        A = (alpha * LtL + sp.diags(wf + wb)).tocsc()
        solve = factorized(A)
        rhs = alpha * (L.T @ delta) + wf[:, None] * C + wb[:, None] * B
        X = np.stack([solve(rhs[:, c]) for c in range(3)], axis=1)
    return X, Js


def _sphere_directions(n: int) -> np.ndarray:
    """n near-uniform unit vectors (Fibonacci sphere)."""
    i = np.arange(n) + 0.5
    phi = np.arccos(1.0 - 2.0 * i / n)
    th = np.pi * (1.0 + np.sqrt(5.0)) * i
    return np.stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)], axis=1)


def _regressor(V, label, J, mirror, n_dirs=26, cone=0.8):
    """Each joint as a non-negative weighted mean of vertices that *surround* it: the nearest vertex (of the body parts
    that may carry the joint) in each of ``n_dirs`` direction cones around it, so that an interior joint (root, hips,
    shoulders, tail base) lies inside their convex hull and is reproduced. (The nearest vertices alone all lie on the
    closest patch of surface: the root came out 8 % of body length behind and below the hips, the hips 4 % too wide.)
    NNLS with a pull towards uniform weights; then made exactly left/right symmetric (the cones are not)."""
    R = np.zeros((NUM_JOINTS, len(V)))
    dirs = _sphere_directions(n_dirs)
    for j, name in enumerate(JOINT_NAMES):
        ok = np.isin(label, [p for p, (_, js) in PARTS.items() if name in js])
        cand = np.flatnonzero(ok)
        off = V[cand] - J[j]
        dist = np.linalg.norm(off, axis=1)
        u = off / np.maximum(dist, 1e-12)[:, None]
        near = set()
        for d in dirs:
            inside = np.flatnonzero(u @ d > cone)
            if len(inside):
                near.add(int(cand[inside[np.argmin(dist[inside])]]))
        near = np.array(sorted(near))
        k = len(near)
        mu = 1e-3
        A = np.vstack([V[near].T, 10.0 * np.ones((1, k)), np.sqrt(mu) * np.eye(k)])
        b = np.concatenate([J[j], [10.0], np.sqrt(mu) * np.full(k, 1.0 / k)])
        a, _ = nnls(A, b)
        R[j, near] = a / a.sum()
    perm = np.arange(NUM_JOINTS)
    for a_, b_ in MIRROR_PAIRS:
        perm[JI[a_]], perm[JI[b_]] = JI[b_], JI[a_]
    return 0.5 * (R + R[perm][:, mirror])      # mirror: each vertex's mirror image (an involution)


def _modes(V, W, J, T, label):
    """Named proportion modes (V, 3) each, built by skeleton-driven deformations of the template."""
    out = {}
    tail = lambda j: T[j]  # noqa: E731
    front = [JI[n] for n in ("Neck", "Head", "Mouth", "LEar", "REar")]

    def warp(dJ, radial=None, dT=None):
        J1 = J + dJ
        T1 = _leaf_tails(J1, 1.0, {j: (T[j] - J[j]) for j in range(NUM_JOINTS)})
        if dT is not None:
            T1 = T1 + dT
        return skeleton_warp(V, W, J, T, J1, T1, 1.0 if radial is None else radial) - V

    y_f, y_h = J[JI["spine3"], 1], J[JI["root"], 1]
    tilt = lambda y: np.clip((y - y_h) / (y_f - y_h), 0, 1)  # noqa: E731  1 at the shoulders, 0 at the hips
    for which, legs in (("front", ("LF", "RF")), ("hind", ("LH", "RH"))):
        dJ = np.zeros((NUM_JOINTS, 3))
        lift = 0.2 * (J[JI[LEGS[legs[0]][0]], 2] - J[JI[LEGS[legs[0]][-1]], 2])
        for j in range(NUM_JOINTS):
            t = tilt(J[j, 1]) if which == "front" else 1 - tilt(J[j, 1])
            dJ[j, 2] = lift * t
        for lg in ("LF", "RF", "LH", "RH"):
            chain = [JI[n] for n in LEGS[lg]]
            top = dJ[chain[0], 2]
            foot_z = J[chain[-1], 2]
            for j in chain:  # the chain stretches between the lifted top and the fixed paw
                f = (J[j, 2] - foot_z) / max(J[chain[0], 2] - foot_z, 1e-9)
                dJ[j, 2] = top * f if (lg[1] == ("F" if which == "front" else "H")) else top
        out[f"{which}_leg_length"] = warp(dJ)
    dJ = np.zeros((NUM_JOINTS, 3))
    for j in range(NUM_JOINTS):
        dJ[j, 1] = 0.2 * (min(J[j, 1], y_h) - y_h) if JOINT_NAMES[j] in TORSO else 0.0
    for j in front + [JI[n] for n in LEGS["LF"] + LEGS["RF"]]:
        dJ[j, 1] = dJ[JI["spine3"], 1]
    out["body_length"] = warp(dJ)
    dJ = np.zeros((NUM_JOINTS, 3))
    dJ[JI["Neck"]] = 0.25 * (J[JI["Neck"]] - J[JI["spine3"]])
    for j in front[1:]:
        dJ[j] = 0.25 * (J[JI["Head"]] - J[JI["spine3"]])
    out["neck_length"] = warp(dJ)
    head = [JI[n] for n in ("Head", "Mouth", "LEar", "REar")]
    radial = np.ones(NUM_JOINTS)
    radial[head] = 1.2
    dJ = np.zeros((NUM_JOINTS, 3))
    for j in head:
        dJ[j] = 0.2 * (J[j] - J[JI["Head"]])
    out["head_size"] = warp(dJ, radial, dT=0.2 * (T - J[JI["Head"]]) * np.isin(np.arange(NUM_JOINTS), head)[:, None]
                            - dJ * np.isin(np.arange(NUM_JOINTS), head)[:, None])
    dJ = np.zeros((NUM_JOINTS, 3))
    dJ[JI["Mouth"]] = 0.25 * (J[JI["Mouth"]] - J[JI["Head"]])
    out["snout_length"] = warp(dJ)
    dJ = np.zeros((NUM_JOINTS, 3))
    for n in TAIL:
        dJ[JI[n]] = 0.25 * (J[JI[n]] - J[JI["Tail1"]])
    dT = np.zeros((NUM_JOINTS, 3))
    dT[JI["Tail7"]] = 0.25 * (T[JI["Tail7"]] - J[JI["Tail1"]]) - dJ[JI["Tail7"]]
    out["tail_length"] = warp(dJ, dT=dT)
    radial = np.ones(NUM_JOINTS)
    radial[[JI[n] for n in TORSO + ("Neck",)]] = 1.15
    dJ = np.zeros((NUM_JOINTS, 3))
    for lg, chain in LEGS.items():
        for n in chain:
            dJ[JI[n], 0] = 0.15 * J[JI[chain[0]], 0]
    out["girth"] = warp(dJ, radial)
    radial = np.ones(NUM_JOINTS)
    radial[[JI["LEar"], JI["REar"]]] = 1.3
    dT = np.zeros((NUM_JOINTS, 3))
    for n in ("LEar", "REar"):
        dT[JI[n]] = 0.3 * (T[JI[n]] - J[JI[n]])
    out["ear_size"] = warp(np.zeros((NUM_JOINTS, 3)), radial, dT=dT)
    radial = np.ones(NUM_JOINTS)
    radial[[JI[n] for v in LEGS.values() for n in v]] = 1.25
    out["leg_thickness"] = warp(np.zeros((NUM_JOINTS, 3)), radial)
    radial = np.ones(NUM_JOINTS)
    radial[[JI[n] for n in TAIL]] = 1.25
    out["tail_thickness"] = warp(np.zeros((NUM_JOINTS, 3)), radial)
    out.update(_ear_modes(V, J, T, label))
    out["trunk"] = _trunk_mode(V, J, T, label)
    return out


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _ear_modes(V, J, T, label) -> dict[str, np.ndarray]:
    """``ear_length`` (at 1: a long upright spoon-shaped ear, a rabbit's) and ``ear_flap`` (at 1: a large rounded flat
    ear hanging down and out beside the head, an elephant's).

    Each ear vertex is given coordinates (ρ along the ear from base to tip, φ around its axis); the target ear is a
    flat leaf ρ·length along a direction, cos φ·width(ρ) across and sin φ·thickness(ρ) through it. The base ring stays
    attached to the head (the target is blended in over the lowest 30 % of the ear)."""
    H, M = J[JI["Head"]], J[JI["Mouth"]]
    head_len = np.linalg.norm(M - H)
    out = {"ear_length": np.zeros_like(V), "ear_flap": np.zeros_like(V)}
    for name, part, sign in (("LEar", "earL", 1.0), ("REar", "earR", -1.0)):
        j = JI[name]
        idx = np.flatnonzero(label == part)
        b = J[j]
        a = (T[j] - b) / (np.linalg.norm(T[j] - b) + 1e-12)
        fwd = np.array([0.0, -1.0, 0.0]) - a * (-a[1])
        fwd /= np.linalg.norm(fwd)
        side = np.cross(a, fwd) * sign  # mirrored per side
        q = V[idx] - b
        u, w, t = q @ a, q @ side, q @ fwd
        rho = np.clip(u / max(u.max(), 1e-9), 0, 1)
        phi = np.arctan2(t / (t.std() + 1e-12), (w - w.mean()) / (w.std() + 1e-12))
        blend = _smoothstep(rho / 0.3)[:, None]

        def leaf(base, along, across, length, width, thick, shift=0.0):
            nrm = np.cross(along, across)
            rr = 0.12 + 0.88 * rho
            prof = np.sqrt(np.clip(rr * (1.0 - rr) / 0.25, 0, 1)) ** 0.8
            return (base + (rho * length)[:, None] * along
                    + (width * (shift + prof * np.cos(phi)))[:, None] * across
                    + (thick * prof * np.sin(phi))[:, None] * nrm)
        # rabbit: upright (tilted a little back), 1.1× the head length, a third as wide, broad side forward
        up = a + np.array([0.0, 0.25, 0.0])
        up /= np.linalg.norm(up)
        acr = np.array([0.35 * sign, 1.0, 0.0]) - up * up[1]
        acr /= np.linalg.norm(acr)
        Lr = 1.1 * head_len
        tgt = leaf(b, up, acr, np.full(len(idx), Lr), 0.17 * Lr, 0.04 * Lr)
        out["ear_length"][idx] = blend * (tgt - V[idx])
        # elephant: hanging down, back and out beside the head, as long as the head, round
        dn = np.array([0.75 * sign, 0.3, -1.0])
        dn /= np.linalg.norm(dn)
        dw = np.array([0.0, 1.0, 0.0]) - dn * dn[1]
        dw /= np.linalg.norm(dw)
        Lf = 1.5 * head_len
        tgt = leaf(b, dn, dw, np.full(len(idx), Lf), 0.42 * Lf, 0.04 * Lf, shift=0.3)
        out["ear_flap"][idx] = blend * (tgt - V[idx])
    return out


def _trunk_mode(V, J, T, label) -> np.ndarray:
    """``trunk`` (at 1: the snout drawn out into a trunk about 3× its length that bends down to hang vertically)."""
    H, M = J[JI["Head"]], J[JI["Mouth"]]
    head = np.flatnonzero(label == "head")
    a = (M - H) / np.linalg.norm(M - H)
    s = (V[head] - H) @ a
    smax = s.max()
    s0 = 0.45 * smax
    sel = head[s > s0]
    ss = s[s > s0]
    tpar = (ss - s0) / (smax - s0)
    d = np.array([0.0, 0.0, -1.0]) - a * (-a[2])
    d /= np.linalg.norm(d)
    ex = np.cross(a, d)
    q = V[sel] - H - ss[:, None] * a
    qx, qd = q @ ex, q @ d
    Lt = 3.2 * (smax - s0)
    theta_max = np.arccos(np.clip(a @ np.array([0.0, 0.0, -1.0]), -1, 1)) * 0.95
    R = Lt / theta_max
    # Radius profile: keep the base's section, taper to 45 % before the tip cap.
    bins = np.linspace(0, 1, 11)
    r_orig = np.array([np.percentile(np.hypot(qx, qd)[(tpar >= lo) & (tpar <= hi)], 90) if np.any(
        (tpar >= lo) & (tpar <= hi)) else np.nan for lo, hi in zip(bins[:-1], bins[1:])])
    tc = 0.75
    r_at = np.interp(np.minimum(tpar, tc), 0.5 * (bins[:-1] + bins[1:]), r_orig)
    r_want = r_orig[0] * (1 - 0.45 * np.minimum(tpar, tc) / tc)
    k = np.where(tpar < tc, r_want / np.maximum(r_at, 1e-9), r_want / np.maximum(r_at, 1e-9))
    # Arc length: the cap (t > tc) keeps its own length, the rest is stretched.
    cap = (1 - tc) * (smax - s0)
    l = np.where(tpar < tc, tpar / tc * (Lt - cap), (Lt - cap) + (tpar - tc) * (smax - s0))
    th = theta_max * np.minimum(l / Lt, 1.0)
    P0 = H + s0 * a
    C = P0 + (R * np.sin(th))[:, None] * a + (R * (1 - np.cos(th)))[:, None] * d
    nrm = np.cos(th)[:, None] * d - np.sin(th)[:, None] * a
    tan = np.cos(th)[:, None] * a + np.sin(th)[:, None] * d
    extra = np.maximum(l - Lt, 0)  # beyond the arc (the cap): straight on
    target = C + extra[:, None] * tan + k[:, None] * (qx[:, None] * ex + qd[:, None] * nrm)
    out = np.zeros_like(V)
    out[sel] = target - V[sel]
    return out


# Presets composed for animals without a mesh: base species (weights), withers height (m), proportion modes.
COMPOSED: dict[str, tuple[dict[str, float], float, dict[str, float]]] = {
    "fox": ({"shiba_inu": 0.6, "wolf": 0.4}, 0.40, {"tail_length": 1.6, "snout_length": 1.0, "ear_size": 1.0,
                                                    "girth": -0.8, "front_leg_length": -0.5, "hind_leg_length": -0.5}),
    "boar": ({"cow": 0.6, "husky": 0.4}, 0.90, {"front_leg_length": -1.5, "hind_leg_length": -1.5, "girth": 1.0,
                                                "snout_length": 1.5, "head_size": 1.0, "tail_length": -2.0,
                                                "ear_size": -0.5, "neck_length": -1.5}),
    "moose": ({"deer": 0.5, "horse": 0.5}, 1.90, {"head_size": 1.0, "snout_length": 1.5, "front_leg_length": 1.0,
                                                 "hind_leg_length": 0.8, "tail_length": -2.5, "ear_size": 1.0}),
    "bear": ({"husky": 0.5, "cow": 0.5}, 1.10, {"girth": 2.0, "leg_thickness": 2.0, "front_leg_length": -1.0,
                                               "hind_leg_length": -1.0, "tail_length": -3.0, "ear_size": -1.5,
                                               "head_size": 0.5, "neck_length": -1.0}),
    "rabbit": ({"shiba_inu": 0.3}, 0.22, {"ear_length": 1.3, "front_leg_length": -1.6, "leg_thickness": 1.0,
                                         "tail_length": -3.3, "tail_thickness": 1.5, "snout_length": -2.0,
                                         "body_length": -1.2, "neck_length": -1.5, "girth": 1.0, "head_size": 0.3}),
    "panther": ({"wolf": 1.0}, 0.70, {"front_leg_length": -1.2, "hind_leg_length": -1.2, "body_length": 1.0,
                                     "tail_length": 2.5, "snout_length": -2.0, "ear_size": -1.5, "head_size": 0.3,
                                     "leg_thickness": 1.0, "girth": 0.3, "tail_thickness": -1.5}),
    "elephant": ({"cow": 1.0}, 3.00, {"front_leg_length": 1.5, "hind_leg_length": 1.2, "leg_thickness": 4.0,
                                     "girth": 1.5, "ear_flap": 1.0, "trunk": 1.0, "head_size": 1.5,
                                     "tail_length": -1.0, "tail_thickness": -1.0, "neck_length": -2.0}),
    "racoon": ({"shiba_inu": 1.0}, 0.30, {"front_leg_length": -1.0, "hind_leg_length": -0.8, "girth": 0.8,
                                         "tail_length": 1.0, "snout_length": -1.0, "ear_size": -0.5}),
    "goat": ({"deer": 0.6, "alpaca": 0.4}, 0.75, {"girth": 0.5, "neck_length": -1.0, "tail_length": -1.5,
                                                 "front_leg_length": -0.5, "hind_leg_length": -0.5}),
    "pig": ({"cow": 1.0}, 0.80, {"front_leg_length": -2.0, "hind_leg_length": -2.0, "girth": 1.2,
                                "snout_length": 1.2, "neck_length": -2.0, "tail_length": -1.5, "ear_size": 0.5}),
    "sheep": ({"alpaca": 0.5, "cow": 0.5}, 0.80, {"girth": 1.5, "front_leg_length": -1.0, "hind_leg_length": -1.0,
                                                 "neck_length": -1.5, "tail_length": -1.0, "ear_size": 0.5}),
    "hippo": ({"cow": 1.0}, 1.50, {"front_leg_length": -2.5, "hind_leg_length": -2.5, "girth": 3.0,
                                  "leg_thickness": 3.0, "head_size": 1.5, "snout_length": 1.0, "tail_length": -2.5,
                                  "ear_size": -2.5, "neck_length": -2.5, "body_length": 0.5}),
    "rhino": ({"cow": 1.0}, 1.70, {"front_leg_length": -1.2, "hind_leg_length": -1.2, "girth": 1.8,
                                  "leg_thickness": 2.0, "head_size": 1.0, "snout_length": 1.0, "tail_length": -1.5,
                                  "ear_size": -1.0, "neck_length": -1.5}),
    "zebra": ({"horse": 1.0}, 1.35, {"girth": 0.3, "neck_length": -0.3}),
    "tiger": ({"wolf": 1.0}, 1.00, {"front_leg_length": -1.2, "hind_leg_length": -1.2, "body_length": 1.2,
                                   "tail_length": 2.0, "snout_length": -2.0, "ear_size": -2.0, "head_size": 0.6,
                                   "leg_thickness": 1.5, "girth": 0.8, "tail_thickness": -1.5}),
    "leopard": ({"wolf": 1.0}, 0.65, {"front_leg_length": -1.2, "hind_leg_length": -1.2, "body_length": 1.0,
                                     "tail_length": 2.5, "snout_length": -2.0, "ear_size": -1.8, "head_size": 0.3,
                                     "leg_thickness": 0.8, "girth": 0.2, "tail_thickness": -1.5}),
    "cougar": ({"wolf": 1.0}, 0.70, {"front_leg_length": -1.0, "hind_leg_length": -0.8, "body_length": 1.0,
                                    "tail_length": 2.5, "snout_length": -2.0, "ear_size": -1.5, "head_size": 0.2,
                                    "leg_thickness": 0.8, "tail_thickness": -1.5}),
    "cat": ({"husky": 0.3, "wolf": 0.2}, 0.25, {"front_leg_length": -0.8, "hind_leg_length": -0.6,
                                                "body_length": 0.6, "tail_length": 1.5, "tail_thickness": -2.5,
                                                "snout_length": -2.0, "ear_size": -0.3, "girth": -0.5,
                                                "neck_length": -2.0}),
    "dog": ({"husky": 0.4, "shiba_inu": 0.3, "wolf": 0.3}, 0.55, {}),
}
ALIASES: dict[str, str] = {"deer": "deer", "horse": "horse", "cow": "cow", "wolf": "wolf"}
FAMILIES: dict[str, str] = {"cats": "leopard", "dogs": "dog", "horses": "horse", "cows": "cow", "hippos": "hippo"}
CATEGORIES = ("deer", "fox", "horse", "boar", "moose", "bear", "cow", "wolf", "rabbit", "panther", "leopard",
              "elephant", "tiger", "racoon", "cougar", "goat", "pig", "sheep", "hippo", "rhino", "zebra", "cat", "dog")


def _withers(model: BodyModel, beta: np.ndarray) -> float:
    v = model.shaped_vertices(beta)
    J = model.rest_joints(vertices=v)
    near = np.abs(v[:, 1] - J[JI["spine3"], 1]) < 0.05 * body_length(J)
    return float(v[near, 2].max() - v[:, 2].min())


def _presets(model: BodyModel, species_beta: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    names = model.shape_names
    size = names.index("size")
    out = {k: v.copy() for k, v in species_beta.items()}

    def scaled(beta, height):
        k = height / _withers(model, beta)
        b = beta * k
        b[size] = k * (1 + SIZE_UNIT * beta[size]) / SIZE_UNIT - 1 / SIZE_UNIT
        return b

    mean = np.zeros(len(names))
    for name, (mix, height, modes) in COMPOSED.items():
        b = sum(w * species_beta.get(s, mean) for s, w in mix.items())
        for m, val in modes.items():
            b[names.index(m)] += val
        out[name] = scaled(b, height)
    for fam, src in FAMILIES.items():
        out[fam] = out[src].copy() if src in out else scaled(mean.copy(), 1.0)
    out["cats"] = scaled(out["leopard"] * 0.5 + out["cat"] * 0.5, 0.45)
    return out


# ---------------------------------------------------------------------------------------------------------------------
def build(log=print, species: tuple[str, ...] | None = None) -> tuple[BodyModel, dict]:
    """Build the template from the shared Quaternius assets (deterministic); ``species`` (default all) picks which,
    e.g. all but one for the auto-rig's held-out evaluation (:func:`kirin_core.rig.evaluate.held_out_benchmark`).
    A preset composed from a species left out uses the mean shape in its place."""
    assets = [qz.load_asset(s) for s in (species or qz.SPECIES)]
    if len(assets) < 3:
        raise KirinError("The template needs at least three of the shared species.")
    log("canonical skeleton and radii …")
    Jc, off, r = _canonical(assets)
    log("procedural base mesh (surface nets) …")
    X0, F, mirror, label, Tc = _base_mesh(Jc, off, r)
    W = _weights(X0, F, label, Jc, Tc, mirror)
    log(f"  {len(X0)} vertices, {len(F)} faces")
    regs, joints, in_place = [], [], []
    for a in assets:
        log(f"registering {a.species} …")
        X, Js = _register(X0, F, W, Jc, Tc, a, off)
        in_place.append(X)
        X = _symmetrise(X, mirror)
        shift = np.array([0.0, Js[JI["root"], 1], 0.0])
        regs.append(X - shift)
        joints.append(_mirror_joints(Js - shift))
    regs = np.stack(regs)
    log("skin weights following the artists' segmentation …")
    W = _artist_informed_weights(W, F, label, Jc, mirror, in_place, assets)
    vt = regs.mean(0)
    Jt = _mirror_joints(np.mean(joints, axis=0))
    bl = float(body_length(Jt))
    Tt = _leaf_tails(Jt, bl, {j: off[j] for j in range(NUM_JOINTS)})
    D = (regs - vt).reshape(len(regs), -1)
    U, S, Vt = np.linalg.svd(D, full_matrices=False)
    # with fewer species than directions (a held-out build) the missing directions are zero and unused
    n_dirs = min(SPECIES_DIRS, len(regs) - 1)
    Vt = np.concatenate([Vt[:n_dirs], np.zeros((SPECIES_DIRS - n_dirs, Vt.shape[1]))])
    std = np.concatenate([S[:n_dirs] / np.sqrt(len(regs)), np.ones(SPECIES_DIRS - n_dirs)])
    pcs = (Vt[:SPECIES_DIRS] * std[:, None]).reshape(SPECIES_DIRS, -1, 3)
    species_beta = {a.species: (D[i] @ Vt[:SPECIES_DIRS].T) / std for i, a in enumerate(assets)}
    modes = _modes(vt, W, Jt, Tt, label)
    dirs = [pcs[k] for k in range(SPECIES_DIRS)] + [SIZE_UNIT * vt] + [modes[m] for m in MODES]
    names = [f"species_pc{k + 1}" for k in range(SPECIES_DIRS)] + ["size"] + list(MODES)
    shapedirs = np.stack(dirs, axis=-1)
    shapedirs = 0.5 * (shapedirs + shapedirs[mirror] * np.array([-1.0, 1.0, 1.0])[None, :, None])
    nz = np.zeros(len(names))
    species_beta = {k: np.concatenate([v, nz[SPECIES_DIRS:]]) for k, v in species_beta.items()}
    R = _regressor(vt, label, Jt, mirror)
    perm = np.arange(NUM_JOINTS)
    for a_, b_ in MIRROR_PAIRS:
        perm[JI[a_]], perm[JI[b_]] = JI[b_], JI[a_]
    model = BodyModel(v_template=vt, faces=F, weights=W, J_regressor=R, shapedirs=shapedirs, shape_names=names,
                      name="Kirin quadruped template",
                      source="built by kirin_core.data.template from the CC0 Quaternius animals + procedural geometry",
                      licence="CC0-1.0 (source meshes: Quaternius, CC0 1.0; build code: the project's licence)")
    model.keypoints = _keypoints(vt, label, Jt, W)
    model.presets = _presets(model, species_beta)
    info = {"vertices": len(vt), "faces": len(F), "shapes": len(names),
            "registration_fit": {a.species: None for a in assets}}
    return model, info


def _keypoints(V, label, J, W) -> dict[str, np.ndarray]:
    kp = {}
    near = lambda p, k, mask=None: (np.flatnonzero(mask) if mask is not None else np.arange(len(V)))[  # noqa: E731
        np.argsort(np.linalg.norm(V[mask if mask is not None else slice(None)] - p, axis=1))[:k]]
    head = label == "head"
    tip = np.flatnonzero(head)[np.argmin(V[head, 1])]
    kp["nose"] = near(V[tip], 4, head)
    hm = J[JI["Head"]] + 0.45 * (J[JI["Mouth"]] - J[JI["Head"]])
    for s, sign in (("left", 1), ("right", -1)):
        band = head & (np.abs(V[:, 1] - hm[1]) < 0.02 * np.ptp(V[:, 1])) & (V[:, 2] > hm[2]) & (sign * V[:, 0] > 0)
        if not band.any():
            band = head & (sign * V[:, 0] > 0)
        e = np.flatnonzero(band)[np.argmax(sign * V[band, 0])]
        kp[f"{s}_eye"] = near(V[e], 3, head)
        ear = label == ("earL" if s == "left" else "earR")
        base = J[JI["LEar" if s == "left" else "REar"]]
        t = np.flatnonzero(ear)[np.argmax(np.linalg.norm(V[ear] - base, axis=1))]
        kp[f"{s}_ear_tip"] = near(V[t], 3, ear)
    torso = label == "torso"
    band = torso & (np.abs(V[:, 1] - J[JI["spine3"], 1]) < 0.03 * np.ptp(V[:, 1]))
    w = np.flatnonzero(band)[np.argmax(V[band, 2])]
    kp["withers"] = near(V[w], 3, torso)
    kp["tail_base"] = near(J[JI["Tail1"]], 6)
    tail = label == "tail"
    t = np.flatnonzero(tail)[np.argmax(np.linalg.norm(V[tail] - J[JI["Tail1"]], axis=1))]
    kp["tail_tip"] = near(V[t], 3, tail)
    for s, L in (("left", "L"), ("right", "R")):
        for fb, lg in (("front", "F"), ("back", "H")):
            m = label == f"leg{L}{lg}"
            low = np.flatnonzero(m)[np.argsort(V[m, 2])[:5]]
            kp[f"{s}_{fb}_paw"] = low
        kp[f"{s}_elbow"] = near(J[JI[f"{L}Leg2"]], 6, label == f"leg{L}F")
        kp[f"{s}_knee"] = near(J[JI[f"{L}LegBack2"]], 6, label == f"leg{L}H")
    return {k: kp[k] for k in KEYPOINTS}


# ---------------------------------------------------------------------------------------------------------------------
# evaluation
def _similarity(A: np.ndarray, B: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Umeyama: s, R, t minimising |s R A + t − B|² for paired points."""
    ma, mb = A.mean(0), B.mean(0)
    a, b = A - ma, B - mb
    U, S, Vt = np.linalg.svd(b.T @ a / len(A))
    d = np.sign(np.linalg.det(U @ Vt))
    Dm = np.diag([1, 1, d])
    R = U @ Dm @ Vt
    s = float(np.trace(np.diag(S) @ Dm) / (a * a).sum(1).mean())
    return s, R, mb - s * R @ ma


def chamfer_after_similarity(Va, Fa, Vb, Fb, count=20000, iters=25) -> float:
    """Symmetric surface Chamfer (mean of both mean nearest distances, metres of B) after aligning A onto B."""
    pa, _ = sample_surface(Va, Fa, count, seed=11)
    pb, _ = sample_surface(Vb, Fb, count, seed=12)
    tb = cKDTree(pb)
    s = np.sqrt(((pb - pb.mean(0)) ** 2).sum(1).mean() / ((pa - pa.mean(0)) ** 2).sum(1).mean())
    R, t = np.eye(3), pb.mean(0) - s * pa.mean(0)
    for _ in range(iters):
        x = s * pa @ R.T + t
        _, i = tb.query(x)
        _, j = cKDTree(x).query(pb)
        s, R, t = _similarity(np.concatenate([pa, pa[j]]), np.concatenate([pb[i], pb]))
    x = s * pa @ R.T + t
    return float(0.5 * (tb.query(x)[0].mean() + cKDTree(x).query(pb)[0].mean()))


def evaluate(model: BodyModel) -> list[dict]:
    rows = []
    for s in qz.SPECIES:
        a = qz.load_asset(s)
        beta = model.preset(s)
        v = model.shaped_vertices(beta)
        d = chamfer_after_similarity(v, model.faces, a.vertices, a.faces)
        bl = float(body_length(a.joints))
        rows.append({"species": s, "chamfer_percent": 100.0 * d / bl, "beta_norm": float(np.linalg.norm(beta))})
    return rows


def format_table(rows: list[dict]) -> str:
    lines = ["| species | Chamfer % of body length | β norm |", "|---|---|---|"]
    lines += [f"| {r['species']} | {r['chamfer_percent']:.2f} | {r['beta_norm']:.2f} |" for r in rows]
    return "\n".join(lines)


def cli_build(args) -> int:
    out = Path(getattr(args, "out", None) or default_model_path())
    from ..fileio import check_writable
    check_writable(out, bool(getattr(args, "overwrite", False)))
    model, info = build(log=lambda m: print(m, file=sys.stderr))
    model.save(out, overwrite=bool(getattr(args, "overwrite", False)))
    print(f"wrote {out}: {info['vertices']} vertices, {info['faces']} faces, {info['shapes']} shape directions, "
          f"{len(model.presets)} presets")
    return 0


def cli_eval(args) -> int:
    path = getattr(args, "model", None) or default_model_path()
    model = load_body_model(path)
    rows = evaluate(model)
    ok = all(r["chamfer_percent"] <= 2.0 for r in rows)
    if getattr(args, "json", False):
        print(json.dumps({"model": str(path), "target_percent": 2.0, "pass": ok, "rows": rows}))
    else:
        print(format_table(rows))
        print(f"target ≤ 2 % for every species: {'pass' if ok else 'FAIL'}")
    return 0 if ok else 1


if __name__ == "__main__":
    import argparse
    p = argparse.ArgumentParser(description="build models/kirin_quadruped.npz")
    p.add_argument("--out", default=None)
    p.add_argument("--overwrite", action="store_true")
    raise SystemExit(cli_build(p.parse_args()))
