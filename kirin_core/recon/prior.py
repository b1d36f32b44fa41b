"""Kirin's sequence refinement (``RefineConfig(method="kirin")``): a posterior over poses that keeps fast legs.

The paper's objective (:mod:`.refine`) is a keypoint fit plus heavy first-order smoothness (λ = 100): on motion with
real gait timing it damps the legs to a small fraction of their angular speed and makes the pose *worse* than the
per-frame estimate (the leg depth follows the smoothing, not the animal). Kirin's objective treats each input as what
it is, in the units of its noise, summed over frames and divided by T:

    L = L_kp + L_init + L_acc + L_hinge + L_sil + L_shape

- **L_kp** keypoints: Σ_k w_tk ρ(‖k̂_tk − k_tk‖ / σ_px), ρ(r) = √(1 + r²) − 1 (Charbonnier: L2 near 0, L1 for outliers).
- **L_init** the per-frame estimate is an observation: R_t = R⁰_t · exp(δ_t), ½ Σ_j ‖δ_tj‖² / σ_init,j² with the
  estimator's per-joint error (:func:`joint_sigmas`). Without it, the depth of a limb (unseen by 2D keypoints) is set
  by whatever the smoothness prefers.
- **L_acc** temporal prior on *accelerations* of the local rotations, per joint: ½ Σ_j ‖R_{t+1} − 2R_t + R_{t−1}‖²_F /
  (2 σ_acc,j²). No velocity term: a trotting leg moves at constant speed through mid-stance, which velocity smoothing
  penalises and an acceleration prior does not. Legs get a wide σ_acc (they accelerate fast), the trunk a narrow one.
- **L_hinge** elbows, carpi, stifles, hocks and paws are hinge joints (flexion about the lateral axis, body-model x):
  ½ ‖R e_x − e_x‖² / σ_hinge². This is what fixes the legs' sideways depth, which no side-view keypoint sees.
- **L_sil** silhouette: surface samples (farthest-point vertices, the ear tips and tail tip always among them)
  projected into the mask's outside distance transform (pixels outside the mask cost their distance), and sampled mask
  pixels pulled to the nearest projected sample beyond a tolerance (the tail and ears are covered) — both Charbonnier
  in pixels, weighted by ``sil_weight``. It moves the ears and the tail, which the keypoints of AP-10K do not see.
  Its gradient on β is scaled by ``sil_shape`` = 0.3: at full strength it made the trot's joints' shape worse
  (shape-only MPJPE 0.53 → 0.88 % bl), without it a small animal's girth stays wrong (a cat's gallop: worst-decile
  IoU 0.69, 0.78 at 0.3, 0.77 at 1; the trot's unchanged at 0.83).
- **L_shape** the shared β near the mean of the per-frame β_t: ½ ‖β − β̄‖² / σ_β².
- **L_cam** (``refine_camera``) E_t is refined too: the estimate's E_t is an observation (σ 1 px across, 0.5 % in
  depth) and, given the crop boxes, the depth of the root in the *video* camera, (E_z + J_root,z) · side̅ / side_t,
  has an acceleration prior (σ 1 cm/frame²). The crop camera's own depth follows the tight box, which jitters with the legs, so the prior is
  not put on E_z itself (that made the side view worse). The paper keeps E_t fixed; its per-frame depth error is
  what limits side-view KT-PCK (0.77 on the trot scene with the *true* pose and the estimate's E_t).
- **Leg labels** (``leg_swaps``): at 40 % and 70 % of the steps, for every frame and leg pair (fore, hind), the
  detections are scored against the current fit as given and with left and right exchanged (:func:`swap_legs`);
  the lower wins by a margin — a side-on detector's typical confusion, which the silhouette cannot tell apart.

Optimised jointly (δ, β, ΔE) with Adam, ``steps`` full-batch steps at ``kirin_lr`` with cosine decay; float64 CPU.
"""
from __future__ import annotations

import time

import numpy as np

from ..body.skeleton import JOINT_NAMES
from ..errors import KirinError

HINGE_NAMES = tuple(f"{s}{k}" for s in ("LLeg", "RLeg", "LLegBack", "RLegBack") for k in (2, 3)) + (
    "LFoot", "RFoot", "LFootBack", "RFootBack")
HINGE = tuple(JOINT_NAMES.index(n) for n in HINGE_NAMES)


def joint_sigmas(sigma_leg_init: float = 0.15, sigma_leg_acc: float = 0.5, sigma_tail_acc: float = 0.3
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint (35,) σ_init (rad: a feed-forward estimator's per-frame error) and σ_acc (rad/frame²)."""
    s_init = np.full(len(JOINT_NAMES), 0.08)
    s_acc = np.full(len(JOINT_NAMES), 0.03)
    for j, n in enumerate(JOINT_NAMES):
        if n == "root":
            s_init[j], s_acc[j] = 0.04, 0.03
        elif "Leg" in n or "Foot" in n:
            s_init[j], s_acc[j] = sigma_leg_init, sigma_leg_acc
        elif n.startswith("Tail"):
            s_init[j], s_acc[j] = 0.15, sigma_tail_acc
        elif n.startswith("spine") or n == "pelvis0":
            s_init[j], s_acc[j] = 0.05, 0.02
        elif n in ("Neck", "Head"):
            s_init[j], s_acc[j] = 0.08, 0.04
    return s_init, s_acc


def surface_samples(model, n: int = 160) -> np.ndarray:
    """Vertex indices spread over the template (farthest-point sampling) plus the ear-tip and tail-tip vertices."""
    v = model.v_template
    extra = [np.asarray(model.keypoints[k], np.int64) for k in ("left_ear_tip", "right_ear_tip", "tail_tip")
             if k in model.keypoints]
    idx = [int(np.argmin(v[:, 1]))]
    d = np.linalg.norm(v - v[idx[0]], axis=1)
    for _ in range(n - 1):
        i = int(np.argmax(d))
        idx.append(i)
        d = np.minimum(d, np.linalg.norm(v - v[i], axis=1))
    return np.unique(np.concatenate([np.asarray(idx, np.int64)] + extra))


def mask_targets(masks: np.ndarray, n: int = 64, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Outside distance transforms (T, H, W) of the masks and (T, n, 2) pixel centres sampled on each mask (all
    frames the same count; a frame without a mask pixel gets weight 0 in the returned (T, n) weights)."""
    from scipy.ndimage import distance_transform_edt
    T = masks.shape[0]
    dt = np.stack([distance_transform_edt(~m) if m.any() else np.zeros(m.shape) for m in masks.astype(bool)])
    rng = np.random.default_rng(seed)
    pts = np.zeros((T, n, 2))
    wts = np.zeros((T, n))
    for t in range(T):
        ys, xs = np.nonzero(masks[t])
        if len(xs):
            k = rng.choice(len(xs), n, replace=len(xs) < n)
            pts[t] = np.stack([xs[k], ys[k]], 1) + 0.5
            wts[t] = 1.0
    return dt, pts, wts


def so3_exp(v):
    """(..., 3) rotation vectors → (..., 3, 3) (Rodrigues; series near 0)."""
    import torch
    th2 = (v * v).sum(-1)[..., None, None]
    small = th2 < 1e-8
    th2s = torch.where(small, torch.ones_like(th2), th2)
    th = torch.sqrt(th2s)
    a = torch.where(small, 1 - th2 / 6, torch.sin(th) / th)
    b = torch.where(small, 0.5 - th2 / 24, (1 - torch.cos(th)) / th2s)
    z = torch.zeros_like(v[..., 0])
    K = torch.stack([torch.stack([z, -v[..., 2], v[..., 1]], -1), torch.stack([v[..., 2], z, -v[..., 0]], -1),
                     torch.stack([-v[..., 1], v[..., 0], z], -1)], -2)
    return torch.eye(3, dtype=v.dtype) + a * K + b * (K @ K)


def _charb(r):
    import torch
    return torch.sqrt(1 + r * r) - 1


def swap_legs(pred, k2, w, pairs: dict, sigma_px: float, margin: float):
    """Label hypotheses for the legs: per frame and per leg pair (fore, hind), the detections as given or with left
    and right exchanged, scored by the weighted Charbonnier residual against the current fit ``pred``; the swap is
    taken where it is lower by ``margin``. Returns the (possibly) relabelled keypoints and weights and the (T, 2)
    swaps made."""
    import torch
    k2, w = k2.clone(), w.clone()
    made = torch.zeros(k2.shape[0], 2, dtype=torch.bool)
    for j, kind in enumerate(("fore", "hind")):
        pr = pairs.get(kind)
        if pr is None or len(pr) == 0:
            continue
        a, b = torch.as_tensor(pr[:, 0]), torch.as_tensor(pr[:, 1])
        idx, sw = torch.cat([a, b]), torch.cat([b, a])

        def cost(kk, ww):
            r = torch.linalg.vector_norm(pred[:, idx] - kk, dim=-1) / sigma_px
            return (ww * _charb(r)).sum(-1)
        better = cost(k2[:, sw], w[:, sw]) < cost(k2[:, idx], w[:, idx]) - margin
        t = torch.nonzero(better).flatten()
        if len(t):
            k2[t[:, None], idx[None]] = k2[t[:, None], sw[None]].clone()
            w[t[:, None], idx[None]] = w[t[:, None], sw[None]].clone()
            made[t, j] = True
    return k2, w, made


def refine_kirin(points, rotmats0: np.ndarray, betas: np.ndarray, cam_t: np.ndarray, keypoints: np.ndarray,
                 weights: np.ndarray, size: tuple[int, int], cfg, masks: np.ndarray | None = None, progress=None,
                 box_sides: np.ndarray | None = None):
    """Kirin's refinement (module docstring); same inputs and result type as :func:`.refine.refine`. ``box_sides``
    (T,): the crop boxes' sides in video pixels; with them the camera's acceleration prior applies to the root's
    depth in the video camera (the crop camera's depth follows the box size, which jitters with the legs).
    ``steps=0`` returns the initial estimate (mean shape)."""
    import torch
    from ..body import torch_ops as TO
    from .camera import project_torch
    from .refine import RefineResult
    T = rotmats0.shape[0]
    model = points.model
    if masks is not None and np.shape(masks) != (T, int(size[1]), int(size[0])):
        raise KirinError(f"The refinement got masks of shape {np.shape(masks)} for {T} frames of a "
                         f"{size[0]}×{size[1]} crop.")
    if box_sides is not None and np.shape(box_sides) != (T,):
        raise KirinError(f"The refinement got {np.size(box_sides)} crop box sides for {T} frames.")
    f64 = torch.float64
    t0 = time.perf_counter()
    s_init, s_acc = joint_sigmas(cfg.sigma_leg_init, cfg.sigma_leg_acc, cfg.sigma_tail_acc)
    R0 = torch.as_tensor(rotmats0, dtype=f64)
    delta = torch.nn.Parameter(torch.zeros(T, rotmats0.shape[1], 3, dtype=f64))
    b_mean = torch.as_tensor(np.asarray(betas, np.float64).mean(0), dtype=f64)
    beta = torch.nn.Parameter(b_mean.clone())
    E0 = torch.as_tensor(cam_t, dtype=f64)
    dE = torch.nn.Parameter(torch.zeros_like(E0))
    z0 = E0[:, 2:3].abs().clamp_min(1e-6)
    e_sig = torch.cat([z0 * cfg.cam_sigma_px / cfg.focal] * 2 + [z0 * cfg.cam_sigma_depth], 1)      # (T, 3) metres
    zs = None
    if box_sides is not None and np.all(np.asarray(box_sides) > 0):
        bs = np.asarray(box_sides, np.float64)
        zs = torch.as_tensor(bs.mean() / bs, dtype=f64)
    params = [delta, beta] + ([dE] if cfg.refine_camera else [])
    k2 = torch.as_tensor(keypoints, dtype=f64)
    w = torch.as_tensor(weights, dtype=f64)
    wi = torch.as_tensor(0.5 / s_init ** 2, dtype=f64)[None, :, None]
    wa = torch.as_tensor(0.25 / s_acc ** 2, dtype=f64)
    hinge = list(HINGE)
    use_sil = masks is not None and cfg.sil_weight > 0
    if use_sil:
        samp = surface_samples(model, cfg.sil_samples)
        dt, mpts, mw = mask_targets(np.asarray(masks), cfg.sil_mask_points)
        H, W = dt.shape[1:]
        dt_t = torch.as_tensor(dt, dtype=f64)[:, None]
        mpts_t, mw_t = torch.as_tensor(mpts, dtype=f64), torch.as_tensor(mw, dtype=f64)
        sv = torch.as_tensor(model.v_template[samp], dtype=f64)
        sd = torch.as_tensor(model.shapedirs[samp], dtype=f64)
        sw = torch.as_tensor(np.asarray(model.weights[samp], np.float64), dtype=f64)
        scale = torch.as_tensor([2.0 / W, 2.0 / H], dtype=f64)
    ex = torch.as_tensor([1.0, 0.0, 0.0], dtype=f64)
    opt = torch.optim.Adam(params, lr=cfg.kirin_lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, max(1, cfg.steps), eta_min=0.05 * cfg.kirin_lr)
    losses: list[float] = []
    terms: dict = {}
    pairs = None
    if cfg.leg_swaps:
        from .keypoints import leg_pairs
        pairs = leg_pairs(points.set)
    swap_steps = {int(f * cfg.steps) for f in (0.4, 0.7)} if pairs else set()
    swaps = torch.zeros(T, 2, dtype=torch.bool)
    report_every = max(1, cfg.steps // 10)
    for step in range(cfg.steps):
        opt.zero_grad(set_to_none=True)
        R = R0 @ so3_exp(delta)
        E = E0 + dE
        rest = points._tensors()["j_template"] + torch.einsum("jcs,s->jc", points._tensors()["j_dirs"], beta)
        g_rot, g_pos = TO.forward_kinematics(R, rest)
        tr = TO.skinning_transforms(g_rot, g_pos, rest)
        d = points._tensors()
        v = d["v_sub"] + torch.einsum("vcs,s->vc", d["dirs_sub"], beta)
        verts = TO.linear_blend_skinning(v, d["w_sub"], tr)
        bank = torch.cat([g_pos, torch.einsum("mv,...vc->...mc", d["kp_mean"], verts)], dim=-2)
        pred = project_torch(torch.einsum("kb,...bc->...kc", d["A"], bank) + E[:, None], size, cfg.focal)
        r = torch.linalg.vector_norm(pred - k2, dim=-1) / cfg.sigma_px
        l_kp = (w * _charb(r)).sum() / T
        l_init = (wi * delta * delta).sum() / T
        l_acc = (wa * ((R[2:] - 2 * R[1:-1] + R[:-2]) ** 2).sum((-1, -2))).sum() / T if T >= 3 else delta.new_zeros(())
        l_hinge = 0.5 * ((R[:, hinge, :, 0] - ex) ** 2).sum() / (cfg.sigma_hinge ** 2 * T)
        l_shape = 0.5 * ((beta - b_mean) ** 2).sum() / (cfg.sigma_beta ** 2 * T)
        loss = l_kp + l_init + l_acc + l_hinge + l_shape
        if cfg.refine_camera:
            l_cam = 0.5 * ((dE / e_sig) ** 2).sum() / T
            if T >= 3 and zs is not None:
                z = (E[:, 2] + rest[0, 2]) * zs                  # the root's depth (FK puts it at rest[0])
                l_cam = l_cam + 0.25 * ((z[2:] - 2 * z[1:-1] + z[:-2]) ** 2).sum() / (cfg.cam_sigma_acc ** 2 * T)
            loss = loss + l_cam
        if use_sil:
            b_sil = beta.detach() + float(cfg.sil_shape) * (beta - beta.detach())    # its gradient on β scaled
            vs = TO.linear_blend_skinning(sv + torch.einsum("vcs,s->vc", sd, b_sil), sw, tr)
            uv = project_torch(vs + E[:, None], size, cfg.focal)                     # (T, V, 2)
            grid = (uv * scale - 1)[:, None]                                         # (T, 1, V, 2)
            out = torch.nn.functional.grid_sample(dt_t, grid, align_corners=False, padding_mode="border")[:, 0, 0]
            with torch.no_grad():
                near = torch.cdist(mpts_t, uv).argmin(-1)                            # (T, P) nearest sample
            dmin = torch.linalg.vector_norm(mpts_t - torch.gather(uv, 1, near[..., None].expand(-1, -1, 2)), dim=-1)
            cover = torch.relu(dmin - cfg.sil_tolerance)
            l_sil = cfg.sil_weight * (_charb(out / cfg.sil_sigma).mean(-1).sum()
                                      + (mw_t * _charb(cover / cfg.sil_sigma)).mean(-1).sum()) / T
            loss = loss + l_sil
        if step in swap_steps:
            k2, w, made = swap_legs(pred.detach(), k2, w, pairs, cfg.sigma_px, cfg.swap_margin)
            swaps ^= made
        loss.backward()
        opt.step()
        sched.step()
        if (step + 1) % report_every == 0 or step + 1 == cfg.steps:
            losses.append(float(loss.detach()))
            if progress is not None:
                progress(len(losses), 10, losses[-1])
    with torch.no_grad():
        R = (R0 @ so3_exp(delta)).numpy().copy()
        b = beta.detach().numpy().copy()
        cam = (E0 + dE).numpy().copy()
        terms = {} if cfg.steps < 1 else {
            "kp": float(l_kp), "init": float(l_init), "acc": float(l_acc), "hinge": float(l_hinge),
            "shape": float(l_shape), "sil": float(l_sil) if use_sil else 0.0, "leg_swaps": int(swaps.sum())}
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(b))):
        raise KirinError("The refinement diverged (NaN rotations or shape); check the keypoints and cameras.")
    return RefineResult(rotmats=R, beta=b, loss=losses, loss_terms=terms, seconds=time.perf_counter() - t0,
                        iterations=cfg.steps, cam_t=cam if cfg.refine_camera else None,
                        swapped=swaps.numpy().copy())
