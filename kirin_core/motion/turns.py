"""How far a prompt's turn goes, as an angle the sampler holds the motion to (numpy).

Why: a caption says *that* the animal turns ("trots and turns right"), and the network learned it as a yaw *rate*:
5 s of "turns right" came to 1–4 full revolutions, on our own test split too (a median 3.55× the clip's heading
change; MODEL_CARD.md, "Turns are still too many"). Like the flight clock (:mod:`kirin_core.motion.events`) for a
jump's timing, the turn's size is drawn from a text-conditioned prior fitted on the training captions
(:class:`TurnPrior`: the clip's net heading change in one of :data:`TURN_EDGES`' classes), and every sampling step's
x̂0 is projected onto that size of turn (:func:`turn_projection`), in the direction the network turns: its own
turning scaled to the drawn angle, what is missing spread evenly over the clip as one arc.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, ClassVar

import numpy as np

from .features import SLICES
from .text_prior import BandPrior

# Net heading change classes, degrees (+ = to the animal's left): circles right, about right, right, slightly right,
# straight, slightly left, left, about left, circles left — the bands the training captions word turns by
# (kirin_core.data.captions.measuring: straight under TURN_MIN_DEG, "veers" under SLIGHT_DEG, "turns" under UTURN_DEG,
# "turns around" under CIRCLE_DEG, "circles"), so a class is what a caption can tell apart; a test keeps them equal.
TURN_EDGES = (-300.0, -150.0, -60.0, -25.0, 25.0, 60.0, 150.0, 300.0)
TURN_CLASSES = len(TURN_EDGES) + 1
MAX_SCALE = 2.0            # the network's own turning is scaled by at most this much towards the drawn angle
MIN_OWN_TURN = np.radians(10.0)   # below this net turn the network's turning has no direction to scale


def turn_label(heading_deg: float | np.ndarray) -> np.ndarray:
    """The prior's class of a net heading change in degrees."""
    return TurnPrior.label(heading_deg)


@dataclass
class TurnPrior(BandPrior):
    """p(net heading change class | text): a softmax regression on the mean of a caption's token features, with the
    training clips' heading quartiles of each class (degrees) to draw the angle from."""

    EDGES: ClassVar[tuple[float, ...]] = TURN_EDGES
    NAME: ClassVar[str] = "turn prior"
    SPAN: ClassVar[float] = 720.0

    def draw(self, pooled: np.ndarray | None, rng: np.random.Generator) -> float:
        """One variation's net heading change, radians: a class drawn from the prompt's probabilities, the angle
        uniform between that class's training quartiles."""
        return float(np.radians(self.draw_band(pooled, rng)[1]))


def turn_projection(targets: np.ndarray, fps: float,
                    free: np.ndarray | None = None) -> Callable[[np.ndarray], np.ndarray]:
    """A projection of (K, T, D) denormalised features onto K net heading changes (radians, over the frames the
    decoder integrates, 0…T−2). The size is the drawn one; the direction is the network's own where it turns by at
    least :data:`MIN_OWN_TURN` (it reads left and right from the prompt's words far better than the prior's linear
    fit: the previous shipped model's held-out turns went the asked way in 54 of 57 samples, while turning far too
    much), the drawn one otherwise. The network's turning is then scaled (by at most :data:`MAX_SCALE`) to that
    angle, keeping when and how sharply it turns; a smaller sway is kept with its net turn replaced. What scaling
    leaves is one constant yaw rate over the clip (an even arc).

    ``free`` ((K, T) or (T,) bool; None: every frame) limits all of this to the frames whose yaw is the sample's
    own — a sequence window's frames after the held tail of the window before it: the net turn, the scaling and the
    even arc are over those frames, and the held ones are left as they are."""
    a = np.abs(np.asarray(targets, np.float64).reshape(-1))
    drawn_sign = np.where(np.asarray(targets, np.float64).reshape(-1) < 0, -1.0, 1.0)
    yv = SLICES["root_yaw_velocity"].start
    dt = 1.0 / float(fps)

    def project(feats: np.ndarray) -> np.ndarray:
        f = np.array(feats, dtype=np.float64, copy=True)
        n = f.shape[-2] - 1
        if n < 1:
            return f
        fm = (np.ones(f.shape[:-2] + (n,)) if free is None else
              np.broadcast_to(np.asarray(free, bool)[..., :n], f.shape[:-2] + (n,)).astype(np.float64))
        count = fm.sum(-1)
        w = f[..., :n, yv]                                   # (K, n) rad/s
        own = (w * fm).sum(-1) * dt
        turns = np.abs(own) >= MIN_OWN_TURN
        target = np.where(turns, np.sign(own), drawn_sign) * a
        scale = np.clip(target / np.where(turns, own, 1.0), 0.0, MAX_SCALE)
        mean = (w * fm).sum(-1) / np.maximum(count, 1.0)
        projected = np.where(turns[:, None], w * scale[:, None], w - mean[:, None])
        projected = projected + ((target - (projected * fm).sum(-1) * dt) / (np.maximum(count, 1.0) * dt))[:, None]
        f[..., :n, yv] = np.where(fm > 0, projected, w)
        return f
    return project


__all__ = ["MAX_SCALE", "MIN_OWN_TURN", "TURN_CLASSES", "TURN_EDGES", "TurnPrior", "turn_label", "turn_projection"]
