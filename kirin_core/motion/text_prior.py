"""Softmax regression from a prompt's pooled text feature to a class of the motion (numpy): the one fit behind the
sampling-time priors that draw what a caption says but a regression on frames would average away — when a jump's
apex comes (:class:`kirin_core.motion.events.FlightPrior`), how far a turn goes
(:class:`kirin_core.motion.turns.TurnPrior`) and whether the animal stays where it is
(:class:`kirin_core.motion.stays.StayPrior`); :class:`BandPrior` is the last two's common part (a scalar of the clip
in bands, drawn between a band's training quartiles)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import KirinError


def softmax(z: np.ndarray) -> np.ndarray:
    """Row-wise softmax, stable for large logits."""
    z = z - z.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def fit_softmax(x: np.ndarray, labels: np.ndarray, classes: int, l2: float = 1e-3,
                iters: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """(weight (D, classes), bias (classes,)) fitted on (N, D) features and (N,) integer labels: full-batch Adam on
    the mean cross-entropy + l2·|W|², from zero weights and the log class frequencies (deterministic)."""
    x = np.asarray(x, np.float64)
    y = np.asarray(labels, np.int64)
    if x.ndim != 2 or len(x) != len(y) or len(y) == 0:
        raise KirinError("A text prior needs one pooled caption feature per label.")
    if y.min() < 0 or y.max() >= classes:
        raise KirinError(f"A text prior's labels must be classes 0 to {classes - 1}.")
    onehot = np.eye(classes)[y]
    w, b = np.zeros((x.shape[1], classes)), np.log(onehot.mean(0) + 1e-3)
    mw, vw, mb, vb = (np.zeros_like(w), np.zeros_like(w), np.zeros_like(b), np.zeros_like(b))
    lr, b1, b2 = 0.05, 0.9, 0.999
    for i in range(1, iters + 1):
        p = softmax(x @ w + b)
        gz = (p - onehot) / len(y)
        gw, gb = x.T @ gz + 2 * l2 * w, gz.sum(0)
        mw, vw = b1 * mw + (1 - b1) * gw, b2 * vw + (1 - b2) * gw ** 2
        mb, vb = b1 * mb + (1 - b1) * gb, b2 * vb + (1 - b2) * gb ** 2
        c1, c2 = 1 - b1 ** i, 1 - b2 ** i
        w -= lr * (mw / c1) / (np.sqrt(vw / c2) + 1e-8)
        b -= lr * (mb / c1) / (np.sqrt(vb / c2) + 1e-8)
    return w, b


@dataclass
class BandPrior:
    """p(band of a clip's scalar | text) over the bands :attr:`EDGES` cut: a softmax regression on the mean of a
    caption's token features, with the training clips' quartiles of the scalar in each band to draw a value from."""

    EDGES: ClassVar[tuple[float, ...]] = ()
    NAME: ClassVar[str] = "band prior"
    SPAN: ClassVar[float] = 1e6                 # beyond the outer edges, for a band without training clips

    weight: np.ndarray       # (text_dim, bands)
    bias: np.ndarray         # (bands,)
    marginal: np.ndarray     # (bands,) training band frequencies
    quartiles: np.ndarray    # (bands, 3): q25, q50, q75 of each band's training values

    @classmethod
    def bands(cls) -> int:
        return len(cls.EDGES) + 1

    @classmethod
    def label(cls, value: float | np.ndarray) -> np.ndarray:
        """The band of a value."""
        return np.searchsorted(np.asarray(cls.EDGES), np.asarray(value, np.float64), side="right")

    @classmethod
    def fit(cls, pooled: np.ndarray, values: np.ndarray, l2: float = 1e-5, iters: int = 3000):
        """Fit on (N, text_dim) pooled caption features and (N,) values of their clips. The weak l2 and long fit: on
        `.cache/ds_v4d` with a fifth of its clips held out, a held-out caption's turn band came out right 74 % against
        70 % with the flight prior's 1e-3 / 400 (turning captions 51 against 41 %)."""
        v = np.asarray(values, np.float64)
        if not np.all(np.isfinite(v)):
            raise KirinError(f"The {cls.NAME}'s values must be finite.")
        y = cls.label(v)
        w, b = fit_softmax(pooled, y, cls.bands(), l2=l2, iters=iters)
        bounds = np.r_[-cls.SPAN, cls.EDGES, cls.SPAN]
        q = np.empty((cls.bands(), 3))
        for c in range(cls.bands()):
            vc = v[y == c]
            q[c] = np.percentile(vc, [25, 50, 75]) if len(vc) else np.full(3, 0.5 * (bounds[c] + bounds[c + 1]))
        return cls(weight=w, bias=b, marginal=np.bincount(y, minlength=cls.bands()) / len(y), quartiles=q)

    def probabilities(self, pooled: np.ndarray | None) -> np.ndarray:
        """(bands,) band probabilities for one prompt's pooled text feature (None: no text)."""
        if pooled is None:
            return np.asarray(self.marginal, np.float64)
        return softmax(np.asarray(pooled, np.float64) @ self.weight + self.bias)

    def draw_band(self, pooled: np.ndarray | None, rng: np.random.Generator) -> tuple[int, float]:
        """One variation's band, drawn from the prompt's probabilities, and a value uniform between that band's
        training quartiles."""
        p = self.probabilities(pooled)
        c = int(rng.choice(len(p), p=p / p.sum()))
        lo, _, hi = self.quartiles[c]
        return c, float(lo + (hi - lo) * float(rng.random()))

    def to_dict(self) -> dict:
        return {"weight": np.asarray(self.weight).tolist(), "bias": np.asarray(self.bias).tolist(),
                "marginal": np.asarray(self.marginal).tolist(), "quartiles": np.asarray(self.quartiles).tolist(),
                "edges": list(self.EDGES)}

    @classmethod
    def from_dict(cls, d: dict):
        try:
            w, b, m, q = (np.asarray(d[k], np.float64) for k in ("weight", "bias", "marginal", "quartiles"))
            edges = tuple(float(e) for e in d["edges"])
        except (KeyError, TypeError, ValueError):
            raise KirinError(f"The {cls.NAME}'s settings are incomplete.") from None
        n = cls.bands()
        if edges != tuple(cls.EDGES) or w.ndim != 2 or w.shape[1] != n or b.shape != (n,) or m.shape != (n,) \
                or q.shape != (n, 3) or not np.all(np.isfinite(q)):
            raise KirinError(f"The {cls.NAME}'s settings do not match this Kirin's.")
        return cls(weight=w, bias=b, marginal=m, quartiles=q)


__all__ = ["BandPrior", "fit_softmax", "softmax"]
