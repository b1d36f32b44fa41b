"""Template fitting (the paper's Sec. 3.3 (i)): recover a mesh's shape β̂, bind rotations θ̂_bind and placement.

Minimises ``λ_ch · D_ch(V_tmpl(β, θ_bind), V) + λ_e · E_edge`` — bidirectional Chamfer between the posed template and
points sampled on the asset, plus edge-length preservation on the template topology — over β, per-joint bind rotations
and a similarity ``x_asset = s·R·x + t``, from several orientation hypotheses.

Solver: Gauss–Newton (Levenberg–Marquardt damping) with correspondences re-found every iteration (ICP style) and
analytic Jacobians, numpy/scipy only (it runs inside Blender, where torch is not available):

* β enters the posed vertices linearly when rotations are held fixed (shaped vertices and FK joint positions are both
  linear in β), so its Jacobian column is an LBS of the shape direction with the current transforms.
* A world-frame rotation δ of joint j about its position moves every vertex by ``δ × (y_j − s_j p_j)`` where
  ``y_j`` is the part of the vertex contributed by j's subtree and ``s_j`` that subtree's total weight.
* The similarity's Jacobian is the usual one.

A coarse stage fits only similarity and β from every orientation hypothesis; the best few go on to the full fit.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ..body.kinematics import forward_kinematics, skinning_transforms
from ..body.model import BodyModel, body_length
from ..body.rotations import axis_angle_to_matrix, geodesic_angle
from ..body.skeleton import JOINT_INDEX, NUM_JOINTS, PARENTS, children
from ..body.skinning import linear_blend_skinning


@dataclass
class FitConfig:
    """Weights and iteration counts of the fit (defaults tuned on the synthetic benchmark)."""

    n_samples: int = 3000            # points sampled on the asset surface
    n_template: int = 2500           # template vertices used in the Chamfer term
    coarse_iterations: int = 8
    scan_template: int = 700         # template vertices / asset points used to rank the orientation hypotheses
    scan_samples: int = 1000
    fine_iterations: int = 30        # the full fit (pose free), on a mid-size subset: mid_template × mid_samples
    mid_template: int = 1000
    mid_samples: int = 1200
    polish_iterations: int = 15      # then the winner alone on n_template × n_samples
    scan_keep: int = 16              # orientations kept for the coarse scan after a one-shot Chamfer ranking
    keep_hypotheses: int = 2
    w_edge: float = 0.1              # λ_e relative to λ_ch = 1 (both per point, in units of body length)
    w_beta: float = 1e-6             # β prior
    w_pose: float = 1e-6             # bind-pose prior (radians)
    damping: float = 1e-4
    tolerance: float = 2e-3          # stop when an iteration lowers the cost by less than this fraction
    seed: int = 0
    # Shape presets tried as starting points for the most promising orientations (those the model has).
    preset_starts: tuple[str, ...] = ("cats", "dogs", "horses", "cows", "hippos", "rabbit", "elephant")
    # Joints whose bind rotation is free; the others stay at identity (their effect is tiny or redundant).
    pose_joints: tuple[str, ...] = (
        "root", "pelvis0", "spine1", "spine3", "Neck", "Head",
        "LLeg1", "LLeg2", "LLeg3", "RLeg1", "RLeg2", "RLeg3",
        "LLegBack1", "LLegBack2", "LLegBack3", "RLegBack1", "RLegBack2", "RLegBack3",
        "Tail1", "Tail3", "Tail5", "LEar", "REar",
    )


@dataclass
class FitResult:
    """The fitted template in the asset's frame and everything needed to rig it."""

    beta: np.ndarray                 # (S,)
    bind_rotmats: np.ndarray         # (35, 3, 3) local bind rotations θ̂_bind
    scale: float                     # s of x_asset = s·R·x + t
    rotation: np.ndarray             # (3, 3) R
    translation: np.ndarray          # (3,) t
    joints: np.ndarray               # (35, 3) fitted bind-pose joints in the asset frame
    vertices: np.ndarray             # (V, 3) fitted template vertices in the asset frame
    residual: float                  # RMS bidirectional Chamfer distance / body length
    confidence: float                # 0..1
    shape_distance: float            # distance of β̂ to the nearest shape preset (β units, "size" left out)
    hypothesis: int                  # index of the winning orientation hypothesis
    warnings: list[str] = field(default_factory=list)
    shape_norm: float = 0.0          # |β̂| ("size" left out): its distance from the mean animal

    @property
    def body_length(self) -> float:
        return float(body_length(self.joints))


def axis_rotations() -> np.ndarray:
    """The 24 proper rotations that map coordinate axes onto coordinate axes."""
    mats = []
    for perm in ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)):
        for signs in np.ndindex(2, 2, 2):
            m = np.zeros((3, 3))
            for r, c in enumerate(perm):
                m[r, c] = 1.0 if signs[r] == 0 else -1.0
            if np.linalg.det(m) > 0:
                mats.append(m)
    return np.array(mats)


def orientation_hypotheses(points: np.ndarray, kinds: bool = False):
    """Candidate rotations R (asset ← template): the 24 axis-aligned ones, the 24 of the asset's principal frame and
    the principal frame's :func:`sagittal_hypotheses`; with ``kinds`` also a bool array, True for the sagittal
    ones."""
    axis = axis_rotations()
    c = points - points.mean(0)
    _, _, vt = np.linalg.svd(c[:: max(1, len(c) // 4000)], full_matrices=False)
    frame = vt.T
    if np.linalg.det(frame) < 0:
        frame[:, 2] *= -1
    # Template principal order is (length=Y, height=Z, width=X) roughly; map its axes onto the asset's.
    tmpl_frame = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # columns: Y, Z, X in template
    pca = np.array([frame @ a @ tmpl_frame.T for a in axis])
    sag = sagittal_hypotheses(frame[:, 2], frame[:, 0])
    hyps = np.concatenate([axis, pca, sag])
    is_sag = np.r_[np.zeros(len(axis) + len(pca), bool), np.ones(len(sag), bool)]
    # Drop near-duplicates (within 20°: an almost axis-aligned asset gives nearly the same set twice).
    keep: list[int] = []
    for i, h in enumerate(hyps):
        if all(float(geodesic_angle(h, hyps[k])) > np.radians(20.0) for k in keep):
            keep.append(i)
    return (hyps[keep], is_sag[keep]) if kinds else hyps[keep]


SAGITTAL_STEP_DEG = 30.0
SAGITTAL_GAIN = 0.8        # ... and each must cost under this fraction of the best principal-frame start


def sagittal_hypotheses(width: np.ndarray, major: np.ndarray, step_deg: float = SAGITTAL_STEP_DEG) -> np.ndarray:
    """Rotations that put the template's width axis (X) on ``width`` (either way) and its length axis anywhere in the
    plane across it, every ``step_deg``. Why: an animal is narrow, so its thinnest principal axis is its width, but
    its longest need not be its length — a long neck and head (an alpaca) tilt the principal frame in the body's own
    plane, and every one of the 24 principal-frame hypotheses then started 30–45° off (the suite's rotated alpaca was
    fitted upside down and refused)."""
    w = np.asarray(width, np.float64) / np.linalg.norm(width)
    u = np.asarray(major, np.float64) - np.dot(major, w) * w
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    out = []
    for sign in (1.0, -1.0):
        for theta in np.radians(np.arange(0.0, 360.0, step_deg)):
            y = np.cos(theta) * u + np.sin(theta) * v
            x = sign * w
            out.append(np.stack([x, y, np.cross(x, y)], axis=1))
    return np.array(out)


SUPPORT_BAND = 0.15        # a base plate or ground patch lies in the lowest 15 % of the extent along some axis
SUPPORT_BIN = 0.005        # in slabs this thin (fraction of the extent) ...
SUPPORT_DENSITY = 0.04     # ... holding this fraction of the surface points or more
SUPPORT_SPREAD = 0.5       # and spanning at least half the points' extent across the axis


def support_points(points: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, float]:
    """Which surface points belong to a flat support under the animal (a display base, a ground patch), the
    support's normal (None when there is none) and its top along that normal (points with ``p·n ≤ top`` are support).

    A support is what the template has no counterpart for and what misleads every orientation hypothesis (a plate
    1.3× the footprint is most of the surface): along each asset axis and each principal axis, the lowest
    SUPPORT_BAND of the extent is cut into SUPPORT_BIN-thin slabs; slabs holding ≥ SUPPORT_DENSITY of all points
    whose points span ≥ SUPPORT_SPREAD of the whole cloud across the axis are flat support (a lying animal's belly
    or a standing animal's paws are neither that dense nor that wide); everything up to the top dense slab goes."""
    pts = np.asarray(points, np.float64)
    c = pts - pts.mean(0)
    _, _, vt = np.linalg.svd(c[:: max(1, len(c) // 4000)], full_matrices=False)
    dirs = np.concatenate([np.eye(3), -np.eye(3), vt, -vt])
    best, best_mask, best_dir, best_top = 0.0, np.zeros(len(pts), bool), None, float("-inf")
    for n in dirs:
        h = pts @ n
        lo, ext = float(h.min()), float(np.ptp(h))
        if ext <= 0:
            continue
        nb = int(round(SUPPORT_BAND / SUPPORT_BIN))
        idx = np.floor((h - lo) / (SUPPORT_BIN * ext)).astype(np.int64)
        counts = np.bincount(idx[idx < nb], minlength=nb)
        dense = np.flatnonzero(counts >= SUPPORT_DENSITY * len(pts))
        if dense.size == 0:
            continue
        across = c - np.outer(c @ n, n)
        span_all = np.ptp(across, axis=0).max()
        slab = across[np.isin(idx, dense)]
        if np.ptp(slab, axis=0).max() < SUPPORT_SPREAD * span_all:
            continue
        top = lo + (dense.max() + 2) * SUPPORT_BIN * ext
        mask = h <= top
        if mask.mean() > best and mask.mean() < 0.95:
            best, best_mask, best_dir, best_top = float(mask.mean()), mask, n, top
    return best_mask, best_dir, best_top


def _skew_apply(d: np.ndarray) -> np.ndarray:
    """For vectors d (..., 3), the (..., 3, 3) matrix M with M @ ω = ω × d  (i.e. −[d]×)."""
    z = np.zeros(d.shape[:-1])
    return np.stack([
        np.stack([z, d[..., 2], -d[..., 1]], -1),
        np.stack([-d[..., 2], z, d[..., 0]], -1),
        np.stack([d[..., 1], -d[..., 0], z], -1),
    ], -2)


def _subtree_masks() -> np.ndarray:
    """(35, 35) boolean: mask[j, k] is True when k is j or one of its descendants."""
    kids = children()
    mask = np.eye(NUM_JOINTS, dtype=bool)
    for j in reversed(range(NUM_JOINTS)):
        for c in kids[j]:
            mask[j] |= mask[c]
    return mask


class _Problem:
    """The template side of the fit: a vertex subset, its weights, edges and shape basis."""

    def __init__(self, model: BodyModel, cfg: FitConfig):
        rng = np.random.default_rng(cfg.seed)
        n = model.num_vertices
        self.idx = np.sort(rng.choice(n, size=min(cfg.n_template, n), replace=False))
        self.w_dense = model.weights[self.idx]
        self.dirs = model.shapedirs[self.idx]                  # (v, 3, S)
        self.jdirs = np.einsum("jv,vcs->sjc", model.J_regressor, model.shapedirs)  # (S, 35, 3)
        self.v0 = model.v_template[self.idx]
        self.j0 = model.J_regressor @ model.v_template
        f = model.faces
        e = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0)
        # Edges with both ends in the subset (the subset is random, so use full-mesh edges mapped where possible).
        pos = -np.ones(n, dtype=np.int64)
        pos[self.idx] = np.arange(len(self.idx))
        e = pos[e]
        self.edges = e[(e >= 0).all(1)]
        self.subtree = _subtree_masks()
        self.pose_joints = np.array([JOINT_INDEX[j] for j in cfg.pose_joints], dtype=np.int64)
        self.S = model.num_shapes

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
    """Posed subset vertices in the asset frame and their Jacobian (v, 3, P) over [σ, ω(3), t(3), β, δ_pose]."""
    if not free_pose and prob.is_rest(rot):
        # Rest pose: the vertices are exactly the shaped vertices and linear in β.
        x = prob.v0 + prob.dirs @ beta
        jb = prob.dirs
        g_rot = rot
    else:
        x, g_rot, g_pos, j, tr, per_joint = prob.pose(beta, rot)
        # β: LBS of each shape direction with the current rotations (exact: vertices are linear in β).
        _, dpos = forward_kinematics(np.broadcast_to(rot, (prob.S,) + rot.shape), prob.jdirs)
        trk = skinning_transforms(np.broadcast_to(g_rot, (prob.S,) + g_rot.shape), dpos, prob.jdirs)  # (S,35,3,4)
        blend = (prob.w_dense @ trk.transpose(1, 0, 2, 3).reshape(NUM_JOINTS, -1)).reshape(len(x), prob.S, 3, 4)
        jb = np.einsum("vsab,vbs->vas", blend[..., :3], prob.dirs) + blend[..., 3].transpose(0, 2, 1)
    xa = s * x @ R.T
    cols = [xa[..., None], _skew_apply(xa), np.broadcast_to(np.eye(3), x.shape + (3,))]
    cols.append(s * np.einsum("ab,vbk->vak", R, jb))
    if free_pose:
        pj = prob.pose_joints
        sub = prob.subtree[pj].astype(np.float64)                       # (p, 35)
        wsub = prob.w_dense @ sub.T                                      # (v, p) subtree weight
        ysub = np.matmul(prob.w_dense[:, None, :] * sub[None], per_joint)  # (v, p, 3)
        d = ysub - wsub[..., None] * g_pos[pj][None]                    # (v, p, 3)
        jp = _skew_apply(d)                                              # (v, p, 3, 3): δ ↦ δ × d
        jp = (s * np.einsum("ab,vpbc->vapc", R, jp)).reshape(len(x), 3, -1)
        cols.append(jp)
    return xa, np.concatenate(cols, axis=-1), g_rot


def _apply_pose_update(rot, g_rot, pose_joints, delta):
    """Local update R_j ← exp(G_parentᵀ δ_j) R_j for world-frame rotation increments δ_j."""
    rot = rot.copy()
    for i, jidx in enumerate(pose_joints):
        p = PARENTS[jidx]
        gp = g_rot[p] if p >= 0 else np.eye(3)
        rot[jidx] = axis_angle_to_matrix(gp.T @ delta[i]) @ rot[jidx]
    return rot


def _chamfer(xa: np.ndarray, target: np.ndarray, tree_t: cKDTree):
    d_tx, nn_t = tree_t.query(xa, workers=1)          # small queries: threads cost more than they save
    tree_x = cKDTree(xa)
    d_xt, nn_x = tree_x.query(target, workers=1)
    return d_tx, nn_t, d_xt, nn_x


def _moment_similarity(prob: _Problem, beta: np.ndarray, rot: np.ndarray, R: np.ndarray, target: np.ndarray):
    """Scale and translation that match the posed template's centroid and RMS radius to the target's (rotation R)."""
    x, *_ = prob.pose(beta, rot)
    xr = x @ R.T
    s = np.sqrt(((target - target.mean(0)) ** 2).sum(1).mean() / ((xr - xr.mean(0)) ** 2).sum(1).mean())
    return float(s), R.copy(), target.mean(0) - s * xr.mean(0)


def _fit_one(prob: _Problem, target: np.ndarray, tree_t: cKDTree, R0: np.ndarray, cfg: FitConfig, scale_ref: float,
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
    P = 7 + S + n_pose
    lam = cfg.damping
    pose_vec = np.zeros(n_pose)

    def linearise(beta, rot, s, R, t, pose_vec):
        """Cost, Gauss–Newton normal matrix H = AᵀA and gradient g = Aᵀr at the given parameters (correspondences
        re-found here). A is never built: the target → template rows of a template vertex all share its Jacobian,
        so they enter H as that vertex's rows weighted by how many targets chose it (half the rows, no gather)."""
        xa, J, g_rot = _jacobian(prob, beta, rot, s, R, free_pose)
        xa = xa + t
        d_tx, nn_t, d_xt, nn_x = _chamfer(xa, target, tree_t)
        unit = 1.0 / (scale_ref * np.sqrt(len(xa) + len(target)))
        r1 = (xa - target[nn_t]) * unit                                   # (V, 3) template → target
        r2 = (xa[nn_x] - target) * unit                                   # (N, 3) target → template
        chosen = np.bincount(nn_x, minlength=len(xa)).astype(np.float64)
        r2_sum = np.stack([np.bincount(nn_x, weights=r2[:, c], minlength=len(xa)) for c in range(3)], axis=1)
        Ju = J * unit
        Jw = (Ju * np.sqrt(1.0 + chosen)[:, None, None]).reshape(-1, P)
        H = Jw.T @ Jw
        g = Ju.reshape(-1, P).T @ (r1 + r2_sum).ravel()
        cost = float((r1 ** 2).sum() + (r2 ** 2).sum())
        # Edge-length preservation: posed edge lengths equal s × rest edge lengths (of the current β).
        ea, eb = prob.edges[:, 0], prob.edges[:, 1]
        ev = xa[ea] - xa[eb]
        el = np.linalg.norm(ev, axis=1)
        rest = s * prob.rest_edge_lengths(beta)
        u = ev / np.maximum(el[:, None], 1e-12)
        we = np.sqrt(cfg.w_edge / len(ea)) / (scale_ref * 0.05)
        r3 = (el - rest) * we
        J3 = np.einsum("ea,eap->ep", u, J[ea] - J[eb]) * we
        J3[:, 0] -= rest * we                   # d(s·rest)/dσ
        H += J3.T @ J3
        g += J3.T @ r3
        cost += float(r3 @ r3)
        # priors on β and on the pose increments: diagonal rows
        H[7:7 + S, 7:7 + S] += cfg.w_beta * np.eye(S)
        g[7:7 + S] += cfg.w_beta * beta
        cost += float(cfg.w_beta * beta @ beta)
        if free_pose:
            H[7 + S:, 7 + S:] += cfg.w_pose * np.eye(n_pose)
            g[7 + S:] += cfg.w_pose * pose_vec
            cost += float(cfg.w_pose * pose_vec @ pose_vec)
        return cost, H, g, g_rot

    # Levenberg–Marquardt: accept a step only if it lowers the cost, else return to the best point and damp more.
    params = (beta, rot, s, R, t, pose_vec)
    best = None                                   # (cost, params, H, g, g_rot)
    for _ in range(iterations):
        cost, H, g, g_rot = linearise(*params)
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


# How implausible a fitted shape is (β units): its distance from the mean animal, or from the nearest preset plus
# PRESET_MARGIN when that is smaller (an elephant or hippo preset lies 9–11 units out). Measured on the rig suite with
# leave-one-species-out templates (an unseen species has no preset of its own: under the earlier rule, distance to
# the nearest preset alone, the held-out alpaca, wolf and cow read 5.2–8.0 and 26 of 121 good rigs were refused):
# good fits ≤ 9.02, the procedural biped, bird and sphere ≥ 9.4. MAX_PLAUSIBILITY sits between them, where
# fit_confidence reaches 1/3 (kirin_core.rig.verdict.REFUSE_CONFIDENCE). The margin is thin (a biped of other
# proportions may pass); the residual and the verdict's other checks stand beside it.
PRESET_MARGIN = 3.5
MAX_PLAUSIBILITY = 9.2


def shape_plausibility(shape_norm: float, shape_distance: float) -> float:
    """min(|β̂|, distance to the nearest preset + PRESET_MARGIN): larger is less like any animal."""
    return float(min(shape_norm, shape_distance + PRESET_MARGIN))


def fit_confidence(residual: float, plausibility: float) -> float:
    """0..1 from the fit residual (fraction of body length: 1/3 at 6 %) and the shape's implausibility (1/3 at
    MAX_PLAUSIBILITY); the smaller of the two."""
    return float(np.clip(min(1.0 - (residual - 0.02) / 0.06, 1.0 - (plausibility - (MAX_PLAUSIBILITY - 2.0)) / 3.0),
                         0.0, 1.0))


CLOSE_COST = 1.15          # finalists whose Chamfer costs are within this factor are told apart by their pose
POSE_RATIO = 0.85          # ... the one needing at most this fraction of the other's joint rotation wins


def pose_energy(rot: np.ndarray) -> float:
    """Sum of the bind pose's joint rotation angles below the root (radians): how bent the template had to be."""
    return float(np.sum(geodesic_angle(np.asarray(rot, np.float64)[1:], np.eye(3))))


def _pick_fit(fitted: list[tuple]) -> tuple:
    """The finalist with the lowest cost, unless one within CLOSE_COST of it needs clearly less bending (≤ POSE_RATIO of
    its joint rotation): a template fitted back to front matches a mid-gallop cow about as closely (Chamfer 0.00135
    vs 0.00143 on the rig suite's cow) but needed 11.4 rad of joint rotation against 8.8 the right way round."""
    ranked = sorted(fitted, key=lambda f: f[0])
    best = ranked[0]
    for other in ranked[1:]:
        if other[0] <= CLOSE_COST * best[0] and pose_energy(other[2][1]) <= POSE_RATIO * pose_energy(best[2][1]):
            best = other
    return best


class _Work:
    """Progress of :func:`fit_template` as a fraction of planned work: each Levenberg–Marquardt iteration counts as
    its problem's template vertices × parameters (what one Jacobian and normal matrix cost), so the fraction moves
    after every iteration of every stage, not once per stage. A fit that converges early is credited its planned
    iterations when it ends, so the fraction never goes back."""

    def __init__(self, progress, total: float):
        self.progress, self.total, self.done, self.message = progress, max(float(total), 1e-9), 0.0, ""

    @staticmethod
    def unit(prob: "_Problem", free_pose: bool) -> float:
        return float(len(prob.idx) * (7 + prob.S + (3 * len(prob.pose_joints) if free_pose else 0)))

    def say(self, message: str) -> None:
        self.message = message
        if self.progress:
            self.progress(min(1.0, self.done / self.total), message)

    def fit(self, prob, free_pose: bool, iterations: int, message: str, *args, **kwargs):
        """``_fit_one`` with a tick per iteration; credits the planned iterations at the end."""
        unit, start = self.unit(prob, free_pose), self.done
        count = [0]

        def tick():
            count[0] += 1
            self.done = start + unit * min(count[0], iterations)
            self.say(f"{message} (iteration {count[0]}/{iterations})")
        self.say(message)
        out = _fit_one(prob, *args, iterations=iterations, free_pose=free_pose, tick=tick if self.progress else None,
                       **kwargs)
        self.done = start + unit * iterations
        return out

    def skip(self, prob, free_pose: bool, iterations: int) -> None:
        self.done += self.unit(prob, free_pose) * iterations


def fit_template(model: BodyModel, points: np.ndarray, cfg: FitConfig | None = None,
                 hypotheses: np.ndarray | None = None, progress=None, up_hint: np.ndarray | None = None) -> FitResult:
    """Fit ``model`` to asset surface ``points`` (N, 3). ``progress(fraction, message)`` is called as work advances;
    ``up_hint`` (the normal of a base the animal stands on) keeps only the orientations within 45° of upright."""
    cfg = cfg or FitConfig()
    rng = np.random.default_rng(cfg.seed)
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) > cfg.n_samples:
        pts = pts[rng.choice(len(pts), cfg.n_samples, replace=False)]
    tree_t = cKDTree(pts)
    prob = _Problem(model, cfg)
    if hypotheses is None:
        hyps, sagittal = orientation_hypotheses(pts, kinds=True)
    else:
        hyps = np.asarray(hypotheses)
        sagittal = np.zeros(len(hyps), bool)
    if up_hint is not None and hypotheses is None:       # on a base (:func:`support_points`): up is its normal
        up_ok = hyps[:, :, 2] @ np.asarray(up_hint, np.float64) > np.cos(np.radians(45.0))
        if up_ok.any():
            hyps, sagittal = hyps[up_ok], sagittal[up_ok]
    scale_ref = float(np.sqrt(((pts - pts.mean(0)) ** 2).sum(1).mean())) * 2.0
    # Coarse search over orientations on a light subsample: a few similarity+β steps each; the most promising go on.
    scan_cfg = FitConfig(**{**cfg.__dict__, "n_template": cfg.scan_template})
    scan_prob = _Problem(model, scan_cfg)
    scan_pts = pts[rng.choice(len(pts), min(len(pts), cfg.scan_samples), replace=False)]
    scan_tree = cKDTree(scan_pts)
    # First rank every orientation by one Chamfer evaluation of the moment-matched template (no iterations), so the
    # iterated scan only looks at the plausible ones.
    rest_rot = np.broadcast_to(np.eye(3), (NUM_JOINTS, 3, 3)).copy()
    x0 = scan_prob.v0
    n_order = min(len(hyps), max(1, cfg.scan_keep))
    starts = [model.preset(n) for n in cfg.preset_starts if n in model.presets]
    n_refine = min(n_order, 3 * cfg.keep_hypotheses)
    mid_prob = _Problem(model, FitConfig(**{**cfg.__dict__, "n_template": cfg.mid_template}))
    scan_unit, mid_unit, full_unit = (_Work.unit(scan_prob, False), _Work.unit(mid_prob, True),
                                      _Work.unit(prob, True))
    rank_unit = 0.5 * scan_unit                 # one Chamfer evaluation, no Jacobian (measured: ~half an iteration)
    work = _Work(progress, rank_unit * len(hyps)
                 + scan_unit * (3 * n_order + cfg.coarse_iterations * (n_refine + len(starts) + 1))
                 + mid_unit * cfg.fine_iterations * (cfg.keep_hypotheses + 1)
                 + full_unit * max(cfg.polish_iterations, 0))
    ranked = []
    for i, R0 in enumerate(hyps):
        s0, _, t0 = _moment_similarity(scan_prob, np.zeros(scan_prob.S), rest_rot, R0, scan_pts)
        d_tx, _, d_xt, _ = _chamfer(s0 * x0 @ R0.T + t0, scan_pts, scan_tree)
        ranked.append((float((d_tx ** 2).mean() + (d_xt ** 2).mean()), i))
        work.done += rank_unit
        work.say(f"ranking orientation {i + 1}/{len(hyps)}")
    order = [i for _, i in sorted(ranked)[:n_order]]
    coarse = []
    for k, i in enumerate(order):
        params, cost = work.fit(scan_prob, False, 3, f"orientation {k + 1}/{len(order)}",
                                scan_pts, scan_tree, hyps[i], cfg, scale_ref)
        coarse.append((cost, i, params))
    coarse.sort(key=lambda c: c[0])
    # A sagittal hypothesis goes on only when it beats every principal-frame one clearly (SAGITTAL_GAIN): it is there
    # for bodies whose principal frame is tilted (a long neck); on a shape with no body axes (a ball) the extra
    # starts only gave a non-animal more chances to pass as one (the suite's sphere and biped were rigged).
    plain = [c[0] for c in coarse if not sagittal[c[1]]]
    if plain:
        coarse = [c for c in coarse if not sagittal[c[1]] or c[0] < SAGITTAL_GAIN * min(plain)]
    refined = []
    for k, (cost, i, params) in enumerate(coarse[:n_refine]):
        params, cost = work.fit(scan_prob, False, cfg.coarse_iterations, f"refining orientation {k + 1}/{n_refine}",
                                scan_pts, scan_tree, hyps[i], cfg, scale_ref, init=params)
        refined.append((cost, i, params))
    # From the best orientation, also start from shape presets: extreme shapes (rabbit, elephant) are far from β = 0.
    for cost, i, params in sorted(refined, key=lambda c: c[0])[:1]:
        for k, b0 in enumerate(starts):
            # The similarity found for β ≈ 0 does not suit another shape (a preset's size and proportions differ):
            # start each preset with the scale and translation that match its own centroid and spread.
            init = (b0, params[1]) + _moment_similarity(scan_prob, b0, params[1], params[3], scan_pts)
            p2, c2 = work.fit(scan_prob, False, cfg.coarse_iterations, f"shape start {k + 1}/{len(starts)}",
                              scan_pts, scan_tree, hyps[i], cfg, scale_ref, init=init)
            refined.append((c2, i, p2))
    coarse = sorted(refined, key=lambda c: c[0])
    best = None
    # Refine the best few; a runner-up far worse than the best (or the same orientation) is not worth refining.
    finalists = [coarse[0]]
    for c in coarse[1:]:
        if len(finalists) >= cfg.keep_hypotheses:
            break
        if c[0] < 1.5 * coarse[0][0] and all(c[1] != f[1] for f in finalists):
            finalists.append(c)
    # Head and tail: a pose the coarse fit cannot read (grazing, mid-gallop) can leave the animal back to front with
    # a similar Chamfer cost, so the best orientation turned 180° about its up joins the finalists and the pose-free
    # fits decide (measured on the rig suite: a grazing horse and a galloping cow were fitted reversed).
    _, i0, p0 = finalists[0]
    flip_r = p0[3] @ np.diag([-1.0, -1.0, 1.0])
    if all(float(geodesic_angle(flip_r, f[2][3])) > np.radians(90.0) for f in finalists):
        init = (p0[0], p0[1]) + _moment_similarity(scan_prob, p0[0], p0[1], flip_r, scan_pts)
        pf, cf = work.fit(scan_prob, False, cfg.coarse_iterations, "head or tail",
                          scan_pts, scan_tree, flip_r, cfg, scale_ref, init=init)
        hyps = np.concatenate([hyps, flip_r[None]])
        finalists.append((cf, len(hyps) - 1, pf))
    else:
        work.skip(scan_prob, False, cfg.coarse_iterations)
    # Coarse to fine: the finalists' pose-free fits on a mid-size subset (most of the iterations, at a third of the
    # cost), then the winner alone polished on the full subsets.
    mid_pts = pts[rng.choice(len(pts), min(len(pts), cfg.mid_samples), replace=False)]
    mid_tree = cKDTree(mid_pts)
    fitted = []
    for rank, (cost, i, params) in enumerate(finalists):
        params, cost = work.fit(mid_prob, True, cfg.fine_iterations, f"fitting the pose {rank + 1}/{len(finalists)}",
                                mid_pts, mid_tree, hyps[i], cfg, scale_ref, init=params)
        fitted.append((cost, i, params))
    for _ in range(len(finalists), cfg.keep_hypotheses + 1):
        work.skip(mid_prob, True, cfg.fine_iterations)
    best = _pick_fit(fitted)
    _, hyp, (beta, rot, s, R, t) = best
    if cfg.polish_iterations > 0:
        (beta, rot, s, R, t), _ = work.fit(prob, True, cfg.polish_iterations, "polishing the fit",
                                           pts, tree_t, hyps[hyp], cfg, scale_ref, init=(beta, rot, s, R, t))
    work.done = work.total
    work.say("fit done")
    # Evaluate on the full template.
    v_shaped = model.shaped_vertices(beta)
    rest = model.rest_joints(vertices=v_shaped)
    g_rot, g_pos = forward_kinematics(rot, rest)
    verts = linear_blend_skinning(v_shaped, model.weights, skinning_transforms(g_rot, g_pos, rest))
    verts_a = s * verts @ R.T + t
    joints_a = s * g_pos @ R.T + t
    d1, _ = cKDTree(pts).query(verts_a, workers=-1)
    d2, _ = cKDTree(verts_a).query(pts, workers=-1)
    bl = float(body_length(joints_a))
    residual = float(np.sqrt(0.5 * (np.mean(d1 ** 2) + np.mean(d2 ** 2)))) / max(bl, 1e-12)
    # A non-quadruped (a ball, a box, a car, a biped) can often be matched closely by an absurdly deformed template,
    # so the residual alone does not reveal it; how implausible β̂ is does (shape_plausibility).
    presets = np.array([np.asarray(b) for b in model.presets.values()]) if model.presets else np.zeros((1, len(beta)))
    # Overall size trades off against the similarity's scale, so it is left out of the comparison.
    keep = np.array([n != "size" for n in model.shape_names]) if len(model.shape_names) == len(beta) \
        else np.ones(len(beta), bool)
    shape_distance = float(np.min(np.linalg.norm((presets - beta)[:, keep], axis=1)))
    shape_norm = float(np.linalg.norm(beta[keep]))
    plausibility = shape_plausibility(shape_norm, shape_distance)
    confidence = fit_confidence(residual, plausibility)
    warnings = []
    if residual > 0.06 or plausibility > MAX_PLAUSIBILITY:
        why = (f"fit residual {100 * residual:.1f} % of body length" if residual > 0.06
               else f"its fitted shape is {shape_norm:.1f} units from the mean animal and {shape_distance:.1f} from "
                    f"every known one")
        warnings.append(f"The mesh does not look like a quadruped ({why}); the rig may be unusable.")
    return FitResult(beta=beta, bind_rotmats=rot, scale=float(s), rotation=R, translation=t, joints=joints_a,
                     vertices=verts_a, residual=residual, confidence=confidence, shape_distance=shape_distance,
                     shape_norm=shape_norm,
                     hypothesis=int(hyp), warnings=warnings)
