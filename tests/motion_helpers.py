"""Synthetic motions for the motion-module tests (not a test file): smooth, seeded, with turns and long paths."""
from __future__ import annotations

import numpy as np

from kirin_core.body.rotations import axis_angle_to_matrix, matrix_to_quat
from kirin_core.body.skeleton import NUM_JOINTS
from kirin_core.motion.clip import MotionClip
from toy_model import toy_rest_joints


def _smooth(rng: np.random.Generator, t: np.ndarray, shape: tuple[int, ...], amp: float, n_waves: int = 3):
    """Sum of a few random sinusoids over time t: (T,) + shape."""
    out = np.zeros(t.shape + shape)
    for _ in range(n_waves):
        freq = rng.uniform(0.2, 1.5, size=shape)
        phase = rng.uniform(0, 2 * np.pi, size=shape)
        out += np.sin(2 * np.pi * freq * t[:, None].reshape((-1,) + (1,) * len(shape)) + phase)
    return amp * out / n_waves


def smooth_clip(seed: int = 0, num_frames: int = 120, fps: float = 20.0, speed: float = 1.5,
                turn_rate: float = 0.8, joint_amp: float = 0.4, rest_joints: np.ndarray | None = None,
                captions: list[str] | None = None) -> MotionClip:
    """A random smooth motion: the root walks along a curving path (yaw rate up to ``turn_rate`` rad/s, heading
    integrated), pitches and rolls a little, bobs; every joint rotates smoothly by up to ``joint_amp`` rad."""
    rng = np.random.default_rng(seed)
    rest = toy_rest_joints() if rest_joints is None else rest_joints
    t = np.arange(num_frames) / fps
    yaw_rate = turn_rate * (0.5 + _smooth(rng, t, (), 1.0))
    yaw = rng.uniform(-np.pi, np.pi) + np.concatenate([[0.0], np.cumsum(yaw_rate[:-1]) / fps])
    v = speed * (1.0 + 0.3 * _smooth(rng, t, (), 1.0))
    heading_dir = np.stack([np.sin(yaw), -np.cos(yaw), np.zeros_like(yaw)], -1)
    xy = np.concatenate([np.zeros((1, 3)), np.cumsum(heading_dir[:-1] * v[:-1, None], 0) / fps])
    xy[:, :2] += rng.uniform(-5, 5, size=2)
    xy[:, 2] = 0.03 * np.sin(2 * np.pi * 2.0 * t)
    aa = _smooth(rng, t, (NUM_JOINTS, 3), joint_amp)
    aa[:, 0] *= 0.5
    rot = axis_angle_to_matrix(aa)
    yaw_m = axis_angle_to_matrix(np.stack([np.zeros_like(yaw), np.zeros_like(yaw), yaw], -1))
    rot[:, 0] = yaw_m @ rot[:, 0]
    return MotionClip(fps=fps, rotations=matrix_to_quat(rot), root_translation=xy, rest_joints=rest,
                      captions=captions or [], name=f"smooth{seed}", source="tests", licence="CC0")
