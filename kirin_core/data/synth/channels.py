"""Pose channels: the named per-frame parameters keyframes set and the body composer reads.

Conventions: pitch + = nose (or tail tip) up, yaw + = to the animal's left (counterclockwise seen from above), roll
+ = leaning to the left. ``dz`` is the root's height offset as a fraction of the hip height, ``fwd`` the forward
travel in body lengths, ``ground`` the weight of lowering the body until it rests on the ground. Oscillator
amplitudes (``wag``, ``shake``, ``chew``, ``breath``, ``sniff``, ``scratch``) scale fixed-frequency oscillations. Per
leg (LF, RF, LH, RH): ``w`` blends from planted IK (0) to the posed angles (1); ``a0 a1 a2`` are the posed pitches of
the top, middle and lower joints (Rx sense: + swings the lower end backwards); ``phi`` is the pitch of the distal
bone in planted IK (heading frame, Rx sense); ``abd`` a roll of the posed leg outward.
"""
from __future__ import annotations

import numpy as np

from ...body.legs import LEG_NAMES

BODY_CHANNELS = ("dz", "pitch", "roll", "fwd", "spine_pitch", "spine_yaw", "spine_roll", "neck_pitch", "neck_yaw",
                 "neck_roll", "head_pitch", "head_yaw", "tail_pitch", "tail_yaw", "ground",
                 "wag", "shake", "chew", "breath", "sniff", "scratch")
LEG_CHANNELS = ("w", "a0", "a1", "a2", "phi", "abd")
CHANNELS: tuple[str, ...] = BODY_CHANNELS + tuple(f"{leg}_{c}" for leg in LEG_NAMES for c in LEG_CHANNELS)
CH: dict[str, int] = {name: i for i, name in enumerate(CHANNELS)}
NUM_CHANNELS = len(CHANNELS)


def neutral() -> np.ndarray:
    return np.zeros(NUM_CHANNELS)


def leg_channel(leg: int, name: str) -> int:
    return CH[f"{LEG_NAMES[leg]}_{name}"]


def smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def interpolate_keys(start: np.ndarray, keys: list[tuple[float, dict[str, float]]], times: np.ndarray) -> np.ndarray:
    """(N, C) channel values at ``times`` (seconds from the segment start) from a start state and keyframes
    ``[(seconds, {channel: value})]``: each channel eases (smoothstep) from its previous keyed value to the next and
    holds after its last key."""
    out = np.repeat(start[None, :], len(times), axis=0)
    for c in range(NUM_CHANNELS):
        name = CHANNELS[c]
        pts = [(0.0, float(start[c]))] + [(float(t), float(v[name])) for t, v in keys if name in v]
        if len(pts) == 1:
            continue
        col = np.full(len(times), pts[-1][1])
        for (t0, v0), (t1, v1) in zip(pts[:-1], pts[1:]):
            m = (times >= t0) & (times < t1)
            if t1 > t0:
                col[m] = v0 + (v1 - v0) * smoothstep((times[m] - t0) / (t1 - t0))
        col[times < pts[0][0]] = pts[0][1]
        out[:, c] = col
    return out
