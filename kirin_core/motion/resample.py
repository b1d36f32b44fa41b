"""Resampling a motion clip to another frame rate (DESIGN.md §2: motion is stored at its own fps and resampled when
baked): slerp for the rotations (:func:`kirin_core.body.rotations.quat_slerp`), linear for the root translation.

The new clip covers the same time span: frame k is at ``k / fps_new`` seconds, for every k with
``k / fps_new ≤ duration`` (up to a rounding tolerance), so the first frame is kept and a 20 → 30 → 20 fps round trip
gives back the same number of frames whenever the duration is a whole number of both frame periods.
"""
from __future__ import annotations

import numpy as np

from ..body.rotations import quat_slerp
from ..errors import KirinError
from .clip import MotionClip


def sample_times(num_frames: int, fps: float, new_fps: float) -> np.ndarray:
    """Source-frame coordinates (fractional indices) of the frames of the resampled clip."""
    duration = (num_frames - 1) / fps
    n_new = int(np.floor(duration * new_fps + 1e-6)) + 1
    return np.minimum(np.arange(n_new) * (fps / new_fps), num_frames - 1)


def interpolate(clip: MotionClip, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations (N, 35, 4) and root translation (N, 3) at fractional frame indices ``frames`` (in [0, T-1])."""
    frames = np.clip(np.asarray(frames, dtype=np.float64), 0.0, clip.num_frames - 1)
    i0 = np.minimum(np.floor(frames).astype(np.int64), max(clip.num_frames - 2, 0))
    i1 = np.minimum(i0 + 1, clip.num_frames - 1)
    frac = frames - i0
    rot = quat_slerp(clip.rotations[i0], clip.rotations[i1], frac[:, None])
    trans = (1.0 - frac)[:, None] * clip.root_translation[i0] + frac[:, None] * clip.root_translation[i1]
    return rot, trans


def resample(clip: MotionClip, fps: float) -> MotionClip:
    """The clip at another frame rate (same duration, same first frame; metadata kept)."""
    fps = float(fps)
    if not np.isfinite(fps) or fps <= 0:
        raise KirinError(f"Cannot resample a clip to {fps} fps; the frame rate must be a positive number.")
    if abs(fps - clip.fps) < 1e-9:
        return clip.copy()
    rot, trans = interpolate(clip, sample_times(clip.num_frames, clip.fps, fps))
    return clip.copy(fps=fps, rotations=rot, root_translation=trans)
