"""A path on the ground as the root's blocks of the network's features (issue 23, :mod:`kirin_core.diffusion.direct`):
ground points (with times, or at an even pace) sampled at the clip's frame rate, corners smoothed, the body facing
along the path; a path faster or tighter than the animal's body allows is taken at the pace it allows, the same
shape, said in one sentence. bpy-free.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..errors import KirinError
from ..motion.features import rot_z, wrap_angle
from ..motion.generated import FPS
from .sampler import MAX_SECONDS

Say = Callable[[str], None]
MAX_LATERAL_G = 1.0     # the hardest turn a path may ask: lateral acceleration in g (Tan & Wilson 2011, realism band)


def _sampled_path(xy: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ground points at ``times`` sampled at the clip's frame rate: (T, 2) positions (corners smoothed over ±0.25 s),
    (T, 2) world velocities and (T,) unwrapped heading ψ along them."""
    frames = max(int(round(float(times[-1]) * FPS)), 2)
    t = np.arange(frames) / FPS
    pos = np.stack([np.interp(t, times, xy[:, 0]), np.interp(t, times, xy[:, 1])], 1)
    # the corners of a polyline smoothed over ±0.25 s, so the heading turns through them instead of snapping; the
    # window narrows towards the ends (symmetric), so the path still starts and ends on its first and last point
    width = max(int(round(0.25 * FPS)), 1)
    half = np.minimum(np.minimum(np.arange(frames), np.arange(frames)[::-1]), width)
    csum = np.concatenate([np.zeros((1, 2)), np.cumsum(pos, axis=0)], 0)
    idx = np.arange(frames)
    pos = (csum[idx + half + 1] - csum[idx - half]) / (2 * half + 1)[:, None]
    vel = np.diff(pos, axis=0) * FPS
    vel = np.concatenate([vel, vel[-1:]], 0)
    speed = np.linalg.norm(vel, axis=1)
    yaw = np.arctan2(vel[:, 0], -vel[:, 1])            # ψ = 0 faces −Y, ψ > 0 turned left
    moving = speed > 1e-3
    first = int(np.argmax(moving))
    yaw[:first] = yaw[first]
    for i in range(first + 1, frames):                # standing still: keep the heading it had
        if not moving[i]:
            yaw[i] = yaw[i - 1]
    yaw = yaw[0] + np.concatenate([[0.0], np.cumsum(wrap_angle(np.diff(yaw)))])
    return pos, vel, yaw


def path_slowdown(vel: np.ndarray, yaw: np.ndarray, leg_length: float) -> float:
    """How many times longer a path must take for the body to follow it: 1 when its peak speed is within the
    animal's fastest gallop (Froude :data:`~kirin_core.diffusion.prompt_limits.MAX_FROUDE` for its leg length) and
    its sharpest turn within :data:`MAX_LATERAL_G`; else the factor that brings both there (speed scales with 1/k,
    lateral acceleration with 1/k²)."""
    from .prompt_limits import MAX_FROUDE
    speed = np.linalg.norm(vel, axis=1)
    v_max = np.sqrt(MAX_FROUDE * 9.81 * max(float(leg_length), 1e-3))
    lateral = speed * np.abs(np.gradient(yaw) * FPS) if len(yaw) > 1 else np.zeros(1)
    return float(max(1.0, speed.max() / v_max, np.sqrt(lateral.max() / (MAX_LATERAL_G * 9.81))))


def path_root_features(points: np.ndarray, seconds: float | None = None, leg_length: float | None = None,
                       say: Say = print) -> tuple[np.ndarray, tuple[float, float, float]]:
    """The root blocks that follow ``points`` ((N, 2) ground points, or (N, 3) with times in seconds as the third
    column): (T, 3) [yaw velocity, velocity x, velocity y] in the features' heading frame, and the start (x, y, ψ)
    for decoding. Without times the path is walked at an even pace over ``seconds``. With ``leg_length`` (m), a
    path faster or tighter than that animal can run is taken more slowly (:func:`path_slowdown`), the same shape,
    said in one sentence; one that would then take more than a clip holds is refused."""
    try:
        p = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        p = np.zeros(0)
    if p.ndim != 2 or p.shape[1] not in (2, 3) or len(p) < 2 or not np.all(np.isfinite(p)):
        raise KirinError("A path is a list of at least two finite ground points [x, y] (or [x, y, seconds]).")
    xy = p[:, :2]
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    if seg.sum() < 1e-6:
        raise KirinError("The path's points are all in one place; give points that go somewhere.")
    if p.shape[1] == 3:
        times = p[:, 2] - p[0, 2]
        if np.any(np.diff(times) <= 0):
            raise KirinError("The path's times must increase from point to point.")
    else:
        if seconds is None or not float(seconds) > 0:
            raise KirinError("A path without times needs the motion's length in seconds.")
        times = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum() * float(seconds)
    duration = float(times[-1])
    if duration > MAX_SECONDS:
        raise KirinError(f"The path takes {duration:g} s; a path is at most {MAX_SECONDS:g} s (join segments for "
                         "longer shots).")
    pos, vel, yaw = _sampled_path(xy, times)
    if leg_length is not None:
        k = path_slowdown(vel, yaw, leg_length)
        if k > 1.01:
            late = duration * k
            if late > MAX_SECONDS:
                raise KirinError(f"The path is too fast or too tight for the animal: it could follow it in about "
                                 f"{late:.1f} s, not {duration:g} s, and a path is at most {MAX_SECONDS:g} s; give "
                                 "it more time or a wider, shorter path.")
            say(f"kirin: the path is too fast or too tight for the animal in {duration:g} s; it follows the same "
                f"path at the pace its body allows, arriving at the end after {late:.1f} s.")
            times = times * k
            pos, vel, yaw = _sampled_path(xy, times)
    yaw_rate = np.concatenate([np.diff(yaw) * FPS, [0.0]])
    local = np.einsum("tba,tb->ta", rot_z(yaw)[:, :2, :2], vel)     # H_t · v (Rz(−ψ) = Rz(ψ)ᵀ)
    if len(yaw_rate) > 1:
        yaw_rate[-1] = yaw_rate[-2]
    return np.concatenate([yaw_rate[:, None], local], 1), (float(pos[0, 0]), float(pos[0, 1]), float(yaw[0]))


__all__ = ["MAX_LATERAL_G", "path_root_features", "path_slowdown"]
