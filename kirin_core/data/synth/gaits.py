"""Gaits: footfall patterns, duty factors and Froude-number speeds.

Phases are fractions of a stride cycle; ``offsets`` give each foot's touch-down phase in FOOT_JOINTS order
(LF, RF, LH, RH). The patterns (Hildebrand's gait diagrams):

* walk — 4-beat lateral sequence LH → LF → RH → RF, a quarter cycle apart, duty ≈ 0.65;
* trot — diagonal pairs (LF+RH, RF+LH) in phase, the pairs half a cycle apart, duty ≈ 0.45;
* pace — lateral pairs (LF+LH, RF+RH) in phase, half a cycle apart, duty ≈ 0.5;
* canter — 3-beat: trailing hind, then the diagonal pair (leading hind + trailing fore), then the leading fore;
* transverse gallop — hind pair then fore pair, the leading fore on the same side as the leading hind;
* rotary gallop — the leading fore on the opposite side (the feet land in a circular order);
* bound — the two hinds together, then the two fores; pronk — all four together.

Leads are written for the right lead; :func:`pattern` mirrors them for the left lead (swap L and R). Speeds follow
dynamic similarity: ``v = √(Fr · g · L)`` with L the leg length and Fr in the gait's range; relative stride length
``λ/L = 2.3 · Fr^0.3`` (Alexander 1984), capped so the stance sweep stays within the leg's reach.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import KirinError

G = 9.81


@dataclass(frozen=True)
class Gait:
    name: str
    offsets: tuple[float, float, float, float]     # touch-down phase per foot (LF, RF, LH, RH), right lead
    duty: float                                    # fraction of the cycle each foot is on the ground
    froude: tuple[float, float]                    # Froude-number range of the gait
    bob_harmonic: int                              # vertical oscillations of the trunk per cycle
    bob: float                                     # trunk bob amplitude, fraction of leg length
    step_height: float                             # swing clearance, fraction of leg length
    spine_flex: float                              # sagittal spine flexion amplitude, radians
    tail_swing: float                              # vertical tail swing at the stride rate, radians summed over the tail
    lead: bool = False                             # has a lead (canter, gallops)
    verb: str = ""                                 # caption verb ("trots")


GAITS: dict[str, Gait] = {g.name: g for g in (
    Gait("walk", (0.25, 0.75, 0.0, 0.5), 0.65, (0.06, 0.3), 2, 0.012, 0.10, 0.035, 0.3, verb="walks"),
    Gait("trot", (0.0, 0.5, 0.5, 0.0), 0.45, (0.45, 1.3), 2, 0.02, 0.14, 0.03, 1.3, verb="trots"),
    Gait("pace", (0.0, 0.5, 0.0, 0.5), 0.5, (0.4, 1.1), 2, 0.015, 0.12, 0.02, 1.0, verb="paces"),
    Gait("canter", (0.3, 0.55, 0.0, 0.3), 0.42, (1.0, 2.2), 1, 0.04, 0.16, 0.08, 1.4, lead=True, verb="canters"),
    Gait("transverse_gallop", (0.5, 0.62, 0.0, 0.12), 0.3, (2.5, 4.5), 1, 0.05, 0.18, 0.14, 1.6, lead=True,
         verb="gallops"),
    Gait("rotary_gallop", (0.62, 0.5, 0.0, 0.12), 0.28, (2.5, 5.0), 1, 0.05, 0.18, 0.18, 1.6, lead=True,
         verb="gallops"),
    Gait("bound", (0.5, 0.5, 0.0, 0.0), 0.32, (1.2, 2.5), 1, 0.05, 0.16, 0.2, 1.6, verb="bounds"),
    Gait("pronk", (0.0, 0.0, 0.0, 0.0), 0.3, (0.6, 1.2), 1, 0.08, 0.12, 0.0, 0.8, verb="pronks"),
)}

MAX_STANCE = 0.9      # longest stance sweep, in leg lengths
MAX_FREQUENCY = 2.5   # strides per second


def get_gait(name: str) -> Gait:
    if name not in GAITS:
        raise KirinError(f"Unknown gait {name!r}; known gaits: {', '.join(GAITS)}.")
    return GAITS[name]


def pattern(gait: Gait, lead: str = "right") -> np.ndarray:
    """(4,) touch-down phases of the gait for a lead ("right" or "left": the left lead swaps the sides)."""
    off = np.array(gait.offsets, dtype=np.float64)
    if lead == "left":
        off = off[[1, 0, 3, 2]]
    return off


def speed_for(gait: Gait, leg_length: float, level: float, max_stance: float = MAX_STANCE) -> float:
    """Speed (m/s) at ``level`` ∈ [0, 1] of the gait's Froude range, for a leg of ``leg_length`` metres whose stance
    sweeps at most ``max_stance`` leg lengths."""
    fr = gait.froude[0] + (gait.froude[1] - gait.froude[0]) * float(np.clip(level, 0.0, 1.0))
    v_max = MAX_FREQUENCY * max_stance * leg_length / gait.duty      # the fastest the capped stride rate allows
    return float(min(np.sqrt(fr * G * leg_length), v_max * (0.8 + 0.2 * level)))


def stride_frequency(gait: Gait, leg_length: float, speed: np.ndarray, max_stance: float = MAX_STANCE) -> np.ndarray:
    """Strides per second at ``speed`` (m/s, any sign): λ = 2.3 Fr^0.3 L, raised so duty · λ ≤ max_stance · L."""
    v = np.maximum(np.abs(np.asarray(speed, dtype=np.float64)), 1e-3)
    fr = v * v / (G * leg_length)
    stride = 2.3 * fr ** 0.3 * leg_length
    stride = np.minimum(stride, max_stance * leg_length / gait.duty)
    f = v / stride
    f_min = 0.6 * np.sqrt(G / leg_length) / (2 * np.pi) * 2.0     # keep slow steps brisk (≈ a pendulum's rate)
    # At 20 fps a stride needs about eight frames for its footfalls to be resolved: cap the rate (small animals then
    # gallop a little slower than in life, with the longest stride their legs reach).
    return np.clip(f, f_min * 0.5, MAX_FREQUENCY)
