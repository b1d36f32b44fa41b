"""Whether a prompt keeps the animal where it is, and the projection that keeps it there (numpy).

Why: other people's words for standing still ("stays put", "idles in place") came out as a slow drift backwards or a
walk (held-out "stand still" 62 %, MODEL_CARD.md "Fifth round"), though every clip of ours that only stands, sits,
lies, grazes, looks, wags, scratches or shakes keeps its root within a hundredth of a leg length of where it began
(`.cache/ds_v4d`: the median 0, the 75th percentile 0.01 leg lengths of path). As for a turn's angle
(:mod:`kirin_core.motion.turns`), a text-conditioned prior fitted on the training captions (:class:`StayPrior`: the
clip's root path length in leg lengths, under or over :data:`STAY_LEGS`) says whether the prompt stays, and where it
does with confidence, the sampling steps' x̂0 have their ground velocity scaled so the root's whole path is at most
the drawn length (:func:`stay_projection`): what moves in place (a sway, the hips going back as it sits) keeps its
shape.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, ClassVar

import numpy as np

from .features import SLICES
from .gait_phase import front_leg_length
from .text_prior import BandPrior

STAY_LEGS = 0.5              # a clip whose root travels less than this many leg lengths in all stays where it is
MIN_STAY_PATH = 0.05         # leg lengths of path a staying variation may keep at least (a sway is not removed)
# Only a confident prior holds the animal in place: its linear fit on pooled tokens gives "A fox backs up slowly."
# p(stay) 0.71 ("slowly" goes with standing behaviours in our captions) while "A dog stands still.", "A horse
# grazes.", "A deer lies down." get 1.00 and "A cat sits down." 0.88 (sits keep their own small path anyway).
STAY_CONFIDENCE = 0.9


def root_path_legs(feats: np.ndarray, fps: float) -> float:
    """The length of the root's ground path over (T, D) denormalised features, in front-leg lengths."""
    v = np.asarray(feats, np.float64)[:-1, SLICES["root_velocity"]]
    pos = np.asarray(feats, np.float64)[:, SLICES["joint_positions"]].reshape(len(feats), -1, 3)
    return float(np.linalg.norm(v, axis=1).sum() / float(fps) / max(front_leg_length(pos), 1e-6))


@dataclass
class StayPrior(BandPrior):
    """p(the animal stays where it is | text): two bands of the clip's root path in leg lengths."""

    EDGES: ClassVar[tuple[float, ...]] = (STAY_LEGS,)
    NAME: ClassVar[str] = "stay prior"

    def draw(self, pooled: np.ndarray | None, rng: np.random.Generator) -> float:
        """One variation's longest root path in leg lengths: where the prompt stays with at least
        :data:`STAY_CONFIDENCE`, drawn between the staying band's training quartiles (at least
        :data:`MIN_STAY_PATH`); infinity otherwise (and without text)."""
        lo, _, hi = self.quartiles[0]
        value = lo + (hi - lo) * float(rng.random())         # drawn always, so the stream does not depend on p
        if pooled is None or self.probabilities(pooled)[0] < STAY_CONFIDENCE:
            return float("inf")
        return max(value, MIN_STAY_PATH)


def stay_projection(max_path_legs: np.ndarray, fps: float,
                    free: np.ndarray | None = None) -> Callable[[np.ndarray], np.ndarray]:
    """A projection of (K, T, D) denormalised features: each variation's root ground velocity scaled down so its
    path is at most ``max_path_legs[k]`` of its own front-leg length (infinity: untouched); with ``free`` ((K, T) or
    (T,) bool) the path and the scaling are over those frames only (the held ones are left as they are)."""
    cap = np.asarray(max_path_legs, np.float64).reshape(-1)
    sv = SLICES["root_velocity"]

    def project(feats: np.ndarray) -> np.ndarray:
        f = np.array(feats, dtype=np.float64, copy=True)
        fm = np.ones(f.shape[:-1], bool) if free is None else np.broadcast_to(np.asarray(free, bool), f.shape[:-1])
        for k in np.flatnonzero(np.isfinite(cap)):
            rows = np.flatnonzero(fm[k])
            if len(rows) < 2:
                continue
            path = root_path_legs(f[k, rows], fps)
            if path > cap[k]:
                f[k, rows, sv] *= cap[k] / path
        return f
    return project


__all__ = ["MIN_STAY_PATH", "STAY_CONFIDENCE", "STAY_LEGS", "StayPrior", "root_path_legs", "stay_projection"]
