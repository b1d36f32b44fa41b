"""A living trunk, head and tail in generated locomotion: the body's stride-locked motion topped up to our data's
where the network damped it (numpy).

Why (issue #17, "the body is a plank"): in a gait the spine flexes and bends, the head nods and the tail swings once
or twice a stride. Our synthesiser draws all of it (:func:`kirin_core.data.synth.rhythm.stride_rhythm`; the
amplitudes from the literature cited in :mod:`kirin_core.data.synth.individual`), but after the per-dimension
normalisation these are tenths of a unit beside the large behaviours (a grazing neck pitches a radian), and the
network damps them: on ``kirin eval realism --seeds 8`` its dog's and cat's trots flex the spine 0.8–1.2° a stride
against the data's 2.4–3.4°, a walking horse's head moves 0.012 of its body length against the data's 0.045, and a
trotting cat's tail 16° where a tail swings 20° or more. Weighing those rotations up in training did not undamp them
(MODEL_CARD, "Tenth round").

What it does, per steady locomotion span (:func:`kirin_core.motion.footfall.gait_spans`, the same reading of the
legs the footfall phasing uses): the stride phase is the left hind's swing phase, referenced to its mid-stance as
the synthesiser's is; the gait is the nearest footfall pattern of :data:`kirin_core.data.synth.gaits.GAITS`; the
target is the synthesiser's formula for that gait, speed and kind of back. Then for each channel (the spine's summed
pitch and yaw, the neck's pitch, each tail joint's pitch and yaw, as the synthesiser's ZXY Euler angles) and each of
the first two stride harmonics, where the motion's own component is smaller than the target's it is scaled up to
the target's size — keeping its timing in the stride where it has one, the data's timing where it has almost none;
a component already as large is left. So the layer adds nothing where the network moves enough, and applying it
twice changes nothing more. It eases in and out over half a stride at a span's inner ends, leaves frames inpainting
holds, and moves only rotations: the joint-position block (where the paws go, which the foot lock holds) is left.
"""
from __future__ import annotations

import numpy as np

from ..body.model import template_rest_joints
from ..body.rotations import euler_to_matrix, matrix_to_6d, matrix_to_euler, sixd_to_matrix
from ..body.skeleton import JOINT_INDEX, NUM_JOINTS
from ..data.synth.gaits import GAITS
from ..data.synth.individual import ASYMMETRICAL, Individual
from ..data.synth.rhythm import stride_rhythm
from .features import SLICES
from .footfall import EASE_STRIDES, GaitSpan, gait_spans, pattern_distance, planted_paws
from .generated import rest_from_features

SPINE = [JOINT_INDEX[n] for n in ("pelvis0", "spine", "spine0", "spine1", "spine2", "spine3")]
NECK = JOINT_INDEX["Neck"]
TAIL = [JOINT_INDEX[f"Tail{i}"] for i in range(1, 8)]
HARMONICS = (1, 2)          # stride harmonics topped up (the head nods and a trotting trunk bobs twice a stride)
OWN_TIMING = 0.25           # a component at least this share of the target's size keeps its own timing
_X, _Z = 1, 0               # ZXY Euler: (about z, about x, about y)
_LH = 2


def _patterns() -> dict[str, np.ndarray]:
    """Each gait's touch-down phases after the left hind's (LF, RF, LH, RH)."""
    out = {}
    for name, g in GAITS.items():
        off = np.asarray(g.offsets, np.float64)
        out[name] = np.mod(off - off[_LH], 1.0)
    return out


PATTERNS = _patterns()


def nearest_gait(phases: np.ndarray) -> str:
    """The gait of :data:`GAITS` whose footfall pattern (either lead) is nearest ``phases``."""
    return min(PATTERNS, key=lambda k: pattern_distance(phases, PATTERNS[k]))


def _stride_phase(span: GaitSpan, planted: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(ψ, touch): the span's stride phase from the left hind's mid-stance and from its touch-down, radians."""
    touch = span.theta[:, _LH] - span.landing[_LH]
    duty = GAITS["walk"].duty
    if planted is not None:
        duty = float(np.clip(np.asarray(planted, bool)[span.start:span.end, _LH].mean(), 0.1, 0.9))
    return touch - np.pi * duty, touch


def span_targets(span: GaitSpan, back: str, planted: np.ndarray | None = None,
                 ind: Individual | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(ψ, the synthesiser's stride-locked channels over the span) for its nearest gait, speed and ``back``."""
    name = nearest_gait(span.phases)
    g = GAITS[name]
    psi, touch = _stride_phase(span, planted)
    n = len(psi)
    amp = float(np.clip(np.sqrt(max(span.froude, 0.0) / g.froude[0]), 0.0, 1.0))
    full = lambda v: np.full(n, float(v))      # noqa: E731
    rr = stride_rhythm(psi, touch, full(amp), full(g.bob_harmonic), full(g.spine_flex), full(g.tail_swing),
                       full(name in ASYMMETRICAL), full(name in ("walk", "pace")), back, ind or Individual())
    return psi, rr


def _component(x: np.ndarray, psi: np.ndarray, h: int, w: np.ndarray) -> complex:
    """The complex amplitude of harmonic ``h`` of the stride phase in signal ``x`` (weighted, mean removed):
    x ≈ Re(c·e^{ihψ})."""
    xc = x - np.sum(w * x) / np.sum(w)
    return complex(2.0 * np.sum(w * xc * np.exp(-1j * h * psi)) / np.sum(w))


def top_up(own: np.ndarray, target: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """(n,) what to add to ``own`` so each of its first two stride harmonics is at least the target's size."""
    w = np.hanning(len(psi) + 2)[1:-1]
    add = np.zeros(len(psi))
    for h in HARMONICS:
        c, ct = _component(own, psi, h, w), _component(target, psi, h, w)
        if abs(c) >= abs(ct) or abs(ct) < 1e-6:
            continue
        goal = ct if abs(c) < OWN_TIMING * abs(ct) else abs(ct) * c / abs(c)
        add += np.real((goal - c) * np.exp(1j * h * psi))
    return add


def _ease(span: GaitSpan, frames: int) -> np.ndarray:
    """(n,) 1 inside the span, easing to 0 over half a stride at its inner ends (not at the clip's ends)."""
    n = span.end - span.start
    k = max(int(round(EASE_STRIDES * span.period)), 1)
    ramp = np.ones(n)
    r = 0.5 - 0.5 * np.cos(np.pi * np.clip((np.arange(n) + 0.5) / k, 0.0, 1.0))
    if span.start > 0:
        ramp = np.minimum(ramp, r)
    if span.end < frames:
        ramp = np.minimum(ramp, r[::-1])
    return ramp


def restore_rhythm(features: np.ndarray, fps: float, back: str = "", held: np.ndarray | None = None,
                   planted: np.ndarray | None = None) -> np.ndarray:
    """(T, D) denormalised features with the trunk's, neck's and tail's stride-locked motion topped up to the
    data's over every steady gait span (module docstring). ``back``: 'flexible', 'stiff' or '' (unknown);
    ``held`` ((T,) 0…1): how much inpainting holds each frame (kept); ``planted`` ((T, 4) bool, default read as the
    foot lock will)."""
    f = np.array(features, dtype=np.float64, copy=True)
    frames = len(f)
    if planted is None:
        planted = planted_paws(f, rest_from_features(f, template_rest_joints(None)))
    spans = [s for s in gait_spans(f, fps, planted) if s.steady]
    if not spans:
        return f
    rot_block = f[:, SLICES["rotations_6d"]].reshape(frames, NUM_JOINTS, 6)
    eul = matrix_to_euler(sixd_to_matrix(rot_block), "ZXY")          # (T, 35, 3)
    new = eul.copy()
    free = np.ones(frames) if held is None else 1.0 - np.clip(np.asarray(held, np.float64), 0.0, 1.0)
    for span in spans:
        sl = slice(span.start, span.end)
        psi, rr = span_targets(span, back, planted)
        ease = _ease(span, frames) * free[sl]
        spine_x = top_up(eul[sl][:, SPINE, _X].sum(1), -rr["spine_pitch"], psi)
        spine_z = top_up(eul[sl][:, SPINE, _Z].sum(1), rr["spine_yaw"], psi)
        new[sl, SPINE, _X] += (ease * spine_x / len(SPINE))[:, None]
        new[sl, SPINE, _Z] += (ease * spine_z / len(SPINE))[:, None]
        new[sl, NECK, _X] += ease * top_up(eul[sl, NECK, _X], -rr["neck_pitch"], psi)
        for i, j in enumerate(TAIL):
            new[sl, j, _X] += ease * top_up(eul[sl, j, _X], rr["tail_pitch"][:, i], psi)
            new[sl, j, _Z] += ease * top_up(eul[sl, j, _Z], rr["tail_yaw"][:, i], psi)
    joints = SPINE + [NECK] + TAIL
    changed = np.any(new[:, joints] != eul[:, joints], axis=-1)         # (T, joints): rows the layer moved
    if not changed.any():
        return f
    part = rot_block[:, joints].copy()
    part[changed] = matrix_to_6d(euler_to_matrix(new[:, joints][changed], "ZXY"))
    rot_block = rot_block.copy()
    rot_block[:, joints] = part
    f[:, SLICES["rotations_6d"]] = rot_block.reshape(frames, -1)
    return f


def restore_draws(features: np.ndarray, fps: float, back: str = "", held: np.ndarray | None = None) -> np.ndarray:
    """(R, T, D) draws, each through :func:`restore_rhythm`."""
    return np.stack([restore_rhythm(g, fps, back, held) for g in np.asarray(features, np.float64)])


__all__ = ["HARMONICS", "OWN_TIMING", "PATTERNS", "nearest_gait", "restore_draws", "restore_rhythm", "span_targets",
           "top_up"]
