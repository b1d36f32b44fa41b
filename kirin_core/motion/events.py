"""The flight clock: where a clip's jumps reach their apex, as a per-frame latent of the motion (numpy).

Why: a caption says *that* the animal jumps, not *when*. Trained with an x0 regression loss, the denoiser answers a
jump prompt with the average over the free take-off time, in which a 0.3-body-length flight half a second long
averages into a low hump: the shipped model without this latent flew in 17 % of its jump samples while the data's
jump clips fly in 98 % (MODEL_CARD.md). Like the gait clock (:mod:`kirin_core.motion.gait_phase`) for the stride's
timing, the flight clock takes the jump's timing out of the regression: training reads it from the data
(:func:`flight_apexes`), sampling draws it from a text-conditioned prior (:class:`FlightPrior`, fitted on the
training captions), so given the text and the clock the jump is nearly determined.

A flight (the jump probe's criterion, :func:`flight_frames`): the pelvis more than :data:`FLIGHT_RISE` body lengths
above its median height over the clip and all four paws more than :data:`FLIGHT_LIFT` above theirs. Flight runs
closer than :data:`MERGE_GAP` frames are one jump; its apex is the frame of its highest pelvis. The per-frame signal
is a Gaussian bump of :data:`APEX_SIGMA` frames at each apex (:func:`flight_signal`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..body.model import body_length
from ..errors import KirinError
from .features import FOOT_INDICES, SLICES
from .text_prior import fit_softmax, softmax

FLIGHT_RISE = 0.1          # body lengths of pelvis above its clip median
FLIGHT_LIFT = 0.05         # body lengths of every paw above its clip median
MERGE_GAP = 6              # frames: flight runs this close are one jump
APEX_SIGMA = 3.0           # frames: width of the bump at an apex
PRIOR_BINS = 8             # apex-time bins (fractions of the clip) of the prior


def flight_frames(root_height: np.ndarray, paw_heights: np.ndarray, body_length: float) -> tuple[np.ndarray,
                                                                                                 np.ndarray]:
    """(T,) pelvis rise above its median in body lengths and (T,) bool flight frames from the (T,) root height and
    (T, 4) paw heights (m) of one clip: the jump probe's criterion and the training clock's."""
    h = np.asarray(root_height, np.float64)
    paws = np.asarray(paw_heights, np.float64)
    bl = max(float(body_length), 1e-9)
    rise = (h - np.median(h)) / bl
    lift = (paws - np.median(paws, axis=0)).min(axis=1) / bl
    return rise, (rise > FLIGHT_RISE) & (lift > FLIGHT_LIFT)


def flight_apexes(rise: np.ndarray, flight: np.ndarray) -> np.ndarray:
    """Apex frames (int64, increasing) of a clip's jumps: flight runs closer than MERGE_GAP frames merged, each
    jump's apex at its highest pelvis."""
    idx = np.flatnonzero(np.asarray(flight, bool))
    if idx.size == 0:
        return np.zeros(0, np.int64)
    cut = np.flatnonzero(np.diff(idx) > MERGE_GAP)
    starts = np.r_[idx[0], idx[cut + 1]]
    ends = np.r_[idx[cut], idx[-1]]
    rise = np.asarray(rise, np.float64)
    return np.array([a + int(np.argmax(rise[a:b + 1])) for a, b in zip(starts, ends)], np.int64)


def feature_flight(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`flight_frames` of one clip from its (T, D) denormalised motion features (root height and the
    root-relative paw heights of the joint-position block; body length = its median Mouth–Tail1 distance)."""
    f = np.asarray(features, np.float64)
    pos = np.concatenate([np.zeros((len(f), 1, 3)), f[:, SLICES["joint_positions"]].reshape(len(f), -1, 3)], axis=1)
    h = f[:, SLICES["root_height"].start]
    return flight_frames(h, h[:, None] + pos[:, FOOT_INDICES, 2], float(np.median(body_length(pos))))


def feature_apexes(features: np.ndarray) -> np.ndarray:
    """Jump apex frames of one clip from its (T, D) denormalised motion features (:func:`feature_flight`)."""
    return flight_apexes(*feature_flight(features))


def flight_signal(apexes: np.ndarray, frames: int) -> np.ndarray:
    """(frames,) float32 sum of Gaussian bumps (σ = APEX_SIGMA frames, peak 1) at the apex frames, clipped to 1."""
    f = np.arange(int(frames), dtype=np.float64)[:, None]
    a = np.asarray(apexes, np.float64).reshape(1, -1)
    if a.size == 0:
        return np.zeros(int(frames), np.float32)
    return np.minimum(np.exp(-0.5 * ((f - a) / APEX_SIGMA) ** 2).sum(axis=1), 1.0).astype(np.float32)


def prior_label(apexes: np.ndarray, frames: int) -> int:
    """The prior's class of a clip: 0 = no jump, 1 + k = its first apex in time bin k of PRIOR_BINS."""
    if len(apexes) == 0:
        return 0
    return 1 + min(int(float(apexes[0]) / max(int(frames), 1) * PRIOR_BINS), PRIOR_BINS - 1)


@dataclass
class FlightPrior:
    """p(no jump | text) and p(apex in time bin k | text): a softmax regression on the mean of a caption's token
    features (1 + PRIOR_BINS classes), with the class frequencies for a prompt without text."""

    weight: np.ndarray       # (text_dim, 1 + PRIOR_BINS)
    bias: np.ndarray         # (1 + PRIOR_BINS,)
    marginal: np.ndarray     # (1 + PRIOR_BINS,) training class frequencies

    @classmethod
    def fit(cls, pooled: np.ndarray, labels: np.ndarray, l2: float = 1e-3, iters: int = 400) -> "FlightPrior":
        """Fit on (N, text_dim) pooled caption features and (N,) class labels (full-batch Adam on the mean
        cross-entropy + l2·|W|²; deterministic)."""
        y = np.asarray(labels, np.int64)
        w, b = fit_softmax(pooled, y, 1 + PRIOR_BINS, l2=l2, iters=iters)
        return cls(weight=w, bias=b, marginal=np.bincount(y, minlength=1 + PRIOR_BINS) / max(len(y), 1))

    def probabilities(self, pooled: np.ndarray | None) -> np.ndarray:
        """(1 + PRIOR_BINS,) class probabilities for one prompt's pooled text feature (None: no text)."""
        if pooled is None:
            return np.asarray(self.marginal, np.float64)
        return softmax(np.asarray(pooled, np.float64) @ self.weight + self.bias)

    def draw(self, pooled: np.ndarray | None, frames: int, rng: np.random.Generator) -> np.ndarray:
        """Apex frames of one variation: none, or one apex uniform in a drawn time bin (kept 4 frames from the
        clip's ends, where a jump can still take off and land)."""
        p = self.probabilities(pooled)
        c = int(rng.choice(len(p), p=p / p.sum()))
        u = float(rng.random())
        if c == 0:
            return np.zeros(0, np.int64)
        frac = (c - 1 + u) / PRIOR_BINS
        return np.array([int(np.clip(round(frac * frames), 4, max(frames - 5, 4)))], np.int64)

    def to_dict(self) -> dict:
        return {"weight": np.asarray(self.weight).tolist(), "bias": np.asarray(self.bias).tolist(),
                "marginal": np.asarray(self.marginal).tolist(), "bins": PRIOR_BINS}

    @classmethod
    def from_dict(cls, d: dict) -> "FlightPrior":
        try:
            w, b, m = (np.asarray(d[k], np.float64) for k in ("weight", "bias", "marginal"))
        except (KeyError, TypeError, ValueError):
            raise KirinError("The flight prior's settings are incomplete.") from None
        if int(d.get("bins", -1)) != PRIOR_BINS or w.ndim != 2 or w.shape[1] != 1 + PRIOR_BINS \
                or b.shape != (1 + PRIOR_BINS,) or m.shape != (1 + PRIOR_BINS,):
            raise KirinError("The flight prior's settings do not match this Kirin's.")
        return cls(weight=w, bias=b, marginal=m)


__all__ = ["APEX_SIGMA", "FLIGHT_LIFT", "FLIGHT_RISE", "FlightPrior", "feature_apexes", "feature_flight",
           "MERGE_GAP", "PRIOR_BINS", "flight_apexes", "flight_frames", "flight_signal", "prior_label"]
