"""Global translation from tracked 3D points (the paper's Sec. 3.1 "Global Translation" and supplementary).

Input: tracks ``points (N, T, 3)`` with ``visibility (N, T)`` from any 3D point tracker (SpatialTrackerV2's
convention: world = the first frame's camera frame, OpenCV axes, arbitrary scale), optionally each track's pixel
position ``points_2d (N, T, 2)`` in the original frame (else frame 0 is projected with the focal lengths and
principal point), the crop boxes and the crop masks.

1. **Body points**: tracks visible at frame 0 whose frame-0 pixel falls inside the animal mask (sampled through the
   crop box in the crop mask, eroded by one pixel so boundary points that may lie on the background are not taken).
   The paper queries the tracker on a 10×10 grid of the first frame; :func:`grid_queries` gives that grid.
2. **Ground points** (drift correction): tracks visible at frame 0 and outside the (dilated) mask are taken as the
   static background; the median of their displacement since frame 0 is the tracker's residual drift, removed from
   every point. With fewer than 3 such points nothing is removed (recorded in the info).
3. Trackers also predict the positions of occluded points, so a body track's positions are used whatever its
   visibility after frame 0 (the paper averages all tracked points); only missing (NaN) samples are gap-filled
   (linear, held at the ends), so the set of averaged points never changes. ``T_tracker(t)`` = their mean; a
   Gaussian temporal smoothing (σ = ``smooth_seconds``) follows.
4. **Scale** (supplementary): ``s = s_smal / (½ (c/f_x + c/f_y) · mean_i d_i)`` at frame 0, with ``c`` the crop box
   size (pixels of the original frame), ``f_x, f_y`` the focal lengths and ``d_i`` the depth (z) of body point i, and
   ``s_smal`` the head-to-tail length of the fitted skeleton (:func:`head_to_tail`: jaw tip to tail tip). ``T_smal = s · T_tracker``.

Fallback: when no track is visible inside the mask at frame 0 (or no tracks are given) the translation is zero (an
in-place clip) and ``info["fallback"]`` says why — the caller reports it; nothing turns into NaN.
"""
from __future__ import annotations

import numpy as np

from ..body.skeleton import JOINT_INDEX
from ..errors import KirinError


def head_to_tail(rest_joints: np.ndarray) -> float:
    """s_smal: the fitted rest skeleton's head-to-tail distance, jaw tip (Mouth) to tail tip (Tail7).

    The crop box spans the whole animal, tail included, so the tail tip (not the tail base of Kirin's
    :func:`body_length`) is the matching end: on the synthetic benchmark the tight crop's metric size is within ~4 %
    of Mouth–Tail7 and 16 % above Mouth–Tail1."""
    return float(np.linalg.norm(rest_joints[JOINT_INDEX["Mouth"]] - rest_joints[JOINT_INDEX["Tail7"]]))


def scale_factor(s_smal: float, crop_size: float, fx: float, fy: float, depths: np.ndarray) -> float:
    """The supplementary's ``s = s_smal / (½(c/f_x + c/f_y) · mean depth)``."""
    depths = np.asarray(depths, dtype=np.float64)
    if depths.size == 0 or not np.all(np.isfinite(depths)) or np.mean(depths) <= 0:
        raise KirinError("The translation scale needs tracked points with positive depth in the first frame.")
    if crop_size <= 0 or fx <= 0 or fy <= 0:
        raise KirinError(f"The translation scale needs a positive crop size and focal lengths (got c={crop_size}, "
                         f"f=({fx}, {fy})).")
    return float(s_smal / (0.5 * (crop_size / fx + crop_size / fy) * float(np.mean(depths))))


def grid_queries(width: int, height: int, n: int = 10) -> np.ndarray:
    """(n·n, 2) pixel centres of a uniform n × n grid over a frame (the paper's 10 × 10 tracker queries)."""
    xs = (np.arange(n) + 0.5) * width / n
    ys = (np.arange(n) + 0.5) * height / n
    gx, gy = np.meshgrid(xs, ys)
    return np.stack([gx.ravel(), gy.ravel()], -1)


def gaussian_smooth(x: np.ndarray, sigma_frames: float) -> np.ndarray:
    """Gaussian smoothing along axis 0 with edge padding (identity for σ ≤ 0 or a single frame)."""
    if sigma_frames <= 0 or len(x) < 2:
        return np.array(x, dtype=np.float64)
    r = int(np.ceil(3 * sigma_frames))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma_frames) ** 2)
    k /= k.sum()
    pad = np.pad(np.asarray(x, np.float64), [(r, r)] + [(0, 0)] * (x.ndim - 1), mode="edge")
    out = np.zeros_like(np.asarray(x, np.float64))
    for i, kk in enumerate(k):
        out += kk * pad[i:i + len(x)]
    return out


def _sample(mask: np.ndarray, uv: np.ndarray) -> np.ndarray:
    H, W = mask.shape
    x, y = np.floor(uv[:, 0]).astype(np.int64), np.floor(uv[:, 1]).astype(np.int64)
    inside = (x >= 0) & (x < W) & (y >= 0) & (y < H) & np.all(np.isfinite(uv), axis=1)
    out = np.zeros(len(uv), dtype=bool)
    out[inside] = mask[y[inside], x[inside]]
    return out


def _morph(mask: np.ndarray, grow: bool) -> np.ndarray:
    m = np.pad(mask, 1, constant_values=False)
    stack = [m[1 + dy:m.shape[0] - 1 + dy, 1 + dx:m.shape[1] - 1 + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)]
    return np.any(stack, axis=0) if grow else np.all(stack, axis=0)


def to_crop(uv: np.ndarray, box: np.ndarray, crop_size: tuple[int, int]) -> np.ndarray:
    """Original-frame pixels → crop pixels for a crop box (x0, y0, w, h) resized to ``crop_size`` (W, H)."""
    return np.stack([(uv[:, 0] - box[0]) * crop_size[0] / box[2], (uv[:, 1] - box[1]) * crop_size[1] / box[3]], -1)


def _fill(track: np.ndarray, vis: np.ndarray) -> np.ndarray:
    idx = np.flatnonzero(vis)
    t = np.arange(len(track))
    return np.stack([np.interp(t, idx, track[idx, c]) for c in range(3)], -1)


def tracker_translation(points: np.ndarray, visibility: np.ndarray, mask0: np.ndarray | None, box0: np.ndarray,
                        focal: tuple[float, float], principal: tuple[float, float], fps: float,
                        points_2d: np.ndarray | None = None, smooth_seconds: float = 0.1
                        ) -> tuple[np.ndarray | None, dict]:
    """T_tracker (T, 3) (tracker units, drift-corrected, smoothed) and info (body/ground point ids, depths, drift)."""
    N, T = points.shape[:2]
    info: dict = {"tracks": int(N)}
    if N == 0:
        info["fallback"] = "no tracked points were given, so the clip has no global translation"
        return None, info
    if points_2d is not None:
        uv0 = points_2d[:, 0]
    else:
        p = points[:, 0]
        z = np.where(p[:, 2] > 1e-9, p[:, 2], np.nan)
        uv0 = np.stack([focal[0] * p[:, 0] / z + principal[0], focal[1] * p[:, 1] / z + principal[1]], -1)
    vis0 = visibility[:, 0] & np.all(np.isfinite(points[:, 0]), axis=1)
    if not vis0.any():
        info["fallback"] = "no tracked point is visible in the first frame, so the clip has no global translation"
        return None, info
    if mask0 is not None:
        crop_uv = to_crop(uv0, box0, (mask0.shape[1], mask0.shape[0]))
        inside = _sample(_morph(mask0, grow=False), crop_uv)
        outside = ~_sample(_morph(_morph(mask0, grow=True), grow=True), crop_uv)
    else:
        raise KirinError("Selecting the tracked points on the animal needs the first frame's mask.")
    body = np.flatnonzero(vis0 & inside)
    ground = np.flatnonzero(vis0 & outside & (visibility.sum(1) >= 2))
    info.update(body_points=body.tolist(), ground_points=int(ground.size))
    if body.size == 0:
        info["fallback"] = ("no tracked point visible in the first frame lies inside the animal mask, so the clip "
                            "has no global translation")
        return None, info
    pts = np.where(visibility[..., None], points, np.nan)
    drift = np.zeros((T, 3))
    if ground.size >= 3:
        disp = pts[ground] - pts[ground, :1]
        with np.errstate(all="ignore"):
            med = np.nanmedian(disp, axis=0)
        ok = np.all(np.isfinite(med), axis=1)
        if ok.any():
            idx = np.flatnonzero(ok)
            drift = np.stack([np.interp(np.arange(T), idx, med[idx, c]) for c in range(3)], -1)
        info["drift_corrected"] = True
    else:
        info["drift_corrected"] = False
    filled = np.stack([_fill(points[i], np.all(np.isfinite(points[i]), axis=1)) for i in body])
    filled = filled - drift[None]
    t_tracker = gaussian_smooth(filled.mean(0), smooth_seconds * fps)
    info["depths0"] = points[body, 0, 2].tolist()
    info["drift_end"] = drift[-1].tolist()
    return t_tracker, info
