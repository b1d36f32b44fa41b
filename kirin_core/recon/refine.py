"""Sequence-level refinement of per-frame SMAL estimates (the paper's Sec. 3.1, "Objective" and "Optimization").

Unknowns: one sequence-shared shape β (initialised as the mean of the per-frame β_t) and per-frame 6D rotations
r_t ∈ R^{35×6} (initialised from θ_t); the cameras (K = diag(f, f, 1), f = 1000, and E_t) stay fixed. With
R_t = ρ(r_t) (Zhou's Gram–Schmidt map, :func:`kirin_core.body.torch_ops.sixd_to_matrix`):

    L = λ_proj L_proj + λ_smooth L_smooth
    L_proj   = Σ_t ‖(k̂_t − k_t) ⊙ w_t‖₁ / (Σ w_t + ε)
    L_smooth = Σ_{t≥2} d²(R_{t−1}, R_t) + α Σ_{t≥3} d²(R_{t−1}ᵀR_t, R_{t−2}ᵀR_{t−1})

with d² the squared SO(3) geodesic angle summed over the 35 joints, k̂_t the projected body keypoints
(:mod:`.keypoints`), w_t = confidence × visibility (the mask sampled at the detected keypoint; off-canvas points get
0), λ_proj = 1, λ_smooth = 100, α = 0.2, ε = 1e-6, Adam with lr 1e-3 for K = 20 epochs. The ⊙ w_t weight applies to
both pixel coordinates of a keypoint; Σ w_t counts each keypoint once. Sequences of 1 or 2 frames simply have no
first- (T = 1) or second-order (T ≤ 2) terms.

**What an epoch is.** The paper does not say; every unknown is per-sequence or per-frame, so one full-batch step
already "sees" every frame, and 20 single steps of lr 1e-3 could move a 6D entry by at most ~0.02 — no refinement at
all. Kirin's epoch is :data:`ITERS_PER_EPOCH` = 50 full-batch Adam steps (1,000 in all): Adam moves each parameter
by about lr per step, so 1,000 steps allow ~1 unit of change in a 6D entry or β coefficient, more than a feed-forward
estimator's typical error (0.1–0.3 rad), and the loss has flattened by then on the synthetic benchmark (the report
records the loss per epoch). ``iters_per_epoch`` is a parameter (the quick configs of the tests use fewer).

Everything is float64 torch on the CPU, batched over frames (FK is a 35-step loop over joints, each step a batched
matmul over all frames; only the keypoint vertices are skinned, not the whole mesh).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..body.kinematics import forward_kinematics as fk_np
from ..body.kinematics import skinning_transforms as st_np
from ..body.skeleton import NUM_JOINTS
from ..body.skinning import linear_blend_skinning as lbs_np
from ..errors import KirinError
from .camera import FOCAL
from .keypoints import mapping_matrix

LAMBDA_PROJ = 1.0
LAMBDA_SMOOTH = 100.0
ALPHA = 0.2
EPS = 1e-6
LR = 1e-3
EPOCHS = 20
ITERS_PER_EPOCH = 50


class BodyPoints:
    """The body points a keypoint set needs — joints by FK and model keypoints by LBS of their vertices only —
    mapped to the set's K keypoints; numpy (:meth:`numpy`) and torch (:meth:`torch`) evaluations agree."""

    def __init__(self, model, keypoint_set: str):
        self.model = model
        self.set = keypoint_set
        self.A = mapping_matrix(keypoint_set, model)                          # (K, 35 + M)
        kp_names = list(model.keypoints)
        idx = [np.asarray(model.keypoints[n], np.int64) for n in kp_names]
        self.sub = np.unique(np.concatenate(idx)) if idx else np.zeros(0, np.int64)
        pos = {v: i for i, v in enumerate(self.sub)}
        self.kp_mean = np.zeros((len(kp_names), len(self.sub)))               # (M, Vs) vertex means
        for k, ids in enumerate(idx):
            for v in ids:
                self.kp_mean[k, pos[int(v)]] += 1.0 / len(ids)
        self.v_sub = model.v_template[self.sub]
        self.dirs_sub = model.shapedirs[self.sub]
        self.w_sub = np.asarray(model.weights[self.sub], dtype=np.float64)
        self.j_template = model.J_regressor @ model.v_template                # (35, 3)
        self.j_dirs = np.einsum("jv,vcs->jcs", model.J_regressor, model.shapedirs)  # (35, 3, S)
        self.posedirs_sub = None if model.posedirs is None else model.posedirs[self.sub]
        self._t = None

    @property
    def num_keypoints(self) -> int:
        return int(self.A.shape[0])

    def rest_joints(self, beta: np.ndarray) -> np.ndarray:
        return self.j_template + np.einsum("jcs,s->jc", self.j_dirs, beta)

    def bank_numpy(self, rotmats: np.ndarray, beta: np.ndarray) -> np.ndarray:
        """(T, 35 + M, 3) joints and model keypoints (zero root translation)."""
        rest = self.rest_joints(beta)
        g_rot, g_pos = fk_np(rotmats, rest)
        v = self.v_sub + np.einsum("vcs,s->vc", self.dirs_sub, beta)
        tr = st_np(g_rot, g_pos, rest)
        if self.posedirs_sub is not None:
            feat = (rotmats[..., 1:, :, :] - np.eye(3)).reshape(rotmats.shape[:-3] + (-1,))
            vb = v + np.einsum("vcp,...p->...vc", self.posedirs_sub, feat)
            verts = np.stack([lbs_np(vb[i], self.w_sub, tr[i]) for i in range(len(tr))])
        else:
            verts = lbs_np(v, self.w_sub, tr)
        return np.concatenate([g_pos, np.einsum("mv,...vc->...mc", self.kp_mean, verts)], axis=-2)

    def numpy(self, rotmats: np.ndarray, beta: np.ndarray, cam_t: np.ndarray | None = None) -> np.ndarray:
        """(T, K, 3) keypoints in the camera frame (plus E_t when given)."""
        pts = np.einsum("kb,...bc->...kc", self.A, self.bank_numpy(rotmats, beta))
        return pts if cam_t is None else pts + np.asarray(cam_t)[..., None, :]

    def _tensors(self):
        import torch
        if self._t is None:
            f = lambda a: torch.as_tensor(np.asarray(a, dtype=np.float64))   # noqa: E731
            self._t = dict(A=f(self.A), kp_mean=f(self.kp_mean), v_sub=f(self.v_sub), dirs_sub=f(self.dirs_sub),
                           w_sub=f(self.w_sub), j_template=f(self.j_template), j_dirs=f(self.j_dirs),
                           posedirs_sub=None if self.posedirs_sub is None else f(self.posedirs_sub))
        return self._t

    def torch(self, rotmats, beta, cam_t=None):
        """torch twin of :meth:`numpy` (differentiable in ``rotmats`` and ``beta``)."""
        import torch
        from ..body import torch_ops as T
        d = self._tensors()
        rest = d["j_template"] + torch.einsum("jcs,s->jc", d["j_dirs"], beta)
        g_rot, g_pos = T.forward_kinematics(rotmats, rest)
        v = d["v_sub"] + torch.einsum("vcs,s->vc", d["dirs_sub"], beta)
        if d["posedirs_sub"] is not None:
            feat = (rotmats[..., 1:, :, :] - torch.eye(3, dtype=rotmats.dtype)).reshape(rotmats.shape[:-3] + (-1,))
            v = v + torch.einsum("vcp,...p->...vc", d["posedirs_sub"], feat)
        verts = T.linear_blend_skinning(v, d["w_sub"], T.skinning_transforms(g_rot, g_pos, rest))
        bank = torch.cat([g_pos, torch.einsum("mv,...vc->...mc", d["kp_mean"], verts)], dim=-2)
        pts = torch.einsum("kb,...bc->...kc", d["A"], bank)
        return pts if cam_t is None else pts + cam_t[..., None, :]


@dataclass
class RefineConfig:
    lambda_proj: float = LAMBDA_PROJ
    lambda_smooth: float = LAMBDA_SMOOTH
    alpha: float = ALPHA
    eps: float = EPS
    lr: float = LR
    epochs: int = EPOCHS
    iters_per_epoch: int = ITERS_PER_EPOCH
    focal: float = FOCAL
    threads: int = 1                 # torch intra-op threads (1: fastest for these small ops, even on 2 cores)
    method: str = "paper"            # "paper" (this module) or "kirin" (:mod:`.prior`: the fields below)
    steps: int = 100
    kirin_lr: float = 0.05
    sigma_px: float = 2.0
    sigma_leg_init: float = 0.15
    sigma_leg_acc: float = 0.5
    sigma_tail_acc: float = 0.3
    sigma_hinge: float = 0.05
    sigma_beta: float = 0.3
    sil_weight: float = 5.0
    sil_shape: float = 0.3           # kirin: how much the silhouette term's gradient moves the shape (0: pose only)
    sil_samples: int = 160
    sil_mask_points: int = 64
    sil_tolerance: float = 3.0
    sil_sigma: float = 2.0
    refine_camera: bool = True       # kirin: E_t refined too (per-frame observation + acceleration prior)
    cam_sigma_px: float = 1.0
    cam_sigma_depth: float = 0.005
    cam_sigma_acc: float = 0.01      # m / frame²
    leg_swaps: bool = True           # kirin: left/right label hypotheses per leg pair and frame (prior.swap_legs)
    swap_margin: float = 1.0


@dataclass
class RefineResult:
    rotmats: np.ndarray              # (T, 35, 3, 3) refined local rotations (root in the crop-camera frame)
    beta: np.ndarray                 # (S,) shared shape
    loss: list[float] = field(default_factory=list)        # total loss after each epoch
    loss_terms: dict = field(default_factory=dict)          # final proj / smooth
    seconds: float = 0.0
    iterations: int = 0
    cam_t: np.ndarray | None = None  # (T, 3) refined E_t (kirin with refine_camera), else the input's
    swapped: np.ndarray | None = None  # (T, 2) kirin: frames whose fore / hind leg labels were exchanged


def smoothness_torch(R, alpha: float = ALPHA, eps: float = 1e-12):
    """L_smooth for (T, J, 3, 3) rotations: first- plus α·second-order squared geodesic, summed over joints/frames."""
    import torch
    from ..body.torch_ops import geodesic_angle
    zero = R.new_zeros(())
    if R.shape[0] < 2:
        return zero
    first = (geodesic_angle(R[:-1], R[1:], eps) ** 2).sum()
    if R.shape[0] < 3:
        return first
    d1 = R[:-1].transpose(-1, -2) @ R[1:]            # R_{t-1}ᵀ R_t, t = 2..T
    second = (geodesic_angle(d1[1:], d1[:-1], eps) ** 2).sum()
    return first + alpha * second + torch.zeros((), dtype=R.dtype)


def projection_torch(pred_2d, kp_2d, weights, eps: float = EPS):
    """L_proj: Σ_t ‖(k̂_t − k_t) ⊙ w_t‖₁ / (Σ w_t + ε) for (T, K, 2) predictions/targets and (T, K) weights."""
    num = ((pred_2d - kp_2d).abs() * weights[..., None]).sum(dim=(-1, -2))
    return (num / (weights.sum(-1) + eps)).sum()


def refine(points: BodyPoints, rotmats0: np.ndarray, betas: np.ndarray, cam_t: np.ndarray, keypoints: np.ndarray,
           weights: np.ndarray, size: tuple[int, int], config: RefineConfig | None = None,
           progress=None, masks: np.ndarray | None = None, box_sides: np.ndarray | None = None) -> RefineResult:
    """Run the refinement. rotmats0 (T, 35, 3, 3), betas (T, S) per-frame initial shapes, cam_t (T, 3), keypoints
    (T, K, 2) crop pixels, weights (T, K) confidence × visibility, size = crop (width, height); masks (T, H, W) are
    used by ``method="kirin"`` only (its silhouette term), as the crop boxes' sides ``box_sides`` (T,)."""
    import torch
    from ..body.torch_ops import matrix_to_6d, sixd_to_matrix
    from .camera import project_torch
    cfg = config or RefineConfig()
    T = rotmats0.shape[0]
    if keypoints.shape[:2] != (T, points.num_keypoints) or weights.shape != keypoints.shape[:2]:
        raise KirinError(f"The refinement got keypoints of shape {keypoints.shape} and weights {weights.shape} for "
                         f"{T} frames of {points.num_keypoints} keypoints.")
    if cfg.method not in ("paper", "kirin"):
        raise KirinError(f"Unknown refinement method {cfg.method!r}; use 'kirin' or 'paper'.")
    old_threads = torch.get_num_threads()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    t0 = time.perf_counter()
    try:
        if cfg.method == "kirin":
            from .prior import refine_kirin
            return refine_kirin(points, rotmats0, betas, cam_t, keypoints, weights, size, cfg, masks, progress,
                                box_sides)
        f64 = torch.float64
        r6 = torch.nn.Parameter(matrix_to_6d(torch.as_tensor(rotmats0, dtype=f64)).clone())
        beta = torch.nn.Parameter(torch.as_tensor(np.asarray(betas, np.float64).mean(0), dtype=f64).clone())
        E = torch.as_tensor(cam_t, dtype=f64)
        k2 = torch.as_tensor(keypoints, dtype=f64)
        w = torch.as_tensor(weights, dtype=f64)
        opt = torch.optim.Adam([r6, beta], lr=cfg.lr)
        losses: list[float] = []
        terms = {}
        n_iter = 0
        for epoch in range(cfg.epochs):
            for _ in range(cfg.iters_per_epoch):
                opt.zero_grad(set_to_none=True)
                R = sixd_to_matrix(r6)
                pred = project_torch(points.torch(R, beta, E), size, cfg.focal)
                lp = projection_torch(pred, k2, w, cfg.eps)
                ls = smoothness_torch(R, cfg.alpha)
                loss = cfg.lambda_proj * lp + cfg.lambda_smooth * ls
                loss.backward()
                opt.step()
                n_iter += 1
            losses.append(float(loss.detach()))
            terms = {"proj": float(lp.detach()), "smooth": float(ls.detach())}
            if progress is not None:
                progress(epoch + 1, cfg.epochs, losses[-1])
        with torch.no_grad():
            R = sixd_to_matrix(r6).numpy().copy()
            b = beta.detach().numpy().copy()
    finally:
        torch.set_num_threads(old_threads)
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(b))):
        raise KirinError("The refinement diverged (NaN rotations or shape); check the keypoints and cameras.")
    return RefineResult(rotmats=R, beta=b, loss=losses, loss_terms=terms, seconds=time.perf_counter() - t0,
                        iterations=n_iter)
