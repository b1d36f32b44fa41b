"""Root trajectory planner: speed, heading and gait phase per frame from the program's segments.

Speeds are commanded per locomotion segment (a level in the gait's Froude range, ramped to ``speed_end``), eased in
and out of standstill next to behaviours, and smoothed; turns spread the segment's heading change over the turn's
window (``turn_start``, ``turn_seconds``; the whole segment without one) with eased ends (a ±360° turn is a circle). Behaviours may travel (a jump's ``fwd`` channel). The heading ψ (radians,
+ = counterclockwise seen from above = to the animal's left) and the planar root position are integrated; the facing
direction at heading ψ is ``(sin ψ, −cos ψ)`` (−Y at ψ = 0). Gait phase is the integral of the stride frequency;
consecutive gaits cross-fade their footfall offsets (on the circle), duty factors and frequencies over 0.5 s.
The heading turns about the middle of the body (not the pelvis root), and a tight turn raises the stride rate so
one stance sees at most MAX_STANCE_TURN of heading change; stride lengths respect the morphology's
:attr:`~.morphology.Morphology.max_stance`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gaits import GAITS, get_gait, pattern, speed_for, stride_frequency
from .morphology import Morphology


MAX_STANCE_TURN = 0.35    # radians of heading change while a foot is on the ground
MAX_LATERAL_G = 0.5       # largest lateral (centripetal) acceleration of a turn, in g
COMFORT_LATERAL_G = 0.25  # an everyday turn's lateral acceleration, in g: a turn with its own window lasts ≥ Δψ·v/a
MIN_TURN_RADIUS = 0.4     # body lengths: the tightest path of a moving animal
SPOT_TURN_RATE = 1.2      # rad/s: the fastest a (nearly) standing animal turns on the spot


@dataclass
class Trajectory:
    times: np.ndarray          # (N,) seconds (negative in the lead-in padding)
    seg: np.ndarray            # (N,) segment index per frame (-1: padding before the first)
    loco: np.ndarray           # (N,) bool: a locomotion frame
    speed: np.ndarray          # (N,) signed forward speed, m/s
    yaw: np.ndarray            # (N,) heading ψ
    yaw_rate: np.ndarray       # (N,) rad/s
    xy: np.ndarray             # (N, 2) root ground position relative to the rest root
    phase: np.ndarray          # (N,) gait cycle phase (cycles)
    offsets: np.ndarray        # (N, 4) touch-down phase per foot
    duty: np.ndarray           # (N,) duty factor
    gait_w: np.ndarray         # (N, G) weight of each gait (GAITS order)


def _smooth(x: np.ndarray, fps: float, seconds: float) -> np.ndarray:
    n = max(1, int(round(seconds * fps)))
    if n <= 1:
        return x
    k = np.hanning(2 * n + 1)
    k /= k.sum()
    pad = np.pad(x, [(n, n)] + [(0, 0)] * (x.ndim - 1), mode="edge")
    if x.ndim == 1:
        return np.convolve(pad, k, mode="valid")
    return np.stack([np.convolve(pad[:, i], k, mode="valid") for i in range(x.shape[1])], axis=1)


def plan(segments, morph: Morphology, fps: float, times: np.ndarray, seg_index: np.ndarray,
         seg_start: np.ndarray, fwd: np.ndarray, freq_scale: float = 1.0) -> Trajectory:
    """The trajectory over ``times`` (segment of each frame in ``seg_index``, clamped into the program) given the
    behaviours' forward travel ``fwd`` (N,) in metres. ``freq_scale`` is the individual's stride-rate factor (at the
    same speed a longer-striding individual steps less often)."""
    n = len(times)
    names = list(GAITS)
    leg = morph.leg_length
    ms = morph.max_stance
    loco = np.array([segments[i].locomotes for i in seg_index])
    cmd = np.zeros(n)
    turn_rate = np.zeros(n)
    gait_w = np.zeros((n, len(names)))
    offs = np.zeros((n, 4, 2))                                  # unit vectors of the touch-down phases
    for i, s in enumerate(segments):
        m = seg_index == i
        if not s.locomotes:
            continue
        g = get_gait(s.gait)
        u = np.clip((times[m] - seg_start[i]) / s.duration, 0.0, 1.0)
        lv0 = s.speed
        lv1 = s.speed if s.speed_end is None else s.speed_end
        v0, v1 = speed_for(g, leg, lv0, ms), speed_for(g, leg, lv1, ms)
        if not s.is_gait:                                        # a stalk creeps: half the slowest walk
            v0 = v1 = 0.5 * speed_for(g, leg, 0.0, ms)
        if s.backward:
            v0, v1 = -0.6 * v0, -0.6 * v1
        v = v0 + (v1 - v0) * u
        t_local = times[m] - seg_start[i]
        ramp = 0.5 * np.sqrt(leg)                                # seconds to start or stop
        if i > 0 and not segments[i - 1].locomotes:
            v = v * np.clip(t_local / ramp, 0.0, 1.0)
        if i + 1 < len(segments) and not segments[i + 1].locomotes:
            v = v * np.clip((s.duration - t_local) / ramp, 0.0, 1.0)
        cmd[m] = v
        # Heading change spread with eased 20 % ends over the turn's window (the segment unless it has its own):
        # rate ∝ trapezoid, zero outside the window.
        e = 0.2
        t0 = min(float(s.turn_start or 0.0), s.duration)
        tw = float(s.turn_seconds) if s.turn_seconds else s.duration - t0
        # An everyday turn keeps its lateral acceleration near COMFORT_LATERAL_G: a fast turn takes longer (its
        # window widens about its middle, within the segment), so a bounding cat does not pivot in a second.
        v_mean = float(np.mean(np.abs(v)))
        tw = min(max(tw, np.deg2rad(abs(s.turn)) * v_mean / (COMFORT_LATERAL_G * 9.81)), s.duration)
        t0 = float(np.clip(t0 + 0.5 * (float(s.turn_seconds or tw) - tw), 0.0, s.duration - tw))
        tw = max(tw, 1.0 / fps)
        uw = (times[m] - seg_start[i] - t0) / tw
        shape = np.where((uw >= 0) & (uw <= 1), np.clip(np.minimum(uw / e, (1.0 - uw) / e), 0.0, 1.0), 0.0)
        turn_rate[m] = np.deg2rad(s.turn) / (tw * (1.0 - e)) * shape
        gait_w[m, names.index(s.gait)] = 1.0
        ph = pattern(g, s.lead) * 2 * np.pi
        offs[m] = np.stack([np.cos(ph), np.sin(ph)], axis=-1)
    speed = _smooth(cmd, fps, 0.25)
    speed[~loco] = 0.0
    speed = speed + np.gradient(fwd, 1.0 / fps)
    turn_rate = _smooth(turn_rate, fps, 0.1)
    turn_rate[~loco] = 0.0
    # Rescale so each segment still turns by exactly its commanded angle after smoothing.
    for i, s in enumerate(segments):
        m = (seg_index == i) & (times >= seg_start[i]) & (times < seg_start[i] + s.duration)
        if s.locomotes and s.turn and m.any():
            got = turn_rate[m].sum() / fps
            if abs(got) > 1e-9:
                turn_rate[m] *= np.deg2rad(s.turn) / got
    # Grip and legs bound the turn: the lateral acceleration v·ω stays under MAX_LATERAL_G (horses and greyhounds
    # reach about 1 g at their limit, Tan & Wilson 2011, Usherwood & Wilson 2005; everyday turns stay well under),
    # so a fast turn is a wide arc. The segment then turns less than asked; captions say what was measured.
    # And a moving animal's path curves no tighter than MIN_TURN_RADIUS body lengths (turning on the spot is for
    # standing starts: below walking speed the stance rule alone limits it).
    w_max = np.minimum(MAX_LATERAL_G * 9.81 / np.maximum(np.abs(speed), 1e-3),
                       np.maximum(np.abs(speed) / (MIN_TURN_RADIUS * morph.body_length), SPOT_TURN_RATE))
    turn_rate = np.clip(turn_rate, -w_max, w_max)
    yaw = np.concatenate([[0.0], np.cumsum(turn_rate[:-1]) / fps])
    fwd_dir = np.stack([np.sin(yaw), -np.cos(yaw)], axis=-1)
    # The path is that of the body's middle (halfway between shoulders and hips), the root (at the pelvis) follows
    # rigidly: turning about the pelvis would swing the shoulders sideways by the whole wheelbase times the heading
    # change of a stance, more than the fore legs' roll can take up in a slow, tight turn.
    xy_mid = np.concatenate([np.zeros((1, 2)), np.cumsum((speed[:-1, None] * fwd_dir[:-1]), axis=0) / fps])
    off = morph.rest_joints[0, :2] - 0.5 * (morph.leg_top_rest[:2, :2].mean(0) + morph.leg_top_rest[2:, :2].mean(0))
    c, s_ = np.cos(yaw), np.sin(yaw)
    xy = xy_mid + np.stack([c * off[0] - s_ * off[1], s_ * off[0] + c * off[1]], axis=-1) - off[None]

    # Gait blending: smooth weights and offset vectors, then renormalise.
    any_gait = gait_w.sum(1) > 0
    # Behaviour frames keep the neighbouring gait (so a leg mid-swing can finish its step).
    last = None
    for t in range(n):
        if any_gait[t]:
            last = t
        elif last is not None:
            gait_w[t], offs[t] = gait_w[last], offs[last]
    first = np.argmax(any_gait) if any_gait.any() else None
    if first is not None:
        gait_w[:first], offs[:first] = gait_w[first], offs[first]
    else:
        gait_w[:, names.index("walk")] = 1.0
        ph = pattern(GAITS["walk"]) * 2 * np.pi
        offs[:] = np.stack([np.cos(ph), np.sin(ph)], axis=-1)
    gw = _smooth(gait_w, fps, 0.25)
    gw /= gw.sum(1, keepdims=True)
    ov = _smooth(offs.reshape(n, 8), fps, 0.25).reshape(n, 4, 2)
    offsets = np.mod(np.arctan2(ov[..., 1], ov[..., 0]) / (2 * np.pi), 1.0)
    duty = gw @ np.array([GAITS[k].duty for k in names])
    # Stride frequency from the blended gaits at the current speed; behaviours keep the last frequency.
    ref_speed = np.where(loco, np.abs(speed), 0.0)
    freq = np.zeros(n)
    for j, k in enumerate(names):
        if gw[:, j].any():
            v_ref = np.maximum(ref_speed, 0.3 * speed_for(GAITS[k], leg, 0.0, ms))
            freq += gw[:, j] * stride_frequency(GAITS[k], leg, v_ref, ms)
    # Tight turns take quicker steps: a stance foot stays put while the body turns over it, so the heading change
    # during one stance (duty / f · |ω|) is held to MAX_STANCE_TURN where the stride rate cap allows.
    from .gaits import MAX_FREQUENCY
    f_turn = duty * np.abs(_smooth(turn_rate, fps, 0.5)) / MAX_STANCE_TURN
    freq = np.maximum(freq * float(freq_scale), np.minimum(f_turn, MAX_FREQUENCY))
    phase = np.concatenate([[0.0], np.cumsum(freq[:-1]) / fps])
    return Trajectory(times=times, seg=seg_index, loco=loco, speed=speed, yaw=yaw, yaw_rate=turn_rate, xy=xy,
                      phase=phase, offsets=offsets, duty=duty, gait_w=gw)
