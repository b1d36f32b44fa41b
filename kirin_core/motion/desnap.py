"""Snaps out of generated motion: where a joint jerks far beyond anything in our data, the pose is eased over the
frames around it instead (numpy + scipy).

Why: the denoiser makes some of its looks and rears as snaps. On the held-out prompts, the draws that passed "looks
around" swung the head in 2–3 frames (the mouth at 4× our data's 99th-percentile joint acceleration, the synthesised
look-around at 0.03×), and the rears pitched the front end up in one frame (2–6×); best of N's jerk guard then passed
over the very draws that did what was asked (looks 72 → 33 %, rears 42 → 21 %). The pose the snap goes to is the
network's and is kept; only the way there is slowed: the body's blocks (joint rotations, the root's pitch and roll
included, root-relative joint positions and velocities) are low-passed over the snap's frames, widening the filter
until the peak there is within our data's own 99th percentile. The root's ground motion, height and the foot
contacts are left as drawn, and so are frames held by inpainting (a take's kept frames, a sequence's join).
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from ..body.model import template_rest_joints
from .features import FEATURE_DIM, SLICES
from .generated import rest_from_features
from .jerk import draw_accel

# A frame whose peak joint acceleration is over this × the data's 99th percentile is a snap (shakes and jumps in our
# data peak at 1.0–1.7×, gallops 0.6–1.2×: the best-of-N guard's level, kirin_core.diffusion.rerank.JERK_LIMIT) ...
SNAP_LIMIT = 1.5
# ... and is eased until the frames around it are within the data's own 99th percentile, ...
SNAP_TARGET = 1.0
# ... by a Gaussian low-pass of these widths (frames at 20 fps), the narrowest that gets there.
SNAP_SIGMAS = (1.0, 1.5, 2.0, 3.0, 4.0)
# The blocks eased: the body's pose, not the root's path over the ground.
BODY_BLOCKS = ("rotations_6d", "joint_positions", "joint_velocities")
BODY_COLUMNS = np.concatenate([np.arange(SLICES[b].start, SLICES[b].stop) for b in BODY_BLOCKS])


def snap_frames(accel: np.ndarray, frames: int, limit: float = SNAP_LIMIT) -> np.ndarray:
    """(frames,) bool: the frames a snap moves — every frame of the second differences (``accel``, (frames − 2,)
    in units of the data's 99th percentile) over ``limit``."""
    hot = np.flatnonzero(np.asarray(accel) > limit)
    out = np.zeros(int(frames), bool)
    for d in (0, 1, 2):                     # accel[i] is frames i, i + 1, i + 2's second difference
        out[np.minimum(hot + d, frames - 1)] = True
    return out


def _window(snap: np.ndarray, reach: int) -> np.ndarray:
    """(T,) weights: 1 on the snap frames and ``reach`` frames either side, easing to 0 over ``reach`` more."""
    t = len(snap)
    dist = np.full(t, np.inf)
    at = np.flatnonzero(snap)
    if at.size:
        dist = np.abs(np.arange(t)[:, None] - at[None, :]).min(axis=1).astype(np.float64)
    w = np.clip(2.0 - dist / max(reach, 1), 0.0, 1.0)           # 1 within reach, a linear ease over the next reach
    return 0.5 - 0.5 * np.cos(np.pi * w)


def ease_snaps(features: np.ndarray, rest_joints: np.ndarray,
               held: np.ndarray | None = None) -> tuple[np.ndarray, bool, float]:
    """One (T, D) denormalised draw with its snaps eased, whether any were, and the returned draw's peak frame
    acceleration over the data's 99th percentile (inf where it does not decode to finite positions). Measured
    decoded on ``rest_joints`` (the skeleton the draw implies, :func:`kirin_core.motion.generated.rest_from_features`);
    ``held`` ((T,) weights in [0, 1], None: none) keeps inpainted frames as they are."""
    f = np.asarray(features, np.float64)
    accel = draw_accel(f, rest_joints)
    if not np.all(np.isfinite(accel)):
        return f, False, np.inf
    if f.ndim != 2 or len(f) < 5 or accel.max() <= SNAP_LIMIT:
        return f, False, float(accel.max())
    snap = snap_frames(accel, len(f))
    keep = np.zeros(len(f)) if held is None else np.clip(np.asarray(held, np.float64).reshape(-1)[:len(f)], 0, 1)
    best, best_peak, best_whole = f, np.inf, float(accel.max())
    for sigma in SNAP_SIGMAS:
        w = _window(snap, int(np.ceil(2 * sigma))) * (1.0 - keep)
        body = f[:, BODY_COLUMNS]
        g = f.copy()
        g[:, BODY_COLUMNS] = body + w[:, None] * (gaussian_filter1d(body, sigma, axis=0, mode="nearest") - body)
        a = draw_accel(g, rest_joints)
        region = (w > 0)[1:-1]                                   # (accel's value i is frame i + 1's)
        p = float(a[region].max()) if region.any() and np.all(np.isfinite(a)) else np.inf
        if p < best_peak:
            best, best_peak, best_whole = g, p, float(a.max())
        if p <= SNAP_TARGET:
            break
    return best, best is not f, best_whole


def held_frames(known_mask: np.ndarray | None, frames: int,
                columns: np.ndarray | None = BODY_COLUMNS) -> np.ndarray | None:
    """(frames,) how much inpainting holds each frame — the most over variations and ``columns`` (default the
    body's; None: every feature) — from a ``known_mask`` broadcastable to (K, frames, D) or (frames, D); None
    without one."""
    if known_mask is None:
        return None
    m = np.asarray(known_mask, np.float64)
    m = m.reshape((1,) * (2 - m.ndim) + m.shape) if m.ndim < 2 else m
    m = np.broadcast_to(m, m.shape[:-2] + (int(frames), m.shape[-1]))
    if columns is not None and m.shape[-1] == FEATURE_DIM:
        m = m[..., columns]
    return m.reshape(-1, int(frames), m.shape[-1]).max(axis=(0, 2))


def ease_draws(features: np.ndarray, known_mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(R, T, D) draws with their snaps eased (:func:`ease_snaps`), each measured on the skeleton it implies (the
    frames where ``known_mask`` holds the body kept), and (R,) each eased draw's peak frame acceleration over the
    data's 99th percentile — what best of N's jerk guard reads (one decoding for both)."""
    f = np.asarray(features, np.float64)
    template = template_rest_joints(None)
    held = held_frames(known_mask, f.shape[1])
    out = [ease_snaps(g, rest_from_features(g, template), held) for g in f]
    return np.stack([o[0] for o in out]), np.array([o[2] for o in out])


__all__ = ["BODY_BLOCKS", "BODY_COLUMNS", "SNAP_LIMIT", "SNAP_SIGMAS", "SNAP_TARGET", "ease_draws", "ease_snaps",
           "held_frames", "snap_frames"]
