"""The paper's Table 3 metrics for a per-frame estimate in the crop camera (after AiM / 4D-Fauna's definitions).

- **IoU**: silhouette IoU between the rasterised posed mesh (:mod:`.raster`) and the mask, mean over frames.
- **PCK@α**: fraction of the reference keypoints (visible ones) whose projection lies within α · the longer side of
  the mask's bounding box (the keypoints' box when there is no mask).
- **KT-PCK@α** (2D→3D→2D): the estimate's 3D keypoints and the reference 3D keypoints are both turned by 90° about
  the crop camera's vertical axis through the reference keypoints' centroid — a novel side view — and projected; PCK
  there with the reference's box in that view. It needs reference 3D keypoints, so it exists on the synthetic
  benchmark (real videos have none).
- **MPJVE**: mean error of the projected keypoints' frame-to-frame velocities against the reference's (pairs visible
  in both frames), in crop widths per frame.
- **MPJPE**: mean 3D error of the 35 root-relative joints against the ground truth, in % of body length (synthetic),
  split (:func:`pose_shape_mpjpe`) into **pose-only** (the estimate's rotations on the *true* shape) and
  **shape-only** (the true rotations on the estimate's shape).
- **Leg angular speed** (:func:`leg_speed`): how fast the 12 leg bones turn in the body's frame (root rotation
  removed), estimate over truth — ``speed`` is the ratio of mean angular speeds (white noise *raises* it, so a noisy
  per-frame estimate can exceed 1), ``gain`` the regression of the estimate's bone angular velocities on the true
  ones, Σ⟨ω̂, ω⟩ / Σ‖ω‖² (noise uncorrelated with the motion averages out; damped legs give < 1).
- **IoU worst 10 %**: mean silhouette IoU of the worst decile of frames (at least one frame).
"""
from __future__ import annotations

import numpy as np

from ..body.rotations import axis_angle_to_matrix
from ..body.skeleton import JOINT_INDEX
from .camera import project
from .raster import rasterize, silhouette_iou


def _box_side(mask: np.ndarray | None, pts: np.ndarray, vis: np.ndarray) -> float:
    if mask is not None and mask.any():
        ys, xs = np.nonzero(mask)
        return float(max(np.ptp(xs) + 1, np.ptp(ys) + 1))
    p = pts[vis] if vis.any() else pts
    return float(max(np.ptp(p[:, 0]), np.ptp(p[:, 1]), 1.0))


def pck(pred: np.ndarray, ref: np.ndarray, vis: np.ndarray, sides: np.ndarray, alpha: float) -> float:
    d = np.linalg.norm(pred - ref, axis=-1)
    ok = d < alpha * sides[:, None]
    return float(ok[vis].mean()) if vis.any() else float("nan")


def mpjve(pred: np.ndarray, ref: np.ndarray, vis: np.ndarray, width: float) -> float:
    if len(pred) < 2:
        return float("nan")
    both = vis[1:] & vis[:-1]
    err = np.linalg.norm(np.diff(pred, axis=0) - np.diff(ref, axis=0), axis=-1) / width
    return float(err[both].mean()) if both.any() else float("nan")


LEG_BONES = tuple((JOINT_INDEX[f"{s}{k}"], JOINT_INDEX[f"{s}{k + 1}" if k < 3 else s.replace("Leg", "Foot")])
                  for s in ("LLeg", "RLeg", "LLegBack", "RLegBack") for k in (1, 2, 3))


def _as_betas(betas: np.ndarray, T: int, S: int) -> np.ndarray:
    b = np.asarray(betas, np.float64)
    return np.broadcast_to(b, (T, S)) if b.ndim == 1 else b


def root_relative_joints(model, rotmats: np.ndarray, betas: np.ndarray) -> np.ndarray:
    """(T, 35, 3) joints less the root, for a shared (S,) or per-frame (T, S) shape."""
    from ..body.kinematics import forward_kinematics
    T = rotmats.shape[0]
    b = _as_betas(betas, T, model.num_shapes)
    if np.all(b == b[:1]):
        j = forward_kinematics(rotmats, model.rest_joints(b[0]))[1]
    else:
        j = np.stack([forward_kinematics(rotmats[t], model.rest_joints(b[t]))[1] for t in range(T)])
    return j - j[:, :1]


def pose_shape_mpjpe(model, rotmats: np.ndarray, betas: np.ndarray, truth_rotmats: np.ndarray,
                     truth_beta: np.ndarray) -> dict:
    """MPJPE (% of the true body length) of the estimate, of its poses on the true shape (``pose``) and of the true
    poses on its shape (``shape``)."""
    rest_t = model.rest_joints(truth_beta)
    bl = float(np.linalg.norm(rest_t[32] - rest_t[25]))
    jt = root_relative_joints(model, truth_rotmats, truth_beta)

    def err(R, b):
        return float(100 * np.linalg.norm(root_relative_joints(model, R, b) - jt, axis=-1).mean() / bl)
    return {"MPJPE%": err(rotmats, betas), "pose%": err(rotmats, truth_beta), "shape%": err(truth_rotmats, betas)}


def bone_angular_velocity(model, rotmats: np.ndarray, beta: np.ndarray, bones=LEG_BONES) -> np.ndarray:
    """(T − 1, B, 3) angular velocities (rad/frame, axis × angle) of the bones' directions in the root's frame."""
    from ..body.kinematics import forward_kinematics
    g_rot, g_pos = forward_kinematics(rotmats, model.rest_joints(beta))
    b = np.asarray(bones)
    d = np.einsum("tba,tkb->tka", g_rot[:, 0], g_pos[:, b[:, 1]] - g_pos[:, b[:, 0]])   # R_rootᵀ · bone
    d /= np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
    c = np.cross(d[:-1], d[1:])
    s = np.linalg.norm(c, axis=-1, keepdims=True)
    ang = np.arctan2(s, np.einsum("tkc,tkc->tk", d[:-1], d[1:])[..., None])
    return c / np.maximum(s, 1e-12) * ang


def leg_speed(model, rotmats: np.ndarray, beta: np.ndarray, truth_rotmats: np.ndarray, truth_beta: np.ndarray
              ) -> dict:
    """Leg bones' angular speed of the estimate relative to the truth: ``speed`` (ratio of means) and ``gain``
    (regression of the estimate's angular velocities on the true ones); ``true_deg_s``: the truth's mean speed in
    degrees per frame."""
    b = np.asarray(beta, np.float64)
    b = b if b.ndim == 1 else b.mean(0)
    w = bone_angular_velocity(model, rotmats, b)
    wt = bone_angular_velocity(model, truth_rotmats, truth_beta)
    nt = float(np.linalg.norm(wt, axis=-1).mean())
    return {"speed": float(np.linalg.norm(w, axis=-1).mean() / max(nt, 1e-12)),
            "gain": float(np.sum(w * wt) / max(float(np.sum(wt * wt)), 1e-24)), "true_deg_frame": float(np.degrees(nt))}


def worst_decile(values: np.ndarray) -> float:
    """Mean of the lowest 10 % of the values (at least one)."""
    v = np.sort(np.asarray(values, np.float64))
    return float(v[: max(1, int(np.ceil(0.1 * len(v))))].mean())


def evaluate(model, points, rotmats: np.ndarray, betas: np.ndarray, cam_t: np.ndarray, size: tuple[int, int],
             ref_2d: np.ndarray, ref_vis: np.ndarray, masks: np.ndarray | None = None,
             ref_3d: np.ndarray | None = None, truth_rotmats: np.ndarray | None = None,
             truth_beta: np.ndarray | None = None) -> dict:
    """Metrics of an estimate (rotmats (T, 35, 3, 3), betas (S,) shared or (T, S) per frame, cam_t (T, 3))."""
    T = rotmats.shape[0]
    betas = np.broadcast_to(np.asarray(betas, np.float64), (T, model.num_shapes)) if np.ndim(betas) == 1 \
        else np.asarray(betas, np.float64)
    shared = bool(np.all(betas == betas[:1]))
    if shared:
        kp3 = points.numpy(rotmats, betas[0], cam_t)
    else:
        kp3 = np.stack([points.numpy(rotmats[t:t + 1], betas[t], cam_t[t:t + 1])[0] for t in range(T)])
    kp2 = project(kp3, size)
    sides = np.array([_box_side(None if masks is None else masks[t], ref_2d[t], ref_vis[t]) for t in range(T)])
    out = {"PCK@0.1": pck(kp2, ref_2d, ref_vis, sides, 0.1), "PCK@0.05": pck(kp2, ref_2d, ref_vis, sides, 0.05),
           "MPJVE": mpjve(kp2, ref_2d, ref_vis, float(size[0]))}
    if masks is not None:
        ious = []
        for t in range(T):
            v, _ = model.pose(rotmats[t], betas[t])
            uv = project(v + cam_t[t], size)
            ious.append(silhouette_iou(rasterize(uv, model.faces, size), masks[t]))
        out["IoU"] = float(np.mean(ious))
        out["IoU_worst10"] = worst_decile(ious)
    if ref_3d is not None:
        rot = axis_angle_to_matrix(np.array([0.0, np.pi / 2, 0.0]))
        piv = ref_3d.mean(1, keepdims=True)
        nv_pred = project(np.einsum("ab,tkb->tka", rot, kp3 - piv) + piv, size)
        nv_ref = project(np.einsum("ab,tkb->tka", rot, ref_3d - piv) + piv, size)
        allv = np.ones(ref_vis.shape, bool)
        nsides = np.array([_box_side(None, nv_ref[t], allv[t]) for t in range(T)])
        out["KT-PCK@0.1"] = pck(nv_pred, nv_ref, allv, nsides, 0.1)
        out["KT-PCK@0.05"] = pck(nv_pred, nv_ref, allv, nsides, 0.05)
    if truth_rotmats is not None and truth_beta is not None:
        out.update(pose_shape_mpjpe(model, rotmats, betas, truth_rotmats, truth_beta))
        sp = leg_speed(model, rotmats, betas, truth_rotmats, truth_beta)
        out["leg_speed"], out["leg_gain"] = sp["speed"], sp["gain"]
    return out
