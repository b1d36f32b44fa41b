"""Footfall phasing: read in which order a locomotion's legs land, and put them into a gait's footfall pattern by
shifting each leg in time (numpy).

Why (issue #17): the network draws steady strides whose legs land in the wrong order — its walks read as canters
(hind pair, then fore pair), its gallops as bounds, its trots with the diagonals 20 % of a stride apart — though
every leg's own stride (reach, lift, stance sweep) is sound. A gait diagram (Hildebrand 1965, 1977) is exactly this
timing: when each foot lands as a fraction of the stride after the left hind's. Shifting one leg's curves by a
fraction of its stride changes that fraction and nothing else of the leg's motion, the way an animator slides a
leg's keys along the timeline.

How the order is read: each paw's fore–aft position relative to its shoulder or hip (the joint-position block, in
the heading frame) swings back through the stance and forward through the swing once a stride. Its analytic-signal
phase θ_k(t) (the Hilbert transform of the centred signal) runs 2π a stride; a leg that lands a fraction φ_k of a
stride after the left hind follows the same curve φ_k of a stride later, so φ_k = (θ_LH − θ_k) / 2π. Over a gait
span (the root moving, the paws swinging) the circular mean of that difference, corrected by where in its swing each
leg lands (its phase at its own plants, those the foot lock will hold), is the leg's footfall phase, and its
resultant length how steady it is.

How a pattern is imposed: every leg is put on one clock — the swing phase of the leg of the median rate — at the
pattern's offsets: leg k at frame t shows what it drew where its own swing phase is θ_ref(t) + δ_k, δ_k chosen so
it lands the pattern's fraction of a stride after the reference (its swing phase at its own touch-downs, so a fore
leg that lands at another point of its swing than the hinds is placed right). Of both leads (which side leads), one
offset common to all four legs and a whole number of cycles for each, the choice that moves the legs least in time;
where that reads past the span a stride is read a stride on or back (a steady gait repeats). For a steady span this
is a shift of each leg by a fraction of its stride, the way an animator slides a leg's keys along the timeline: its
rotations, joint positions and contact move; the root, spine, head and tail stay as drawn. At a span's inner ends the
shift eases to zero over half a stride, so a walk that turns into a sit keeps its sit; frames that inpainting holds
are kept exactly. The velocity block of the moved joints is recomputed from their new positions.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import minimum_filter1d

from ..body.legs import LEG_CHAIN_INDEX
from ..body.model import template_rest_joints
from ..body.rotations import matrix_to_6d, sixd_to_matrix
from .features import FEATURE_DIM, SLICES, contact_runs, decode, heading_yaw, rot_z
from .generated import decode_features, generated_contacts, rest_from_features

GRAVITY = 9.81
MOVING_FROUDE = 0.02          # the root's Froude speed above which a span is locomotion (realism's own threshold)
MIN_STRIDES = 1.5             # a span shorter than this many strides is not a gait to re-phase
MIN_STRIDE_S, MAX_STRIDE_S = 0.2, 2.5      # plausible stride periods (gait clock's range, narrowed)
MIN_COHERENCE = 0.6           # circular resultant length of a leg's phase over the span: below it, not periodic
MIN_SWING = 0.05              # paw's fore–aft swing amplitude in leg heights: below it, the leg does not step
# strides: a steady span whose legs are all this close to the pattern is left as it is — at 20 fps one frame is 0.07
# to 0.14 of a stride (a gallop to a trot), so a touch-down is not placed finer than that (the target: 0.1)
TOLERANCE = 0.08
EASE_STRIDES = 0.5            # the shift eases in and out over this many strides at a span's inner ends


@dataclass
class GaitSpan:
    """One stretch of locomotion: frames [start, end), stride period (frames), each leg's phase after the left hind
    (LF, RF, LH, RH; stride fractions), how steady it is (resultant length, 0…1) and the mean Froude speed."""
    start: int
    end: int
    period: float
    phases: np.ndarray
    coherence: np.ndarray
    froude: float = 0.0
    theta: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))    # (end − start, 4) swing phase, radians
    landing: np.ndarray = field(default_factory=lambda: np.zeros(4))       # each leg's swing phase at touch-down
    shifts: np.ndarray = field(default_factory=lambda: np.zeros(4))        # mean shift applied, strides

    @property
    def steady(self) -> bool:
        """Whether every leg keeps one phase to the left hind's over the span (a gait, not legs at odd rates)."""
        return bool(np.all(self.coherence >= MIN_COHERENCE))


def _analytic_phase(x: np.ndarray) -> np.ndarray:
    """(n, k) instantaneous phase of each column of real signals: the angle of the analytic signal (the FFT-based
    Hilbert transform, as ``scipy.signal.hilbert`` builds it; done here with ``numpy.fft`` because importing
    ``scipy.signal`` pulls in ``scipy.stats`` — 3 s on every new process)."""
    n = len(x)
    spectrum = np.fft.fft(x, axis=0)
    h = np.zeros(n)
    h[0] = 1.0
    if n % 2 == 0:
        h[n // 2] = 1.0
        h[1:n // 2] = 2.0
    else:
        h[1:(n + 1) // 2] = 2.0
    return np.angle(np.fft.ifft(spectrum * h[:, None], axis=0))


def _leg_swing(features: np.ndarray) -> np.ndarray:
    """(T, 4) each paw's forward position relative to its leg's top, heading frame (forward is −y)."""
    pos = features[:, SLICES["joint_positions"]].reshape(len(features), -1, 3)
    top, paw = LEG_CHAIN_INDEX[:, 0] - 1, LEG_CHAIN_INDEX[:, 3] - 1
    return -(pos[:, paw, 1] - pos[:, top, 1])


def leg_height_of(features: np.ndarray) -> float:
    """The median height of the shoulders and hips above their paws in features (Alexander's h, per clip)."""
    pos = features[:, SLICES["joint_positions"]].reshape(len(features), -1, 3)
    top, paw = LEG_CHAIN_INDEX[:, 0] - 1, LEG_CHAIN_INDEX[:, 3] - 1
    return float(max(np.median(pos[:, top, 2] - pos[:, paw, 2]), 1e-3))


def moving_frames(features: np.ndarray, fps: float) -> np.ndarray:
    """(T,) frames whose root ground speed (smoothed over 0.3 s) is above :data:`MOVING_FROUDE`."""
    v = np.linalg.norm(features[:, SLICES["root_velocity"]], axis=1)
    k = max(int(round(0.3 * fps)), 1)
    v = np.convolve(np.pad(v, (k // 2, k - 1 - k // 2), mode="edge"), np.ones(k) / k, mode="valid")
    return v * v / (GRAVITY * leg_height_of(features)) > MOVING_FROUDE


def _touchdown_angles(theta: np.ndarray, planted: np.ndarray) -> np.ndarray:
    """(4,) where in its own swing cycle each leg lands: the circular mean of its swing phase at its touch-downs
    (frames where ``planted`` turns on), NaN for a leg that never lands."""
    out = np.full(theta.shape[1], np.nan)
    for k in range(theta.shape[1]):
        c = planted[:, k]
        td = np.flatnonzero(c[1:] & ~c[:-1]) + 1
        if td.size:
            out[k] = np.angle(np.exp(1j * theta[td, k]).mean())
    return out


def gait_spans(features: np.ndarray, fps: float, planted: np.ndarray | None = None) -> list[GaitSpan]:
    """The locomotion spans of (T, D) features with each leg's footfall phase (module docstring). With ``planted``
    ((T, 4) bool, where each paw is on the ground) the phases are of the touch-downs, as a gait diagram has them:
    each leg's swing phase is read at its own landings, so a fore leg that lands at another point of its swing than
    the hind legs do is placed right; without, the swings' phases are compared."""
    f = np.asarray(features, np.float64)
    swing = _leg_swing(f)
    h = leg_height_of(f)
    out = []
    for a, b in contact_runs(moving_frames(f, fps)):
        if b - a < max(int(MIN_STRIDE_S * fps * MIN_STRIDES), 8):
            continue
        x = swing[a:b] - swing[a:b].mean(axis=0)
        if np.any(np.sqrt(2.0) * x.std(axis=0) < MIN_SWING * h):
            continue
        theta = np.maximum.accumulate(np.unwrap(_analytic_phase(x), axis=0), axis=0)
        edge = min(max(int(round(0.1 * (b - a))), 1), (b - a) // 4)
        inner = slice(edge, (b - a) - edge)
        rates = np.median(np.diff(theta[inner], axis=0), axis=0)       # radians per frame, per leg
        if not np.all(rates > 0):
            continue
        periods = 2 * np.pi / rates
        period = float(np.median(periods))
        if not MIN_STRIDE_S * fps <= period <= MAX_STRIDE_S * fps or (b - a) < MIN_STRIDES * period:
            continue
        lag = theta[inner, 2:3] - theta[inner]                           # θ_LH − θ_k
        landing = np.zeros(4)
        if planted is not None:
            alpha = _touchdown_angles(theta[inner], np.asarray(planted, bool)[a:b][inner])
            if np.all(np.isfinite(alpha)):
                landing = alpha
                lag = lag - (alpha[2] - alpha)
        z = np.exp(1j * lag).mean(axis=0)
        v = float(np.linalg.norm(f[a:b, SLICES["root_velocity"]], axis=1).mean())
        out.append(GaitSpan(a, b, period, np.mod(np.angle(z) / (2 * np.pi), 1.0), np.abs(z), v * v / (GRAVITY * h),
                            theta, landing))
    return out


def planted_paws(features: np.ndarray, rest_joints: np.ndarray | None = None) -> np.ndarray:
    """(T, 4) where each paw of generated features is planted, as the foot lock will plant it
    (:func:`kirin_core.motion.generated.generated_contacts`, on the skeleton the features imply by default)."""
    f = np.asarray(features, np.float64)
    if rest_joints is None:
        rest_joints = rest_from_features(f, template_rest_joints(None))
    return generated_contacts(f, decode_features(f, rest_joints))


def _mirror(pattern: np.ndarray) -> np.ndarray:
    """The same pattern with the other lead: sides swapped, re-referenced to the left hind."""
    m = np.asarray(pattern, np.float64)[[1, 0, 3, 2]]
    return np.mod(m - m[2], 1.0)


def pattern_distance(phases: np.ndarray, pattern: np.ndarray) -> float:
    """Largest limb distance (stride fractions, 0…½) of ``phases`` to ``pattern``, the nearer of its two leads."""
    def far(p):
        d = np.mod(np.asarray(phases) - p, 1.0)
        return float(np.max(np.minimum(d, 1.0 - d)))
    return min(far(np.asarray(pattern, np.float64)), far(_mirror(pattern)))


def _inverse_phase(theta: np.ndarray, value: np.ndarray) -> np.ndarray:
    """Span frames where a leg's (monotone) swing phase ``theta`` reaches ``value``; a value beyond the span is
    brought back a whole number of cycles (a steady gait repeats), so the leg replays a cycle it has."""
    lo, hi = theta[0], theta[-1]
    v = np.asarray(value, np.float64)
    v = np.where(v > hi, v - 2 * np.pi * np.ceil((v - hi) / (2 * np.pi)), v)
    v = np.where(v < lo, v + 2 * np.pi * np.ceil((lo - v) / (2 * np.pi)), v)
    return np.interp(np.clip(v, lo, hi), theta, np.arange(len(theta), dtype=np.float64))


def lock_times(span: GaitSpan, pattern: np.ndarray) -> np.ndarray:
    """(n, 4) for each frame of the span, the (span) frame each leg's old curve is read at so that every leg steps
    on one clock — the leg of the median rate's — and lands in ``pattern``: leg k at frame t shows its swing phase
    θ_k⁻¹(θ_ref(t) + δ_k), with δ_k such that it lands (its swing phase at its own touch-downs) the pattern's
    fraction of a stride after the reference. Of both leads, and of one common offset for all four legs and a
    whole number of cycles for each, the choice that moves the legs least in time."""
    theta, n = span.theta, len(span.theta)
    rates = np.median(np.diff(theta, axis=0), axis=0)
    ref = int(np.argsort(rates)[1])                    # a middle rate of the four
    t = np.arange(n, dtype=np.float64)
    offsets = np.linspace(0.0, 1.0, 40, endpoint=False)[:, None, None]      # (C, 1, 1) common offsets
    cycles = np.arange(-2, 3)[None, :, None]                                # (1, M, 1) whole cycles
    best, best_cost = np.tile(t[:, None], (1, 4)), np.inf
    for p in (np.asarray(pattern, np.float64), _mirror(pattern)):
        picks, cost = [], np.zeros(len(offsets))
        for k in range(4):
            delta = span.landing[k] - span.landing[ref] - 2 * np.pi * (p[k] - p[ref] + offsets)
            st = _inverse_phase(theta[:, k], theta[None, None, :, ref] + delta + 2 * np.pi * cycles)  # (C, M, n)
            err = np.abs(st - t).mean(axis=-1)                                                    # (C, M)
            m = np.argmin(err, axis=1)
            picks.append(st[np.arange(len(offsets)), m])                                          # (C, n)
            cost += err[np.arange(len(offsets)), m]
        c = int(np.argmin(cost))
        if cost[c] < best_cost - 1e-9:
            best, best_cost = np.stack([q[c] for q in picks], axis=1), float(cost[c])
    return best


def _shift_weights(span: GaitSpan, frames: int, held: np.ndarray | None) -> np.ndarray:
    """(T,) how much of a span's shift each frame gets: 1 inside, easing to 0 over half a stride beyond the span's
    inner ends (the clip's own ends keep 1), 0 on held frames (eased the same way)."""
    t = np.arange(frames, dtype=np.float64)
    ease = max(EASE_STRIDES * span.period, 1.0)
    w = np.ones(frames)
    if span.start > 0:
        w = np.minimum(w, np.clip((t - span.start) / ease + 0.5, 0, 1))
    if span.end < frames:
        w = np.minimum(w, np.clip((span.end - 1 - t) / ease + 0.5, 0, 1))
    if held is not None:
        free = 1.0 - np.clip(np.asarray(held, np.float64), 0, 1)
        w = w * minimum_filter1d(free, 2 * int(np.ceil(ease)) + 1, mode="nearest")
    return w


def _interp_rows(x: np.ndarray, src: np.ndarray) -> np.ndarray:
    i0 = np.floor(src).astype(int)
    i1 = np.minimum(i0 + 1, len(x) - 1)
    a = (src - i0).reshape((-1,) + (1,) * (x.ndim - 1))
    return x[i0] * (1 - a) + x[i1] * a


def _recompute_leg_velocities(f: np.ndarray, fps: float, rows: np.ndarray) -> None:
    """The velocity block of the leg joints on frames ``rows`` ((T,) bool: where they moved) from their root-relative
    positions and the root's motion; other frames keep theirs (held frames stay exactly as they were)."""
    t_len = len(f)
    clip = decode(f, template_rest_joints(None), fps)      # the root's path and heading, as decoded
    root = clip.root_positions()
    yaw = heading_yaw(clip.rotation_matrices()[:, 0])
    from_heading = rot_z(yaw)
    pos = f[:, SLICES["joint_positions"]].reshape(t_len, -1, 3)
    vel = f[:, SLICES["joint_velocities"]].reshape(t_len, -1, 3)
    joints = LEG_CHAIN_INDEX.reshape(-1)
    world = root[:, None] + np.einsum("tab,tjb->tja", from_heading, pos[:, joints - 1])
    if t_len > 1:
        d = np.einsum("tab,tjb->tja", rot_z(-yaw[:-1]), np.diff(world, axis=0)) * fps
        vel[np.ix_(rows, joints)] = np.concatenate([d, d[-1:]], axis=0)[rows]
    f[:, SLICES["joint_velocities"]] = vel.reshape(t_len, -1)


def rephase(features: np.ndarray, pattern: np.ndarray, fps: float, held: np.ndarray | None = None,
            planted: np.ndarray | None = None,
            tolerance: float = TOLERANCE) -> tuple[np.ndarray, list[GaitSpan]]:
    """(T, D) features whose steady gait spans land their legs in ``pattern`` ((4,) touch-down phases of LF, RF,
    LH, RH after the left hind; either lead), and the spans with the shifts applied. The touch-downs are read from
    ``planted`` ((T, 4) bool; default :func:`planted_paws`). Spans already within ``tolerance`` of the pattern,
    unsteady ones (legs at rates of their own: locked to one clock, the network's irregular draws read no better,
    measured on our test split) and ``held`` frames ((T,) 0…1, inpainting's hold) are left."""
    f = np.array(features, np.float64, copy=True)
    if f.ndim != 2 or f.shape[1] != FEATURE_DIM:
        raise ValueError(f"rephase needs (frames, {FEATURE_DIM}) features")
    frames = len(f)
    if planted is None:
        planted = planted_paws(f)
    spans = [s for s in gait_spans(f, fps, planted) if s.steady and pattern_distance(s.phases, pattern) > tolerance]
    if not spans:
        return f, []
    rot = f[:, SLICES["rotations_6d"]].reshape(frames, -1, 6)
    pos = f[:, SLICES["joint_positions"]].reshape(frames, -1, 3)
    contact = f[:, SLICES["foot_contacts"]]
    src_rot, src_pos, src_contact = rot.copy(), pos.copy(), contact.copy()
    t = np.arange(frames, dtype=np.float64)
    changed = np.zeros(frames, bool)
    for s in spans:
        w = _shift_weights(s, frames, held)
        local = lock_times(s, pattern) + s.start                          # (n, 4) clip frames
        s.shifts = (np.arange(s.start, s.end)[:, None] - local).mean(axis=0) / s.period
        moved = w > 0
        changed |= moved
        for k in range(4):
            full = t.copy()
            full[s.start:s.end] = local[:, k]
            if s.start > 0:                                   # before the span: the span's first offset, easing out
                full[:s.start] = t[:s.start] + (local[0, k] - s.start)
            if s.end < frames:
                full[s.end:] = t[s.end:] + (local[-1, k] - (s.end - 1))
            src = np.clip(t + w * (full - t), 0, frames - 1)
            if np.abs(src - t).max() < 1e-6:
                continue
            joints = LEG_CHAIN_INDEX[k]
            r = matrix_to_6d(sixd_to_matrix(_interp_rows(src_rot[:, joints], src)))   # back onto rotations
            rot[np.ix_(moved, joints)] = r[moved]
            pos[np.ix_(moved, joints - 1)] = _interp_rows(src_pos[:, joints - 1], src)[moved]
            contact[moved, k] = _interp_rows(src_contact[:, k], src)[moved]
    f[:, SLICES["rotations_6d"]] = rot.reshape(frames, -1)
    f[:, SLICES["joint_positions"]] = pos.reshape(frames, -1)
    f[:, SLICES["foot_contacts"]] = contact
    _recompute_leg_velocities(f, fps, changed)
    return f, spans


__all__ = ["EASE_STRIDES", "GaitSpan", "MIN_COHERENCE", "MIN_STRIDES", "MOVING_FROUDE", "TOLERANCE", "gait_spans",
           "leg_height_of", "moving_frames", "pattern_distance", "lock_times", "planted_paws", "rephase"]
