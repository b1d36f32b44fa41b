"""The gait clock: a per-frame stride phase read from a paw's ground contacts, and its prediction from speed (numpy).

Why: a walk or trot is a periodic pattern whose timing — the phase at frame 0 and the stride frequency — no caption
says. A denoiser trained with an x0 regression loss answers, at high noise, with the average over that free timing:
legs at their mean pose, the body gliding; sampling from noise then has to break the symmetry by itself, which a
small, briefly trained model does not do (MODEL_CARD.md, "why it skates"). Giving the network the clock as an input,
the way phase-functioned controllers do (Holden et al. 2017; Starke et al. 2022), takes the free timing out of the
regression: given the text and the clock the gait is nearly determined. (The phase at frame 0 alone is not enough:
over a 9-frame median stride with varying frequency it tells the paw's place for half a stride only — measured R² of
the front paw's fore–aft position 0.37 at frame 0, 0.00 at frame 10; with the per-frame clock the median per-clip R²
is 0.76.)

Training: the clock of a clip comes from its data (:func:`phase_clock`). Sampling: it is drawn — a uniform phase at
frame 0 — and advanced by a stride frequency predicted from the speed the model is generating
(:class:`StrideModel`, fitted on the training data in dimensionless form: frequency·√(leg/g) against the Froude
speed v/√(g·leg), Alexander & Jayes 1983), so the legs cycle at the rate the data's animals do at that speed.

Clock definition: touch-downs are the frames where the reference paw (LFoot, the first of ``FOOT_JOINTS``) goes from
swing to contact; between two touch-downs whose interval is a plausible stride (:data:`MIN_STRIDE_S` …
:data:`MAX_STRIDE_S`) the phase runs linearly from 0 to 1; the first and last strides are extended by at most one
stride before and after. Other frames — standing, sitting, lying — have no phase (NaN).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..body.legs import LEG_CHAINS, chain_lengths
from ..errors import KirinError

MIN_STRIDE_S = 0.15
MAX_STRIDE_S = 3.0
GRAVITY = 9.81
FRONT_LEG = LEG_CHAINS[0]                       # the front-left leg, shoulder → paw


def touchdowns(contact: np.ndarray) -> np.ndarray:
    """Frame indices where a (T,) boolean contact signal switches from False to True."""
    c = np.asarray(contact, dtype=bool)
    if c.size < 2:
        return np.zeros(0, dtype=np.int64)
    return (np.flatnonzero(c[1:] & ~c[:-1]) + 1).astype(np.int64)


def phase_clock(contact: np.ndarray, fps: float) -> np.ndarray:
    """(T,) stride phase in cycles [0, 1) of each frame from the reference paw's (T,) contacts; NaN off-gait."""
    c = np.asarray(contact, dtype=bool)
    n = c.size
    out = np.full(n, np.nan)
    td = touchdowns(c)
    strides = np.diff(td)
    valid = (strides >= MIN_STRIDE_S * fps) & (strides <= MAX_STRIDE_S * fps)
    for i in np.flatnonzero(valid):
        a, b = int(td[i]), int(td[i + 1])
        s = b - a
        idx = np.arange(a, b)
        out[idx] = (idx - a) / s
        if i == 0 or not valid[i - 1]:                      # a run's first stride, extended back
            back = np.arange(max(a - s, 0), a)
            out[back] = np.mod((back - a) / s, 1.0)
        if i == len(valid) - 1 or not valid[i + 1]:         # and its last stride, forward
            fwd = np.arange(b, min(b + s, n))
            out[fwd] = (fwd - b) / s
    return out


def phase_features(phase: np.ndarray) -> np.ndarray:
    """(...,) phases in cycles → (..., 2) (cos 2πφ, sin 2πφ), the network's clock input; NaN phases give (0, 0)."""
    p = np.asarray(phase, dtype=np.float64)
    a = 2.0 * np.pi * np.nan_to_num(p)
    out = np.stack([np.cos(a), np.sin(a)], axis=-1)
    out[np.isnan(p)] = 0.0
    return out


def front_leg_length(joint_positions: np.ndarray) -> float:
    """Median over frames of the front-left leg's chain length (shoulder → paw) from (T, 34, 3) root-relative joint
    positions (joints 1…34, the feature block's order)."""
    p = np.asarray(joint_positions, dtype=np.float64)
    full = np.concatenate([np.zeros_like(p[:, :1]), p], axis=1)          # the root back in front: (T, 35, 3)
    return float(np.median(chain_lengths(full, [LEG_CHAINS.index(FRONT_LEG)])[:, 0]))


@dataclass
class StrideModel:
    """Dimensionless stride frequency f·√(L/g) as a function of log Froude speed (binned medians, interpolated)."""

    log_froude: np.ndarray        # (K,) bin centres of log(v / √(g L))
    log_freq: np.ndarray          # (K,) median log(f √(L/g)) in each bin
    min_froude: float             # below this speed the animal is not in a gait (no clock)

    def frequency(self, speed: np.ndarray, leg: float) -> np.ndarray:
        """Strides per second at ``speed`` (m/s, any sign) for a front leg of ``leg`` metres."""
        leg = max(float(leg), 1e-3)
        fr = np.log(np.maximum(np.abs(np.asarray(speed, np.float64)), 1e-6) / np.sqrt(GRAVITY * leg))
        return np.exp(np.interp(fr, self.log_froude, self.log_freq)) / np.sqrt(leg / GRAVITY)

    def moving(self, speed: np.ndarray, leg: float) -> np.ndarray:
        return np.abs(np.asarray(speed, np.float64)) / np.sqrt(GRAVITY * max(float(leg), 1e-3)) >= self.min_froude

    def to_dict(self) -> dict:
        return {"log_froude": [float(v) for v in self.log_froude], "log_freq": [float(v) for v in self.log_freq],
                "min_froude": float(self.min_froude)}

    @classmethod
    def from_dict(cls, d: dict) -> "StrideModel":
        try:
            m = cls(np.asarray(d["log_froude"], np.float64), np.asarray(d["log_freq"], np.float64),
                    float(d["min_froude"]))
        except (KeyError, TypeError, ValueError):
            raise KirinError("The model's gait clock settings are incomplete.") from None
        if m.log_froude.ndim != 1 or m.log_froude.shape != m.log_freq.shape or len(m.log_froude) < 2:
            raise KirinError("The model's gait clock settings are malformed.")
        return m

    @classmethod
    def fit(cls, strides: np.ndarray, bins: int = 12) -> "StrideModel":
        """From (N, 3) strides (frequency Hz, mean |speed| m/s, leg m), e.g. :func:`clip_strides` of the data."""
        s = np.asarray(strides, np.float64).reshape(-1, 3)
        s = s[(s[:, 1] > 1e-3) & (s[:, 2] > 1e-3)]
        if len(s) < 2 * bins:
            raise KirinError(f"Too few strides ({len(s)}) to fit the gait clock.")
        fr = np.log(s[:, 1] / np.sqrt(GRAVITY * s[:, 2]))
        lf = np.log(s[:, 0] * np.sqrt(s[:, 2] / GRAVITY))
        edges = np.quantile(fr, np.linspace(0, 1, bins + 1))
        which = np.clip(np.searchsorted(edges, fr, side="right") - 1, 0, bins - 1)
        full = [k for k in range(bins) if np.any(which == k)]        # tied quantiles can leave a bin empty
        centres = np.array([np.median(fr[which == k]) for k in full])
        freqs = np.array([np.median(lf[which == k]) for k in full])
        if len(full) < 2 or np.any(np.diff(centres) <= 0):
            centres, uniq = np.unique(centres, return_index=True)
            freqs = freqs[uniq]
        if len(centres) < 2:
            raise KirinError("The strides' speeds are all alike; the gait clock cannot be fitted.")
        return cls(centres, freqs, float(np.exp(np.quantile(fr, 0.02))))


def clip_strides(features: np.ndarray, fps: float, contact_index: int, velocity_index: int,
                 positions: slice) -> np.ndarray:
    """(N, 3) strides of one clip's denormalised (T, D) features: frequency (Hz), mean |forward speed| (m/s) over the
    stride, and the front leg length (m)."""
    f = np.asarray(features, np.float64)
    td = touchdowns(f[:, contact_index] > 0.5)
    leg = front_leg_length(f[:, positions].reshape(len(f), -1, 3))
    out = []
    for a, b in zip(td[:-1], td[1:]):
        if MIN_STRIDE_S * fps <= b - a <= MAX_STRIDE_S * fps:
            out.append((fps / (b - a), float(np.abs(f[a:b, velocity_index].mean())), leg))
    return np.asarray(out, np.float64).reshape(-1, 3)


# Individuals of one species differ in stride frequency at the same speed (Heglund & Taylor 1988): the synthesiser
# draws each animal's rate from this (kirin_core.data.synth.individual), and sampling draws each variation's.
STRIDE_RATE_SD = 0.05
STRIDE_RATE_RANGE = (0.88, 1.12)


def draw_stride_rate(rng: np.random.Generator) -> float:
    """One individual's stride rate (× the species' frequency at a speed): normal, SD :data:`STRIDE_RATE_SD`,
    clipped to :data:`STRIDE_RATE_RANGE`."""
    return float(np.clip(rng.normal(1.0, STRIDE_RATE_SD), *STRIDE_RATE_RANGE))


def predicted_clock(speed: np.ndarray, leg: float, phase0: float, model: StrideModel, fps: float,
                    smooth_s: float = 0.5, rate: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The sampling-time clock: (T,) phases (cycles) starting at ``phase0`` and advanced by the stride frequency of the
    (smoothed) forward speed times the individual's ``rate``, and (T,) flags (1 where the animal moves fast enough to
    be in a gait)."""
    v = np.asarray(speed, np.float64)
    k = max(int(round(smooth_s * fps)), 1)
    if len(v) > k:
        pad = np.pad(v, (k // 2, k - 1 - k // 2), mode="edge")
        v = np.convolve(pad, np.ones(k) / k, mode="valid")
    freq = model.frequency(v, leg) * float(rate)
    phase = phase0 + np.concatenate([[0.0], np.cumsum(freq[:-1]) / fps])
    return np.mod(phase, 1.0), model.moving(v, leg).astype(np.float64)


__all__ = ["FRONT_LEG", "MAX_STRIDE_S", "MIN_STRIDE_S", "STRIDE_RATE_RANGE", "STRIDE_RATE_SD", "StrideModel",
           "clip_strides", "draw_stride_rate", "front_leg_length", "phase_clock", "phase_features", "predicted_clock",
           "touchdowns"]
