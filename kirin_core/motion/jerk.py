"""How hard a motion jerks: the largest joint acceleration of each frame (:func:`frame_accel`), and the level our
training data stays under (:data:`DATA_ACCEL_P99`). ``kirin bench direct`` judges joins by it, and the best-of-N
choice of :mod:`kirin_core.diffusion.rerank` passes over draws that jerk far beyond it."""
from __future__ import annotations

import numpy as np

from .clip import MotionClip

# The 99th percentile of frame_accel over the first 24 clips `kirin data build` synthesises for seed 0, in body
# lengths per second squared: `kirin_core.diffusion.bench_direct.data_accel_p99()` (134.7 when this was written;
# tests/test_rerank.py checks the two agree).
DATA_ACCEL_P99 = 134.7


def frame_accel(clip: MotionClip) -> np.ndarray:
    """(T−2,) the largest joint acceleration of each frame (second difference of world joint positions), in body
    lengths per second squared: how hard the motion jerks there."""
    p = clip.joint_positions()
    a = np.linalg.norm(np.diff(p, 2, axis=0), axis=2).max(1) * clip.fps ** 2
    return a / clip.body_length()


__all__ = ["DATA_ACCEL_P99", "frame_accel"]
