"""Resampling a motion clip to another frame rate (DESIGN.md §2: motion is stored at its own fps and resampled when
baked): slerp for the rotations (:func:`kirin_core.body.rotations.quat_slerp`), linear for the root translation.

The new clip covers the same time span: frame k is at ``k / fps_new`` seconds, for every k with
``k / fps_new ≤ duration`` (up to a rounding tolerance), so the first frame is kept and a 20 → 30 → 20 fps round trip
gives back the same number of frames whenever the duration is a whole number of both frame periods.
"""
from __future__ import annotations

import numpy as np

from ..body.rotations import matrix_to_quat, quat_slerp, quat_to_matrix
from ..errors import KirinError
from .clip import MotionClip


def sample_times(num_frames: int, fps: float, new_fps: float) -> np.ndarray:
    """Source-frame coordinates (fractional indices) of the frames of the resampled clip."""
    duration = (num_frames - 1) / fps
    n_new = int(np.floor(duration * new_fps + 1e-6)) + 1
    return np.minimum(np.arange(n_new) * (fps / new_fps), num_frames - 1)


def interpolate(clip: MotionClip, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations (N, 35, 4) and root translation (N, 3) at fractional frame indices ``frames`` (in [0, T-1])."""
    return interpolate_arrays(clip.rotations, clip.root_translation, frames)


def _neighbours(n: int, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The frames either side of fractional frame indices (clipped to [0, n−1]) and the fraction between them."""
    frames = np.clip(np.asarray(frames, dtype=np.float64), 0.0, n - 1)
    i0 = np.minimum(np.floor(frames).astype(np.int64), max(n - 2, 0))
    return i0, np.minimum(i0 + 1, n - 1), frames - i0


def _linear(a: np.ndarray, i0: np.ndarray, i1: np.ndarray, frac: np.ndarray) -> np.ndarray:
    w = frac.reshape((-1,) + (1,) * (a.ndim - 1))
    return (1.0 - w) * a[i0] + w * a[i1]


def interpolate_arrays(quats: np.ndarray, root: np.ndarray | None,
                       frames: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """(T, J, 4) quaternions and (T, 3) root offsets (or None) at fractional frame indices in [0, T-1]."""
    i0, i1, frac = _neighbours(len(quats), frames)
    rot = quat_slerp(quats[i0], quats[i1], frac[:, None])
    return rot, None if root is None else _linear(np.asarray(root), i0, i1, frac)


def whole_frame_count(num_frames: int, fps: float, new_fps: float) -> int:
    """Frames of a clip re-timed onto whole frames at ``new_fps`` with its first and last frame kept: the span
    ``(T−1)/fps`` rounded to whole ``new_fps`` periods (so a loop whose last frame repeats its first stays seamless,
    and the length changes by at most half a frame)."""
    if num_frames < 2:
        return num_frames
    return max(int(np.floor((num_frames - 1) * new_fps / fps + 0.5)), 1) + 1


def onto_whole_frames(rotmats: np.ndarray, root: np.ndarray | None, fps: float,
                      new_fps: float) -> tuple[np.ndarray, np.ndarray | None]:
    """(T, J, 3, 3) local rotations and (T, 3) root offsets at ``fps`` → the same motion on every whole frame at
    ``new_fps`` (:func:`whole_frame_count` frames, first and last kept; slerp / linear). Why: keys on fractional
    scene frames make exporters disagree — glTF samples T keys, FBX bakes every whole frame (89 vs 90)."""
    rotmats = np.asarray(rotmats, dtype=np.float64)
    pos = whole_frame_times(len(rotmats), fps, new_fps)
    if pos is None:
        return rotmats, root
    quats, root_new = interpolate_arrays(matrix_to_quat(rotmats), None if root is None else np.asarray(root), pos)
    return quat_to_matrix(quats), root_new


def whole_frame_times(num_frames: int, fps: float, new_fps: float) -> np.ndarray | None:
    """Source-frame coordinates of a re-timing onto whole frames at ``new_fps`` (:func:`whole_frame_count` frames,
    first and last kept), or None where the frame count stays (the frames are kept as they are)."""
    n_new = whole_frame_count(num_frames, fps, new_fps)
    return None if n_new == num_frames else np.linspace(0.0, num_frames - 1, n_new)


def _carried(clip: MotionClip, frames: np.ndarray) -> dict:
    """The contacts (nearest frame) and paw targets (linear) a clip carries, at fractional frame indices: a
    resampled clip is the same motion, so it is foot-locked at its own rate with what the network said (locked
    before resampling, a 20-fps gallop's swinging paws dip 3.5 % of a body length under the floor at 24 fps)."""
    out: dict = {}
    i0, i1, frac = _neighbours(clip.num_frames, frames)
    if clip.contacts is not None:
        out["contacts"] = clip.contacts[np.where(frac < 0.5, i0, i1)]
    if clip.paw_targets is not None:
        out["paw_targets"] = _linear(clip.paw_targets, i0, i1, frac)
    return out


def _check_fps(fps: float) -> float:
    fps = float(fps)
    if not np.isfinite(fps) or fps <= 0:
        raise KirinError(f"Cannot resample a clip to {fps} fps; the frame rate must be a positive number.")
    return fps


def resample(clip: MotionClip, fps: float) -> MotionClip:
    """The clip at another frame rate (same duration, same first frame; metadata, contacts and paw targets kept)."""
    fps = _check_fps(fps)
    if abs(fps - clip.fps) < 1e-9:
        return clip.copy()
    t = sample_times(clip.num_frames, clip.fps, fps)
    rot, trans = interpolate(clip, t)
    return clip.copy(fps=fps, rotations=rot, root_translation=trans, **_carried(clip, t))


def onto_whole_frames_clip(clip: MotionClip, fps: float) -> MotionClip:
    """The clip re-timed onto whole frames at ``fps`` as :func:`onto_whole_frames` does its arrays (first and last
    frame kept, the span rounded to whole frames), with its contacts and paw targets: what a bake at the scene's rate
    keys, so the foot lock can run on those very frames."""
    fps = _check_fps(fps)
    t = whole_frame_times(clip.num_frames, clip.fps, fps)
    if t is None:
        return clip.copy(fps=fps)
    rot, trans = interpolate(clip, t)
    return clip.copy(fps=fps, rotations=rot, root_translation=trans, **_carried(clip, t))
