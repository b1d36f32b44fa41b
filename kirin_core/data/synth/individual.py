"""The individual: what differs between two animals of one species doing the same thing, and what the kind of animal
sets for the trunk, head and tail. Each rule cites where it comes from.

* Stride rate varies between individuals at one speed (Heglund & Taylor 1988 report species means with spreads of
  several percent): a factor drawn per clip, sd 5 %, within ±12 %.
* Backs: carnivores and small mammals flex and extend the spine strongly in asymmetrical gaits (tens of degrees;
  Schilling & Hackert 2006), ungulates keep a stiff back (a few degrees; Faber et al. 2000, 2001). The gait table's
  ``spine_flex`` is scaled by :data:`BACK_FLEX`.
* Head: walking ungulates nod twice a stride (Buchner et al. 1996: the head of a sound horse moves up and down twice
  per stride by several centimetres); carnivores' heads move less.
* Tail: dogs' tails swing with the stride, sideways at a walk and up and down at a trot and gallop (Wada, Hori &
  Tokuriki 1993).
The draws use their own random stream (seeded from the clip's seed), so a program's behaviours draw the same as
before and only the individual differs.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...motion.gait_phase import draw_stride_rate

FLEXIBLE = frozenset({"dog", "wolf", "fox", "husky", "shiba_inu", "cat", "cougar", "leopard", "panther", "tiger",
                      "racoon", "rabbit", "bear"})
STIFF = frozenset({"horse", "zebra", "deer", "moose", "cow", "goat", "sheep", "pig", "boar", "alpaca", "elephant",
                   "hippo", "rhino"})
# spine flexion scale for (symmetrical gaits, asymmetrical gaits)
BACK_FLEX = {"flexible": (1.0, 2.0), "stiff": (1.0, 0.7), "": (1.0, 1.0)}
# head-nod amplitude (rad of neck pitch) in symmetrical gaits, twice a stride
NOD = {"flexible": 0.045, "stiff": 0.08, "": 0.05}
ASYMMETRICAL = frozenset({"canter", "transverse_gallop", "rotary_gallop", "bound", "pronk"})


def back_kind(category: str) -> str:
    """'flexible', 'stiff' or '' (unknown) for a category."""
    c = (category or "").lower()
    return "flexible" if c in FLEXIBLE else "stiff" if c in STIFF else ""


@dataclass(frozen=True)
class Individual:
    stride_rate: float = 1.0       # × the species' stride frequency at a speed
    spine: float = 1.0             # × spine flexion amplitude
    nod: float = 1.0               # × head nod
    tail: float = 1.0              # × tail swing
    tail_phase: float = 0.0        # radians: when in the stride the tail swings

    @classmethod
    def draw(cls, seed: int) -> "Individual":
        rng = np.random.default_rng([int(seed) & 0x7FFFFFFF, 0x1D1])
        return cls(stride_rate=draw_stride_rate(rng),
                   spine=float(rng.uniform(0.85, 1.15)), nod=float(rng.uniform(0.8, 1.2)),
                   tail=float(rng.uniform(0.8, 1.25)), tail_phase=float(rng.uniform(-0.4, 0.4)))


__all__ = ["ASYMMETRICAL", "BACK_FLEX", "FLEXIBLE", "Individual", "NOD", "STIFF", "back_kind"]
