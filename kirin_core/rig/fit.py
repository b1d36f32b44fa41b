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
:func:`refit_by_parts` polishes a finished fit with each body part matched only to the same part of the asset (the
skin transfer's limb labels), for legs that touch.

Modules: the solver (the template side of the problem, the Jacobian, one Levenberg–Marquardt fit) is
:mod:`kirin_core.rig.fit_solver`; the orientation hypotheses and the base-plate finder are
:mod:`kirin_core.rig.fit_hypotheses`; this module schedules them (:func:`fit_template`) and judges the result.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ..body.kinematics import forward_kinematics, skinning_transforms
from ..body.model import BodyModel, body_length
from ..body.rotations import geodesic_angle
from ..body.skeleton import NUM_JOINTS
from ..body.skinning import linear_blend_skinning
from .fit_hypotheses import (SAGITTAL_GAIN, SAGITTAL_STEP_DEG, SUPPORT_BAND, SUPPORT_BIN,  # noqa: F401 (re-exported)
                             SUPPORT_DENSITY, SUPPORT_SPREAD, axis_rotations, orientation_hypotheses,
                             sagittal_hypotheses, support_points)
from .fit_solver import _chamfer, _fit_one, _moment_similarity, _Problem, point_tree  # noqa: F401 (re-export)


NORMAL_STAGES = ("polish", "pose", "all")     # FitConfig.normal_stages: where the fit matches by normal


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
    # correspondences by position and normal (w × scale_ref; 0: nearest points only) when the caller gives the
    # surface normals (:meth:`kirin_core.rig.fit_solver._Problem.match_normals`), in the stages ``normal_stages`` says.
    # Held out from the template (7 species), the polish alone at 0.2: joint error mean 4.05 → 3.75 %, worst (wolf)
    # 6.97 → 4.75 %; the pose-free fits too, at 0.1: 3.67 / 5.33 %, but there a biped fitted as a plausible animal
    # standing on end and 4 of the suite's 7 bipeds passed (MODEL_CARD, "Matching by normal").
    w_normal: float = 0.2
    normal_stages: str = "polish"    # "polish": the winner's last fit; "pose": the pose fits too; "all": the scan too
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


def _rank_orientations(prob: _Problem, x0: np.ndarray, rest_rot: np.ndarray, hyps: np.ndarray, target: np.ndarray,
                       tree_t: cKDTree) -> np.ndarray:
    """One Chamfer evaluation (mean squared distance both ways) of the moment-matched rest template per orientation,
    all orientations at once: the template's spread is the same whatever the rotation, so every hypothesis has the
    same scale; template → target is one query of all rotated templates, target → template one query of the target
    mapped into each hypothesis' template frame against a single tree (distances × scale)."""
    x, *_ = prob.pose(np.zeros(prob.S), rest_rot)
    xr = np.einsum("hab,vb->hva", hyps, x)                                          # (H, v, 3)
    spread = ((target - target.mean(0)) ** 2).sum(1).mean()
    scale = np.sqrt(spread / ((xr - xr.mean(1, keepdims=True)) ** 2).sum(2).mean(1))  # (H,)
    t = target.mean(0)[None] - scale[:, None] * xr.mean(1)                          # (H, 3)
    posed = scale[:, None, None] * np.einsum("hab,vb->hva", hyps, x0) + t[:, None]
    d_tx, _ = tree_t.query(posed.reshape(-1, 3), workers=1)
    back = np.einsum("hnb,hba->hna", target[None] - t[:, None], hyps) / scale[:, None, None]   # Rᵀ(p − t)/s
    d_xt, _ = point_tree(x0, once=True).query(back.reshape(-1, 3), workers=1)
    d_xt = d_xt.reshape(len(hyps), -1) * scale[:, None]
    return (d_tx.reshape(len(hyps), -1) ** 2).mean(1) + (d_xt ** 2).mean(1)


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


def _fit_result(model: BodyModel, pts: np.ndarray, beta, rot, s, R, t, hyp: int) -> FitResult:
    """The fitted template evaluated on its full mesh, with its residual against ``pts``, its shape's plausibility,
    its confidence and warnings."""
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


def fit_template(model: BodyModel, points: np.ndarray, cfg: FitConfig | None = None,
                 hypotheses: np.ndarray | None = None, progress=None, up_hint: np.ndarray | None = None,
                 normals: np.ndarray | None = None) -> FitResult:
    """Fit ``model`` to asset surface ``points`` (N, 3). ``progress(fraction, message)`` is called as work advances;
    ``up_hint`` (the normal of a base the animal stands on) keeps only the orientations within 45° of upright;
    ``normals`` (N, 3), the surface's normal at each point (either sign), make the fits ``cfg.normal_stages`` names
    match by position and normal (``cfg.w_normal``)."""
    cfg = cfg or FitConfig()
    if cfg.normal_stages not in NORMAL_STAGES:
        raise ValueError(f"FitConfig.normal_stages must be one of {', '.join(NORMAL_STAGES)}")
    rng = np.random.default_rng(cfg.seed)
    pts = np.asarray(points, dtype=np.float64)
    nrm = None if normals is None or cfg.w_normal <= 0 else np.asarray(normals, dtype=np.float64)
    if nrm is not None and nrm.shape != pts.shape:
        raise ValueError("fit_template needs one normal per point")
    if len(pts) > cfg.n_samples:
        pick = rng.choice(len(pts), cfg.n_samples, replace=False)
        pts = pts[pick]
        nrm = None if nrm is None else nrm[pick]
    tree_t = point_tree(pts, once=True)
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
    scan_pick = rng.choice(len(pts), min(len(pts), cfg.scan_samples), replace=False)
    scan_pts = pts[scan_pick]
    scan_tree = point_tree(scan_pts, once=True)
    if nrm is not None and cfg.normal_stages == "all":
        scan_prob.match_normals(scan_pts, nrm[scan_pick], cfg.w_normal * scale_ref)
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
    work.say(f"ranking orientations ({len(hyps)} at once)")
    rank_cost = _rank_orientations(scan_prob, x0, rest_rot, hyps, scan_pts, scan_tree)
    work.done += rank_unit * len(hyps)
    order = [i for _, i in sorted(zip(rank_cost.tolist(), range(len(hyps))))[:n_order]]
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
    mid_pick = rng.choice(len(pts), min(len(pts), cfg.mid_samples), replace=False)
    mid_pts = pts[mid_pick]
    mid_tree = point_tree(mid_pts, once=True)
    if nrm is not None:
        if cfg.normal_stages != "polish":
            mid_prob.match_normals(mid_pts, nrm[mid_pick], cfg.w_normal * scale_ref)
        prob.match_normals(pts, nrm, cfg.w_normal * scale_ref)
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
    return _fit_result(model, pts, beta, rot, s, R, t, hyp)


def refit_by_parts(model: BodyModel, fit: FitResult, points: np.ndarray, point_regions: np.ndarray,
                   template_regions: np.ndarray, samples: np.ndarray, cfg: FitConfig | None = None,
                   iterations: int = 15) -> FitResult:
    """The fit polished once more with each body part matched to the same part of the asset: ``points`` (N, 3)
    labelled by ``point_regions`` (the skin transfer's limb labels), the template's vertices by
    ``template_regions`` (V,); the residual and confidence measured against the fit's surface ``samples`` as
    before. Why: Chamfer distance cannot tell two legs that touch apart, and on the rig suite's
    lying animals the fitted lower legs crossed the mesh's (the left hock in the right leg); the skin labels, which
    follow the surface, can."""
    cfg = cfg or FitConfig()
    pts = np.asarray(points, dtype=np.float64)
    prob = _Problem(model, cfg)
    prob.parts = (np.asarray(template_regions)[prob.idx], np.asarray(point_regions))
    scale_ref = float(np.sqrt(((pts - pts.mean(0)) ** 2).sum(1).mean())) * 2.0
    (beta, rot, s, R, t), _ = _fit_one(prob, pts, None, fit.rotation, cfg, scale_ref, iterations, True,
                                       init=(fit.beta, fit.bind_rotmats, fit.scale, fit.rotation, fit.translation))
    out = _fit_result(model, np.asarray(samples, dtype=np.float64), beta, rot, s, R, t, fit.hypothesis)
    out.warnings[:0] = [w for w in fit.warnings if w not in out.warnings]
    return out
