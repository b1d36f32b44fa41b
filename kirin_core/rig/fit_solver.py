"""The Levenberg–Marquardt solver of the template fit (:mod:`kirin_core.rig.fit`): the template side of the problem,
the analytic Jacobian, one fit from one start.

Minimises ``λ_ch · D_ch(V_tmpl(β, θ_bind), V) + λ_e · E_edge`` over ``[σ, ω(3), t(3), β, δ_pose]`` (log-scale,
rotation and translation of the similarity ``x_asset = s·R·x + t``, shape, world-frame rotation increments of the
free joints), with correspondences re-found every iteration (ICP style):

* β enters the posed vertices linearly when rotations are held fixed, and the rotations do not depend on β, so
  ``∂x/∂β = M_v · dirs_v + Σ_j w_vj · ∂b_j/∂β`` with ``M_v = Σ_j w_vj G_j`` one blended rotation per vertex (the same
  for every shape direction) and ``b_j`` joint j's skinning translation.
* A world-frame rotation δ of joint j about its position moves every vertex by ``δ × (y_j − s_j p_j)`` where
  ``y_j`` is the part of the vertex contributed by j's subtree and ``s_j`` that subtree's total weight; in the
  asset frame ``s·R·(δ × d) = s·(R δ) × (R d)``, written as one small matrix product per (vertex, joint).
* The similarity's Jacobian is the usual one.

Every block is written straight into one preallocated, parameter-major Jacobian; the edge term's Jacobian is that
Jacobian times a sparse difference operator (no (E, 3, P) gathers). Split out of ``fit.py`` (issue 18 §5: the fit made
faster without changing what it computes: the same cost, steps and result to rounding).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from ..body.kinematics import forward_kinematics, skinning_transforms
from ..body.model import BodyModel
from ..body.rotations import axis_angle_to_matrix
from ..body.skeleton import JOINT_INDEX, NUM_JOINTS, PARENTS, children

if TYPE_CHECKING:                                 # pragma: no cover
    from .fit import FitConfig

# Levi-Civita symbol: (ω × d)_a = Σ_bk ε_abk ω_b d_k.
_EPS3 = np.zeros((3, 3, 3))
for _a, _b, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _EPS3[_a, _b, _k], _EPS3[_a, _k, _b] = 1.0, -1.0


def _skew_apply(d: np.ndarray) -> np.ndarray:
    """For vectors d (..., 3), the (..., 3, 3) matrix M with M @ ω = ω × d  (i.e. −[d]×)."""
    # M[a, b] = Σ_k ε_abk d_k
    return (d.reshape(-1, 3) @ _EPS3.reshape(9, 3).T).reshape(d.shape[:-1] + (3, 3))


# (ω × x)_a = Σ_c M_ac ω_c with M_ac = Σ_k ε_ack x_k: the ω block of the parameter-major Jacobian, rows (c, a)
_OMEGA = np.ascontiguousarray(_EPS3.transpose(1, 0, 2).reshape(9, 3))


def _subtree_masks() -> np.ndarray:
    """(35, 35) boolean: mask[j, k] is True when k is j or one of its descendants."""
    kids = children()
    mask = np.eye(NUM_JOINTS, dtype=bool)
    for j in reversed(range(NUM_JOINTS)):
        for c in kids[j]:
            mask[j] |= mask[c]
    return mask


_EDGES: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _mesh_edges(faces: np.ndarray) -> np.ndarray:
    """The unique (sorted) edges of a triangle mesh, cached per faces array (a fit builds three problems on the
    same template)."""
    hit = _EDGES.get(id(faces))
    if hit is not None and hit[0] is faces:
        return hit[1]
    f = np.asarray(faces)
    e = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0)
    if len(_EDGES) > 8:
        _EDGES.clear()
    _EDGES[id(faces)] = (faces, e)
    return e


class _Problem:
    """The template side of the fit: a vertex subset, its weights, edges and shape basis."""

    def __init__(self, model: BodyModel, cfg: "FitConfig"):
        rng = np.random.default_rng(cfg.seed)
        n = model.num_vertices
        self.idx = np.sort(rng.choice(n, size=min(cfg.n_template, n), replace=False))
        self.w_dense = np.ascontiguousarray(model.weights[self.idx], dtype=np.float64)
        self.dirs = np.ascontiguousarray(model.shapedirs[self.idx], dtype=np.float64)   # (v, 3, S)
        self.jdirs = np.einsum("jv,vcs->sjc", model.J_regressor, model.shapedirs)  # (S, 35, 3)
        self.v0 = model.v_template[self.idx]
        self.j0 = model.J_regressor @ model.v_template
        # Edges with both ends in the subset (the subset is random, so use full-mesh edges mapped where possible).
        pos = -np.ones(n, dtype=np.int64)
        pos[self.idx] = np.arange(len(self.idx))
        e = pos[_mesh_edges(model.faces)]
        self.edges = e[(e >= 0).all(1)]
        self.subtree = _subtree_masks()
        self.pose_joints = np.array([JOINT_INDEX[j] for j in cfg.pose_joints], dtype=np.int64)
        self.S = model.num_shapes
        self.sub = self.subtree[self.pose_joints].astype(np.float64)               # (p, 35)
        self.wsub_t = np.ascontiguousarray((self.w_dense @ self.sub.T).T)            # (p, v) subtree weight
        # parameter-major copies for the Jacobian (:func:`_jacobian`)
        self.w_t = np.ascontiguousarray(self.w_dense.T)                              # (35, v)
        self.dirs_t = np.ascontiguousarray(self.dirs.transpose(2, 1, 0))             # (S, 3, v)
        self.v0_t = np.ascontiguousarray(self.v0.T)                                  # (3, v)
        # The edge term's difference operator (3v × E, one column per edge: u_e at (a, ea), −u_e at (a, eb)); its
        # values (the edge directions) change every iteration, its pattern never.
        ne, nv = len(self.edges), len(self.idx)
        ea, eb = self.edges[:, 0], self.edges[:, 1]
        self._d_rows = np.concatenate([ea[:, None] + nv * np.arange(3), eb[:, None] + nv * np.arange(3)],
                                      axis=1).ravel()
        self._d_ptr = np.arange(0, 6 * ne + 1, 6)
        self._d_shape = (3 * nv, ne)
        self._buffers: dict[str, np.ndarray] = {}
        self.parts: tuple[np.ndarray, np.ndarray] | None = None    # (template subset regions, target regions)
        self._faces, self._v_template = model.faces, model.v_template
        self.normal_match: tuple[cKDTree, float] | None = None    # (tree of [p, ±w·n], w): :meth:`match_normals`
        self.n0: np.ndarray | None = None                          # the subset's rest normals (mean shape)

    def match_normals(self, target: np.ndarray, target_normals: np.ndarray, weight: float) -> None:
        """Find correspondences by position and normal from now on: nearest in [p, w·n] (either sign of n, so a
        mesh with flipped faces matches alike), ``weight`` w in the target's units. Why: plain nearest points let the
        template slide along the surface — held out from the template, the wolf's hips and tail base came out 8–14 %
        of a body length behind the artist's at a Chamfer cost 3 % above that of the right fit (MODEL_CARD)."""
        from .mesh_io import vertex_normals
        p = np.asarray(target, np.float64)
        n = np.asarray(target_normals, np.float64)
        self.n0 = vertex_normals(self._v_template, self._faces)[self.idx]
        self.normal_match = (cKDTree(np.vstack([np.hstack([p, weight * n]), np.hstack([p, -weight * n])]),
                                     leafsize=LEAF), float(weight))

    def posed_normals(self, g_rot: np.ndarray, R: np.ndarray) -> np.ndarray:
        """(v, 3) the subset's normals under global joint rotations ``g_rot`` and the similarity's ``R`` (each
        rest normal turned by its blended joint rotation; the shape's own effect on normals left out)."""
        blend = np.einsum("vj,jab->vab", self.w_dense, g_rot)
        n = np.einsum("ab,vbc,vc->va", R, blend, self.n0)
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)

    def buffer(self, name: str, shape: tuple[int, ...]) -> np.ndarray:
        """A scratch array of this shape kept between iterations (the Jacobian is rewritten whole every iteration;
        a fresh multi-megabyte array each time cost more in page faults than some of the products that fill it)."""
        buf = self._buffers.get(name)
        if buf is None or buf.shape != shape:
            buf = self._buffers[name] = np.empty(shape)
        return buf

    def edge_difference(self, u: np.ndarray) -> sparse.csc_matrix:
        """The (3v, E) sparse operator D with ``(X @ D)[:, e] = Σ_a u_ea (X[:, (a, ea)] − X[:, (a, eb)])`` for
        coordinate-major vertex columns (a dense × CSC product: no gathered copies of the Jacobian)."""
        return sparse.csc_matrix((np.concatenate([u, -u], axis=1).ravel(), self._d_rows, self._d_ptr),
                                 shape=self._d_shape)

    @staticmethod
    def is_rest(rot: np.ndarray) -> bool:
        return bool(np.all(rot == np.eye(3)))

    def pose(self, beta: np.ndarray, rot: np.ndarray):
        """Template-frame vertices (subset), global rotations, joint positions, and per-joint contributions."""
        v = self.v0 + self.dirs @ beta
        j = self.j0 + np.einsum("sjc,s->jc", self.jdirs, beta)
        g_rot, g_pos = forward_kinematics(rot, j)
        tr = skinning_transforms(g_rot, g_pos, j)                    # (35, 3, 4)
        per_joint = (v @ tr[:, :, :3].reshape(-1, 3).T).reshape(len(v), NUM_JOINTS, 3) + tr[None, :, :, 3]
        x = np.matmul(self.w_dense[:, None, :], per_joint)[:, 0]
        return x, g_rot, g_pos, j, tr, per_joint

    def rest_edge_lengths(self, beta: np.ndarray) -> np.ndarray:
        v = self.v0 + self.dirs @ beta
        return np.linalg.norm(v[self.edges[:, 0]] - v[self.edges[:, 1]], axis=1)


def _jacobian(prob: _Problem, beta, rot, s, R, free_pose: bool):
    """Posed subset vertices in the asset frame (v, 3) and their Jacobian, parameter-major: (P, 3, v) over
    [σ, ω(3), t(3), β, δ_pose] (every block is then one contiguous write, and H = J Jᵀ one product)."""
    S, nv = prob.S, len(prob.idx)
    n_pose = 3 * len(prob.pose_joints) if free_pose else 0
    J = prob.buffer("J", (7 + S + n_pose, 3, nv))
    sr = s * R
    if not free_pose and prob.is_rest(rot):
        # Rest pose: the vertices are exactly the shaped vertices and linear in β.
        x_t = prob.v0_t + np.tensordot(beta, prob.dirs_t, axes=(0, 0))
        g_rot = rot
        np.matmul(sr, prob.dirs_t, out=J[7:7 + S])                       # s·R·dirs
    else:
        v_t = prob.v0_t + np.tensordot(beta, prob.dirs_t, axes=(0, 0))      # (3, v)
        jt = prob.j0 + np.einsum("sjc,s->jc", prob.jdirs, beta)
        # one FK pass for the joints and the S shape directions of their positions (∂p_j/∂β_s: FK of jdirs_s)
        g_all, p_all = forward_kinematics(np.broadcast_to(rot, (S + 1,) + rot.shape),
                                          np.concatenate([jt[None], prob.jdirs]))
        g_rot, g_pos, dpos = g_all[0], p_all[0], p_all[1:]
        tr = skinning_transforms(g_rot, g_pos, jt)                           # (35, 3, 4)
        # β: s·R·(M_v · dirs_v + Σ_j w_vj ∂b_j/∂β) (module docstring); b_j = p_j − G_j J_j, so
        # ∂b_j/∂β_s = ∂p_j − G_j jdirs_sj.
        db = (dpos - np.einsum("jab,sjb->sja", g_rot, prob.jdirs)) @ sr.T                     # s·R·∂b, (S, 35, 3)
        blend = (np.einsum("ab,jbc->jac", sr, g_rot).reshape(NUM_JOINTS, 9).T @ prob.w_t).reshape(3, 3, nv)
        jb = J[7:7 + S]
        np.matmul(db.transpose(0, 2, 1).reshape(-1, NUM_JOINTS), prob.w_t, out=jb.reshape(-1, nv))
        for b in range(3):
            jb += blend[None, :, b, :] * prob.dirs_t[:, None, b, :]
        if free_pose:
            per_joint = np.matmul(tr[:, :, :3], v_t) + tr[:, :, 3:]               # (35, 3, v)
            wp = prob.w_t[:, None, :] * per_joint
            x_t = wp.sum(axis=0)
            # δ × d with d = y_j − s_j p_j (y_j: the subtree's part of the vertex), one (p, 35) @ (35, 3v) product
            d = (prob.sub @ wp.reshape(NUM_JOINTS, -1)).reshape(-1, 3, nv)
            d -= prob.wsub_t[:, None, :] * g_pos[prob.pose_joints][:, :, None]
            # s·R·(δ × d): J[(p, c), a, v] = Σ_m C[(c, a), m] d[p, m, v], C = s Σ_b ε_abk R_bc R_km
            coef = np.einsum("abk,bc,km->cam", _EPS3, sr, R).reshape(9, 3)
            np.matmul(coef, d, out=J[7 + S:].reshape(-1, 9, nv))
        else:
            x_t = (tr[:, :, :3].reshape(NUM_JOINTS, 9).T @ prob.w_t).reshape(3, 3, nv)
            x_t = np.einsum("abv,bv->av", x_t, v_t) + tr[:, :, 3].T @ prob.w_t
    xa_t = sr @ x_t
    J[0] = xa_t
    J[1:4] = (_OMEGA @ xa_t).reshape(3, 3, nv)                                  # ω × x
    J[4:7] = np.eye(3)[:, :, None]
    return xa_t.T, J, g_rot


def _apply_pose_update(rot, g_rot, pose_joints, delta):
    """Local update R_j ← exp(G_parentᵀ δ_j) R_j for world-frame rotation increments δ_j (all joints at once: the
    parents' global rotations are those of the linearisation point)."""
    rot = rot.copy()
    parents = np.asarray(PARENTS)[pose_joints]
    gp = np.where((parents >= 0)[:, None, None], g_rot[np.maximum(parents, 0)], np.eye(3))
    local = np.einsum("iba,ib->ia", gp, delta)                     # G_parentᵀ δ
    rot[pose_joints] = axis_angle_to_matrix(local) @ rot[pose_joints]
    return rot


LEAF = 32          # kd-tree leaf size for the fit's small clouds (answers are exact whatever it is; 16 → 32 and an
                   # unbalanced build made the Chamfer queries of an iteration about a fifth cheaper)


def point_tree(points: np.ndarray, once: bool = False) -> cKDTree:
    """A kd-tree for the fit's nearest-neighbour queries on a few thousand points: built quickly when it is rebuilt
    every iteration (the posed template), balanced when it is built ``once`` and queried all fit long (the target)."""
    if once:
        return cKDTree(points, leafsize=LEAF)
    return cKDTree(points, leafsize=LEAF, balanced_tree=False, compact_nodes=False)


def _chamfer(xa: np.ndarray, target: np.ndarray, tree_t: cKDTree,
             parts: tuple[np.ndarray, np.ndarray] | None = None):
    """Nearest neighbours both ways. ``parts`` = (region of each template vertex, region of each target point):
    each region's vertices are matched within that region only (a part the other side lacks is matched whole)."""
    if parts is not None:
        return _part_chamfer(xa, target, *parts)
    d_tx, nn_t = tree_t.query(xa, workers=1)          # small queries: threads cost more than they save
    tree_x = point_tree(xa)
    d_xt, nn_x = tree_x.query(target, workers=1)
    return d_tx, nn_t, d_xt, nn_x


def _normal_chamfer(xa: np.ndarray, xn: np.ndarray, n_target: int, match: tuple[cKDTree, float]):
    """:func:`_chamfer` with correspondences nearest in [p, w·n] (:meth:`_Problem.match_normals`)."""
    tree6, w = match
    d_tx, k = tree6.query(np.hstack([xa, w * xn]), workers=1)
    nn_t = k % n_target
    tx = point_tree(np.vstack([np.hstack([xa, w * xn]), np.hstack([xa, -w * xn])]))
    d_xt, k = tx.query(tree6.data[:n_target], workers=1)
    return d_tx, nn_t, d_xt, k % len(xa)


def _part_chamfer(xa: np.ndarray, target: np.ndarray, x_regions: np.ndarray, t_regions: np.ndarray):
    """:func:`_chamfer` with each region matched within itself (one small tree per region and side)."""
    d_tx, nn_t = np.empty(len(xa)), np.empty(len(xa), dtype=np.int64)
    d_xt, nn_x = np.empty(len(target)), np.empty(len(target), dtype=np.int64)
    x_left, t_left = np.ones(len(xa), bool), np.ones(len(target), bool)
    for r in np.intersect1d(x_regions, t_regions):
        xi, ti = np.flatnonzero(x_regions == r), np.flatnonzero(t_regions == r)
        d, k = point_tree(target[ti]).query(xa[xi], workers=1)
        d_tx[xi], nn_t[xi] = d, ti[k]
        d, k = point_tree(xa[xi]).query(target[ti], workers=1)
        d_xt[ti], nn_x[ti] = d, xi[k]
        x_left[xi], t_left[ti] = False, False
    if x_left.any():
        d, k = point_tree(target).query(xa[x_left], workers=1)
        d_tx[x_left], nn_t[x_left] = d, k
    if t_left.any():
        d, k = point_tree(xa).query(target[t_left], workers=1)
        d_xt[t_left], nn_x[t_left] = d, k
    return d_tx, nn_t, d_xt, nn_x


def _moment_similarity(prob: _Problem, beta: np.ndarray, rot: np.ndarray, R: np.ndarray, target: np.ndarray):
    """Scale and translation that match the posed template's centroid and RMS radius to the target's (rotation R)."""
    x, *_ = prob.pose(beta, rot)
    xr = x @ R.T
    s = np.sqrt(((target - target.mean(0)) ** 2).sum(1).mean() / ((xr - xr.mean(0)) ** 2).sum(1).mean())
    return float(s), R.copy(), target.mean(0) - s * xr.mean(0)


def _linearise(prob: _Problem, target: np.ndarray, tree_t: cKDTree, cfg: "FitConfig", scale_ref: float,
               free_pose: bool, beta, rot, s, R, t, pose_vec):
    """Cost, Gauss–Newton normal matrix H = AᵀA and gradient g = Aᵀr at the given parameters (correspondences
    re-found here). A is never built: the target → template rows of a template vertex all share its Jacobian, so
    they enter H as that vertex's rows weighted by how many targets chose it (half the rows, no gather)."""
    S = prob.S
    xa, J, g_rot = _jacobian(prob, beta, rot, s, R, free_pose)
    P = J.shape[0]
    xa = xa + t
    if prob.normal_match is not None and prob.parts is None:
        d_tx, nn_t, d_xt, nn_x = _normal_chamfer(xa, prob.posed_normals(g_rot, R), len(target), prob.normal_match)
    else:
        d_tx, nn_t, d_xt, nn_x = _chamfer(xa, target, tree_t, prob.parts)
    unit = 1.0 / (scale_ref * np.sqrt(len(xa) + len(target)))
    r1 = (xa - target[nn_t]) * unit                                   # (V, 3) template → target
    r2 = (xa[nn_x] - target) * unit                                   # (N, 3) target → template
    chosen = np.bincount(nn_x, minlength=len(xa)).astype(np.float64)
    r2_sum = np.stack([np.bincount(nn_x, weights=r2[:, c], minlength=len(xa)) for c in range(3)])   # (3, V)
    J2 = J.reshape(P, -1)                                             # columns: (coordinate, vertex)
    Jw = np.multiply(J2, np.tile(unit * np.sqrt(1.0 + chosen), 3), out=prob.buffer("Jw", J2.shape))
    H = Jw @ Jw.T
    g = J2 @ ((r1.T + r2_sum).ravel() * unit)
    cost = float((r1 ** 2).sum() + (r2 ** 2).sum())
    # Edge-length preservation: posed edge lengths equal s × rest edge lengths (of the current β).
    ea, eb = prob.edges[:, 0], prob.edges[:, 1]
    ev = xa[ea] - xa[eb]
    el = np.linalg.norm(ev, axis=1)
    rest = s * prob.rest_edge_lengths(beta)
    u = ev / np.maximum(el[:, None], 1e-12)
    we = np.sqrt(cfg.w_edge / len(ea)) / (scale_ref * 0.05)
    r3 = (el - rest) * we
    # the edge rows u_e · (J_ea − J_eb), parameter-major (P, E): J2 times a sparse difference operator
    J3 = np.asarray(J2 @ prob.edge_difference(u * we))
    J3[0] -= rest * we                      # d(s·rest)/dσ
    H += J3 @ J3.T
    g += J3 @ r3
    cost += float(r3 @ r3)
    # priors on β and on the pose increments: diagonal rows
    H[7:7 + S, 7:7 + S] += cfg.w_beta * np.eye(S)
    g[7:7 + S] += cfg.w_beta * beta
    cost += float(cfg.w_beta * beta @ beta)
    if free_pose:
        n_pose = P - 7 - S
        H[7 + S:, 7 + S:] += cfg.w_pose * np.eye(n_pose)
        g[7 + S:] += cfg.w_pose * pose_vec
        cost += float(cfg.w_pose * pose_vec @ pose_vec)
    return cost, H, g, g_rot


def _fit_one(prob: _Problem, target: np.ndarray, tree_t: cKDTree, R0: np.ndarray, cfg: "FitConfig", scale_ref: float,
             iterations: int, free_pose: bool, init=None, tick=None):
    """One Levenberg–Marquardt fit; ``tick()`` (optional) is called after every iteration (progress, cancel)."""
    S = prob.S
    if init is None:
        beta = np.zeros(S)
        rot = np.broadcast_to(np.eye(3), (NUM_JOINTS, 3, 3)).copy()
        s, R, t = _moment_similarity(prob, beta, rot, R0, target)
    else:
        beta, rot, s, R, t = (np.array(a, dtype=np.float64, copy=True) if not np.isscalar(a) else a for a in init)
    n_pose = 3 * len(prob.pose_joints) if free_pose else 0
    lam = cfg.damping
    pose_vec = np.zeros(n_pose)

    # Levenberg–Marquardt: accept a step only if it lowers the cost, else return to the best point and damp more.
    params = (beta, rot, s, R, t, pose_vec)
    best = None                                   # (cost, params, H, g, g_rot)
    for _ in range(iterations):
        cost, H, g, g_rot = _linearise(prob, target, tree_t, cfg, scale_ref, free_pose, *params)
        if best is not None and cost >= best[0]:
            lam *= 10.0
            if lam > 1e3:
                break
        else:
            gain = np.inf if best is None else (best[0] - cost) / best[0]
            best = (cost, params, H, g, g_rot)
            lam = max(lam / 3.0, cfg.damping)
            if gain < cfg.tolerance:
                break
        cost0, (beta, rot, s, R, t, pose_vec), H, g, g_rot = best
        step = -np.linalg.solve(H + lam * np.diag(np.diag(H) + 1e-9), g)
        s = s * np.exp(step[0])
        R = axis_angle_to_matrix(step[1:4]) @ R  # ω rotates s·R·x about the asset origin; t is separate
        t = t + step[4:7]
        beta = beta + step[7:7 + S]
        if free_pose:
            rot = _apply_pose_update(rot, g_rot, prob.pose_joints, step[7 + S:].reshape(-1, 3))
            pose_vec = pose_vec + step[7 + S:]
        params = (beta, rot, s, R, t, pose_vec)
        if tick is not None:
            tick()
    cost, (beta, rot, s, R, t, _), *_ = best
    return (beta, rot, s, R, t), cost
