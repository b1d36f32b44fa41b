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
- **MPJPE**: mean 3D error of the 35 root-relative joints against the ground truth, in % of body length (synthetic).
"""
from __future__ import annotations

import numpy as np

from ..body.rotations import axis_angle_to_matrix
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
        from ..body.kinematics import forward_kinematics
        rest_t = model.rest_joints(truth_beta)
        _, jt = forward_kinematics(truth_rotmats, rest_t)
        je = np.stack([forward_kinematics(rotmats[t], model.rest_joints(betas[t]))[1] for t in range(T)]) \
            if not shared else forward_kinematics(rotmats, model.rest_joints(betas[0]))[1]
        bl = float(np.linalg.norm(rest_t[32] - rest_t[25]))
        err = np.linalg.norm((je - je[:, :1]) - (jt - jt[:, :1]), axis=-1)
        out["MPJPE%"] = float(100 * err.mean() / bl)
    return out
