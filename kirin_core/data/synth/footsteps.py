"""Foot placement: stance feet planted in world space, swing feet on arcs above the ground.

A foot's stance intervals come from the gait phases (locomotion) or from the behaviour's legs (planted unless posed;
after locomotion a foot that is in the air finishes its step first). Each stance interval gets one fixed world
position (an *anchor*), so a stance foot does not move at all: no skating by construction. A locomotion anchor is
the foot's neutral point (its rest offset from the root, turned with the heading) at the middle of the stance, so the
leg sweeps symmetrically under the body; a behaviour anchor is the neutral point where the stance begins. Between two
anchors the foot swings on a minimum-jerk path with a sine arc of the gait's step height above its rest height.
"""
from __future__ import annotations

import numpy as np

from .morphology import Morphology


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) index pairs of the True runs of a 1-D bool array."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]))


def _clean(mask: np.ndarray, min_len: int = 2) -> np.ndarray:
    m = mask.copy()
    for a, b in _runs(~m):                                  # one-frame swings between stances: stay down
        if b - a < min_len and a > 0 and b < len(m):
            m[a:b] = True
    for a, b in _runs(m):                                   # one-frame stances: stay in the air
        if b - a < min_len and a > 0 and b < len(m):
            m[a:b] = False
    return m


def gait_stance(phase: np.ndarray, offsets: np.ndarray, duty: np.ndarray) -> np.ndarray:
    """(4, N) bool: foot i on the ground where its phase since touch-down is below the duty factor.

    A frame stands for the half-step of phase around it (a frame is in stance when its centre is): counting frames
    whose phase alone is in [0, duty) gives ⌈duty / Δ⌉ frames of a stride of 1/Δ frames, so at 20 fps a gallop at
    2.5 strides/s (8 frames) got 3 stance frames, a duty factor of 0.375 instead of 0.28."""
    step = np.gradient(phase) if len(phase) > 1 else np.zeros_like(phase)
    ph = np.mod(phase[None, :] - offsets.T + 0.5 * step[None, :], 1.0)
    return ph < duty[None, :]


def neutral_points(morph: Morphology, xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(4, N, 2) world ground points under each foot's rest position for root offsets ``xy`` and headings ``yaw``."""
    root = morph.rest_joints[0, :2]
    rel = morph.foot_rest[:, :2] - root                                  # (4, 2)
    c, s = np.cos(yaw), np.sin(yaw)
    x = c[None] * rel[:, 0:1] - s[None] * rel[:, 1:2]
    y = s[None] * rel[:, 0:1] + c[None] * rel[:, 1:2]
    return np.stack([x, y], axis=-1) + (root + xy)[None]


def plan_feet(morph: Morphology, xy: np.ndarray, yaw: np.ndarray, loco: np.ndarray, stance_gait: np.ndarray,
              posed: np.ndarray, step_height: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World paw targets (4, N, 3) and the planted mask (4, N).

    loco: (N,) locomotion frames; stance_gait: (4, N) gait stance; posed: (4, N) bool, a behaviour poses the leg
    (not planted); step_height: (N,) swing clearance in metres."""
    n = len(loco)
    neutral = neutral_points(morph, xy, yaw)
    planted = np.zeros((4, n), dtype=bool)
    targets = np.zeros((4, n, 3))
    frames = np.arange(n, dtype=np.float64)
    step = np.linalg.norm(np.diff(xy, axis=0, append=xy[-1:]), axis=1)    # root travel per frame
    for f in range(4):
        p = np.where(loco, stance_gait[f], False)
        for a, b in _runs(~loco):                                      # behaviour runs
            start = a
            if a > 0 and not stance_gait[f, a - 1] and not stance_gait[f, a]:
                # mid-swing when the behaviour begins: land at the gait's next touch-down
                nxt = np.nonzero(stance_gait[f, a:b])[0]
                start = a + (nxt[0] if len(nxt) else b - a)
            p[start:b] = True
        p &= ~posed[f]
        planted[f] = p
        runs = _runs(p)
        anchors = []
        for a, b in runs:
            lf = np.nonzero(loco[a:b])[0]
            if loco[a] and len(lf):
                ta = a + lf.mean()
            else:
                # A behaviour stance: where the body comes to rest over it (a jump's landing feet touch down while
                # the body still travels on; anchored where the stance began they would be left far behind).
                still = np.nonzero(step[a:b] < 0.002 * morph.leg_length)[0]
                ta = float(a + (still[0] if len(still) else b - 1 - a))
            i0 = int(np.floor(ta))
            i1 = min(i0 + 1, n - 1)
            w = ta - i0
            anchors.append((1 - w) * neutral[f, i0] + w * neutral[f, i1])
        z0 = max(float(morph.foot_rest[f, 2]), 0.0)
        tgt = targets[f]
        tgt[:, 2] = z0
        if not runs:
            tgt[:, :2] = neutral[f]
            continue
        for (a, b), anc in zip(runs, anchors):
            tgt[a:b, :2] = anc
        tgt[:runs[0][0], :2] = anchors[0]
        tgt[runs[-1][1]:, :2] = anchors[-1]
        for k in range(len(runs) - 1):
            e, s = runs[k][1] - 1, runs[k + 1][0]                      # last stance frame, next first stance frame
            u = (frames[e + 1:s] - e) / (s - e)
            mj = u ** 3 * (10 - 15 * u + 6 * u * u)
            p0, p1 = anchors[k], anchors[k + 1]
            tgt[e + 1:s, :2] = p0 + (p1 - p0) * mj[:, None]
            dist = float(np.linalg.norm(p1 - p0))
            h = min(float(step_height[(e + s) // 2]), 0.04 * morph.leg_length + 0.6 * dist)
            tgt[e + 1:s, 2] = z0 + h * np.sin(np.pi * u)
    return targets, planted
