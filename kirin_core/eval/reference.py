"""Reference bands for the realism evaluation, each taken from published measurements of real animals.

This module holds numbers and where they come from — nothing else. It is read by :mod:`kirin_core.eval.realism`
and never by the synthesiser or the caption code (a yardstick must not share code with what it measures).

Conventions: ``h`` is the leg length (hip/shoulder height above the paws at rest), Alexander's characteristic length;
the Froude number is ``Fr = v² / (g h)``; relative stride length ``λ / h``; dimensionless stride frequency
``f · √(h / g)``; footfall phases are fractions of a stride after the left hind's touch-down, per limb in the order
LF, RF, LH, RH (so LH is 0 by definition).

How each number was taken is said beside it (``note``): a curve stated by the paper, a range read from its tables or
figures (approximate, rounded outward), or — where we found no published measurement — the issue's own target,
marked as such so nobody mistakes it for a measurement.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GRAVITY = 9.81


@dataclass(frozen=True)
class Source:
    key: str
    citation: str


SOURCES: dict[str, Source] = {s.key: s for s in (
    Source("alexander_jayes_1983", "Alexander, R. McN. & Jayes, A. S. (1983). A dynamic similarity hypothesis for the "
                                   "gaits of quadrupedal mammals. J. Zool. 201, 135–152."),
    Source("heglund_taylor_1988", "Heglund, N. C. & Taylor, C. R. (1988). Speed, stride frequency and energy cost per "
                                  "stride: how do they change with body size and gait? J. Exp. Biol. 138, 301–318."),
    Source("hildebrand_1965", "Hildebrand, M. (1965). Symmetrical gaits of horses. Science 150, 701–708."),
    Source("hildebrand_1977", "Hildebrand, M. (1977). Analysis of asymmetrical gaits. J. Mammal. 58, 131–156."),
    Source("maes_2008", "Maes, L. D., Herbin, M., Hackert, R., Bels, V. L. & Abourachid, A. (2008). Steady "
                        "locomotion in dogs: temporal and associated spatial coordination patterns and the effect of "
                        "speed. J. Exp. Biol. 211, 138–149."),
    Source("schilling_hackert_2006", "Schilling, N. & Hackert, R. (2006). Sagittal spine movements of small therian "
                                     "mammals during asymmetrical gaits. J. Exp. Biol. 209, 3925–3939."),
    Source("faber_2000", "Faber, M., Schamhardt, H., van Weeren, R., Johnston, C., Roepstorff, L. & Barneveld, A. "
                         "(2000). Basic three-dimensional kinematics of the vertebral column of horses walking on a "
                         "treadmill. Am. J. Vet. Res. 61, 399–406."),
    Source("faber_2001", "Faber, M., Johnston, C., Schamhardt, H., van Weeren, R., Roepstorff, L. & Barneveld, A. "
                         "(2001). Basic three-dimensional kinematics of the vertebral column of horses trotting on a "
                         "treadmill. Am. J. Vet. Res. 62, 757–764."),
    Source("schaub_2021", "Schaub, K. I., Kelleners, N., Schmidt, M. J., Eley, N. & Fischer, M. S. (2021). "
                          "Three-dimensional kinematics of the pelvis and caudal lumbar spine in German shepherd dogs. "
                          "Front. Vet. Sci. 8, 709966."),
    Source("wada_1993", "Wada, N., Hori, H. & Tokuriki, M. (1993). Electromyographic and kinematic studies of tail "
                        "movements in dogs during treadmill locomotion. J. Morphol. 217, 105–113."),
    Source("buchner_1996", "Buchner, H. H. F., Savelberg, H. H. C. M., Schamhardt, H. C. & Barneveld, A. (1996). Head "
                           "and trunk movement adaptations in horses with experimentally induced fore- or hindlimb "
                           "lameness. Equine Vet. J. 28, 71–76."),
    Source("tan_wilson_2011", "Tan, H. & Wilson, A. M. (2011). Grip and limb force limits to turning performance in "
                              "competition horses. Proc. R. Soc. B 278, 2105–2111."),
    Source("usherwood_wilson_2005", "Usherwood, J. R. & Wilson, A. M. (2005). No force limit on greyhound sprint "
                                    "speed. Nature 438, 753–754."),
    Source("issue_17", "Kirin issue #17 (no published measurement found; the issue's target, not a measurement)."),
)}


@dataclass(frozen=True)
class Band:
    """A closed interval ``[lo, hi]`` (either may be None: one-sided) with its unit and source."""

    name: str
    lo: float | None
    hi: float | None
    unit: str
    source: str
    note: str

    def contains(self, value: float) -> bool:
        if value is None or not np.isfinite(value):
            return False
        return (self.lo is None or value >= self.lo) and (self.hi is None or value <= self.hi)

    def text(self) -> str:
        if self.lo is not None and self.hi is not None:
            return f"{self.lo:g}–{self.hi:g}{self.unit}"
        return f"≥ {self.lo:g}{self.unit}" if self.lo is not None else f"≤ {self.hi:g}{self.unit}"


# ---- dynamic similarity ----------------------------------------------------------------------------------------
STRIDE_COEFF, STRIDE_EXP = 2.3, 0.3        # λ/h = 2.3 Fr^0.3 (alexander_jayes_1983, their fit over cursorial mammals)
CURVE_TOLERANCE = 0.15                     # ±15 % around the curve (issue #17's target; the paper's scatter is of
                                           # that order for cursorial species)


def relative_stride(froude: np.ndarray | float) -> np.ndarray:
    """λ/h predicted by dynamic similarity at Froude number ``froude``."""
    return STRIDE_COEFF * np.power(np.maximum(froude, 1e-6), STRIDE_EXP)


def dimensionless_frequency(froude: np.ndarray | float) -> np.ndarray:
    """f·√(h/g) predicted by dynamic similarity: (v/√(gh)) / (λ/h) = Fr^0.5 / (2.3 Fr^0.3)."""
    fr = np.maximum(froude, 1e-6)
    return np.sqrt(fr) / relative_stride(fr)


# Duty factor (fraction of the stride a foot is on the ground) per gait. Ranges read from the cited studies and
# rounded outward: walks have duty > 0.5 by Hildebrand's definition, dogs walk at 0.6–0.7 and trot at 0.35–0.5
# (maes_2008); a running trot and a gallop have suspension, a dog's gallop about 0.25 (issue #17 quoting the
# literature), horses' gallop 0.2–0.35; duty falls with Froude number across gaits (alexander_jayes_1983).
DUTY_FACTOR: dict[str, Band] = {
    "walk": Band("duty walk", 0.55, 0.78, "", "maes_2008", "dogs' walking duty factor, rounded outward"),
    "trot": Band("duty trot", 0.30, 0.52, "", "maes_2008", "dogs' trotting duty factor, rounded outward"),
    "pace": Band("duty pace", 0.30, 0.55, "", "hildebrand_1965", "paces are run like trots, in lateral pairs"),
    "canter": Band("duty canter", 0.28, 0.50, "", "hildebrand_1977", "canters: 3-beat, slower than a gallop"),
    "gallop": Band("duty gallop", 0.18, 0.35, "", "maes_2008", "dogs ≈ 0.25; horses up to ≈ 0.35"),
    "bound": Band("duty bound", 0.18, 0.40, "", "schilling_hackert_2006", "small mammals' bounds/half-bounds"),
}

# Froude ranges in which real quadrupeds use each gait (alexander_jayes_1983: walk below ≈ 0.5, trot ≈ 0.5–2.5,
# gallop above ≈ 2.5; rounded outward because animals overlap gaits near the transitions).
FROUDE: dict[str, Band] = {
    "walk": Band("Fr walk", 0.02, 0.6, "", "alexander_jayes_1983", "walk–trot transition near Fr 0.5"),
    "trot": Band("Fr trot", 0.3, 3.0, "", "alexander_jayes_1983", "trot–gallop transition near Fr 2–3"),
    "pace": Band("Fr pace", 0.3, 3.0, "", "alexander_jayes_1983", "as the trot"),
    "canter": Band("Fr canter", 0.8, 4.0, "", "alexander_jayes_1983", "asymmetrical gaits above the trot"),
    "gallop": Band("Fr gallop", 1.5, 12.0, "", "alexander_jayes_1983", "gallops from Fr ≈ 2.5 up"),
    "bound": Band("Fr bound", 0.8, 8.0, "", "schilling_hackert_2006", "small mammals bound at moderate speeds"),
}

# ---- footfall patterns (Hildebrand's gait diagrams) -------------------------------------------------------------
# Touch-down phase of each limb (LF, RF, LH, RH) after the left hind's, for one lead; the other lead is the mirror
# image (see realism.mirror_phases). Lateral-sequence walk: LH → LF → RH → RF a quarter stride apart
# (hildebrand_1965); trot: diagonals together, half a stride apart; pace: lateral pairs together; canter: trailing
# hind, the diagonal pair, the leading fore (hildebrand_1977); transverse gallop (horses): hinds then fores in the same
# order; rotary gallop (dogs, cats): the fores in the opposite order to the hinds (hildebrand_1977, maes_2008);
# bound: hinds together, then fores together; half-bound: hinds together, fores apart (schilling_hackert_2006).
FOOTFALL: dict[str, tuple[float, float, float, float]] = {
    "walk": (0.25, 0.75, 0.0, 0.5),
    "trot": (0.5, 0.0, 0.0, 0.5),
    "pace": (0.0, 0.5, 0.0, 0.5),
    "canter": (0.25, 0.5, 0.0, 0.25),
    "transverse_gallop": (0.45, 0.58, 0.0, 0.12),
    "rotary_gallop": (0.6, 0.48, 0.0, 0.12),
    "bound": (0.5, 0.5, 0.0, 0.0),
    "half_bound": (0.45, 0.57, 0.0, 0.0),
}
FOOTFALL_TOLERANCE = 0.1        # issue #17's target: each limb within 0.1 of a stride of the pattern
# Which footfall patterns count as the gait a prompt names (a "gallop" of a dog is rotary, of a horse transverse;
# both are gallops).
GAIT_PATTERNS: dict[str, tuple[str, ...]] = {
    "walk": ("walk",), "trot": ("trot",), "pace": ("pace",), "canter": ("canter",),
    "gallop": ("transverse_gallop", "rotary_gallop", "half_bound"), "bound": ("bound", "half_bound"),
}

# ---- trunk, head and tail ---------------------------------------------------------------------------------------
# Spine: sagittal flexion–extension range through a stride, lumbar line (hips → mid-back) against thoracic line
# (mid-back → withers). Dogs and cats flex and extend the back strongly in gallops and bounds (schilling_hackert_2006
# report tens of degrees in small mammals; issue #17: a dog's spine flexes 25–30° through a gallop); horses' backs are
# stiff, a few degrees in walk and trot (faber_2000, faber_2001).
SPINE_FLEXION: dict[tuple[str, str], Band] = {
    ("flexible", "gallop"): Band("spine flexion, dog/cat gallop", 20.0, 60.0, "°", "schilling_hackert_2006",
                                 "tens of degrees in asymmetrical gaits; the issue's target ≥ 20°"),
    ("flexible", "bound"): Band("spine flexion, dog/cat bound", 20.0, 60.0, "°", "schilling_hackert_2006",
                                "as the gallop"),
    ("flexible", "trot"): Band("spine flexion, dog/cat trot", 2.0, 15.0, "°", "schaub_2021",
                               "a few degrees per lumbar joint (up to 5° at L7 in a trot)"),
    ("flexible", "walk"): Band("spine flexion, dog/cat walk", 1.0, 15.0, "°", "schaub_2021",
                               "2–3° per lumbar joint in a walk"),
    ("stiff", "walk"): Band("spine flexion, horse walk", 2.0, 12.0, "°", "faber_2000",
                            "thoracolumbar flexion–extension of a few degrees"),
    ("stiff", "trot"): Band("spine flexion, horse trot", 1.0, 10.0, "°", "faber_2001",
                            "less than in the walk"),
    ("stiff", "gallop"): Band("spine flexion, horse canter/gallop", 4.0, 25.0, "°", "faber_2001",
                              "stiff back; more than in the trot"),
}
# Which kinds of animal have a flexible back (carnivores, small mammals) or a stiff one (ungulates).
FLEXIBLE_BACK = frozenset({"dog", "dogs", "wolf", "fox", "husky", "shiba_inu", "cat", "cats", "cougar", "leopard",
                           "panther", "tiger", "racoon", "rabbit", "bear"})

LATERAL_BENDING_WALK = Band("spine lateral bending, walk", 1.0, 15.0, "°", "faber_2000",
                            "a few degrees of side bending each stride")
# Tail: dogs' tails swing rhythmically with the stride, vertically in trot and gallop (wada_1993); issue #17's
# target is a pitch range of at least 20° in a trot.
TAIL_PITCH_TROT = Band("tail pitch range, trot", 20.0, None, "°", "wada_1993",
                       "rhythmic tail movement at the stride rate; ≥ 20° is the issue's target")
TAIL_WAG = Band("tail yaw range, wag", 30.0, None, "°", "issue_17", "a wag is visible side to side")
# Head: walking and trotting horses move the head up and down twice a stride by several centimetres
# (buchner_1996); we ask for at least 1.5 % of body length relative to the withers.
HEAD_NOD = Band("head vertical range rel. withers", 0.015, None, " bl", "buchner_1996",
                "sound horses' head moves vertically twice a stride, several cm")
HEAD_MOTION = Band("head vertical range rel. withers (carnivores)", 0.005, None, " bl", "issue_17",
                   "head/neck motion present; no published band for dogs and cats found")

# ---- turning ------------------------------------------------------------------------------------------------
# Lateral (centripetal) acceleration v·ω: galloping greyhounds and turning polo/competition horses stay around or
# below 1 g (usherwood_wilson_2005, tan_wilson_2011); more is beyond what grip and legs allow.
LATERAL_ACCELERATION = Band("lateral acceleration", None, 1.0, " g", "tan_wilson_2011",
                            "turning is limited by grip and limb force near 1 g")
MAX_REVOLUTIONS_UNASKED = 1.0      # issue #17: no more than one revolution unless asked

# ---- postures -----------------------------------------------------------------------------------------------
SIT_HIP = Band("sitting hip height / standing", None, 0.3, "", "issue_17",
               "a sitting dog's hips are at about 0.1–0.2 of standing")
LIE_WITHERS = Band("lying withers height / standing", None, 0.55, "", "issue_17",
                   "sternal recumbency: the chest on the ground")
TRANSITION_SECONDS = Band("sit/lie transition time", 0.4, 4.0, " s", "issue_17",
                          "flags a drop in one frame; no published duration found")

# ---- artefacts ----------------------------------------------------------------------------------------------
UNDER_FLOOR = Band("deepest paw under the floor", None, 0.01, " bl", "issue_17", "nothing through the floor")
HOVER_FRACTION = Band("still paws hovering", None, 0.05, "", "issue_17", "a still paw stands on the ground")
SEED_FREQUENCY_CV = Band("stride-frequency spread across seeds (CV)", 0.03, None, "", "heglund_taylor_1988",
                         "individuals of one species differ in stride frequency at the same speed")


def source_of(band: Band) -> str:
    return SOURCES[band.source].citation


__all__ = ["Band", "CURVE_TOLERANCE", "DUTY_FACTOR", "FLEXIBLE_BACK", "FOOTFALL", "FOOTFALL_TOLERANCE", "FROUDE",
           "GAIT_PATTERNS", "GRAVITY", "HEAD_MOTION", "HEAD_NOD", "HOVER_FRACTION", "LATERAL_ACCELERATION", "LATERAL_BENDING_WALK",
           "LIE_WITHERS", "MAX_REVOLUTIONS_UNASKED", "SEED_FREQUENCY_CV", "SIT_HIP", "SOURCES", "SPINE_FLEXION",
           "Source", "TAIL_PITCH_TROT", "TAIL_WAG", "TRANSITION_SECONDS", "UNDER_FLOOR", "dimensionless_frequency",
           "relative_stride", "source_of"]
