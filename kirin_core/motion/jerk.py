"""How hard a motion jerks: the largest joint acceleration of each frame (:func:`frame_accel`), and the level our
training data stays under (:data:`DATA_ACCEL_P99`). ``kirin bench direct`` judges joins by it, and the best-of-N
choice of :mod:`kirin_core.diffusion.rerank` passes over draws that jerk far beyond it."""
from __future__ import annotations

import numpy as np

from ..body.model import template_rest_joints
from .clip import MotionClip
from .generated import decode_features, rest_from_features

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


def draw_accel(features: np.ndarray, rest_joints: np.ndarray | None = None) -> np.ndarray:
    """(T − 2,) a (T, D) denormalised draw's :func:`frame_accel` over :data:`DATA_ACCEL_P99`, decoded on
    ``rest_joints`` (default: the skeleton the draw implies, :func:`kirin_core.motion.generated.rest_from_features`);
    a draw of fewer than 3 frames gives (1,) zeros."""
    f = np.asarray(features, np.float64)
    if len(f) < 3:
        return np.zeros(1)
    if rest_joints is None:
        rest_joints = rest_from_features(f, template_rest_joints(None))
    return frame_accel(decode_features(f, rest_joints)) / DATA_ACCEL_P99


__all__ = ["DATA_ACCEL_P99", "draw_accel", "frame_accel"]
