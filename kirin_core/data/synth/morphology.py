"""Morphology of a skeleton: the lengths and heights the synthesiser scales everything by.

Measured from the rest joints alone (the rest pose stands on the ground, z = 0, facing −Y): fore and hind leg lengths
(sum of the three bones shoulder→elbow→wrist→paw and hip→stifle→hock→paw), hip and shoulder heights, body length
(:func:`kirin_core.body.model.body_length`), the fore–hind distance along the body, and each foot's rest position and
height. ``leg_length`` (the mean hip/shoulder height) is Alexander's characteristic length for Froude-number speeds.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...body.model import body_length
from ...body.legs import FORE, LEG_CHAIN_INDEX, LEG_NAMES, chain_lengths, leg_height
from ...body.skeleton import NUM_JOINTS
from ...errors import KirinError


@dataclass(frozen=True)
class Morphology:
    rest_joints: np.ndarray        # (35, 3)
    body_length: float             # jaw tip to tail base, m
    fore_leg_length: float         # sum of the fore leg's three bones, m
    hind_leg_length: float
    shoulder_height: float         # z of the shoulder joints at rest, m
    hip_height: float
    wheelbase: float               # horizontal distance from hip to shoulder, m
    foot_rest: np.ndarray          # (4, 3) rest positions of the four paws
    leg_top_rest: np.ndarray       # (4, 3) rest positions of shoulders/hips

    @property
    def leg_length(self) -> float:
        """Characteristic leg length (mean shoulder/hip height above the paws) for dynamic similarity
        (:func:`kirin_core.body.legs.leg_height`, the one rule the realism judge uses too)."""
        return leg_height(self.rest_joints)

    @property
    def max_stance(self) -> float:
        """Longest stance sweep (leg lengths) the fore legs allow, at most :data:`.gaits.MAX_STANCE`.

        The IK keeps the distal bone's attitude and bends only the upper two bones, whose length in the leg's plane
        ranges over [|a − b|, a + b]; with the shoulder at the height that gives the widest reach, the wrist sweeps
        ±√(R² − r²) about the shoulder (R, r the range's ends with 5 % margins), less its rest offset in front of the
        shoulder. Most presets allow more than MAX_STANCE; a fore leg with a short upper arm (the racoon's) does not,
        and would otherwise land out of reach and slide on touch-down."""
        from .gaits import MAX_STANCE
        out = MAX_STANCE
        for leg in (0, 1):
            ch = self.rest_joints[LEG_CHAIN_INDEX[leg]]
            a, b, _ = np.diff(ch, axis=0)
            lu, lv = float(np.hypot(a[1], a[2])), float(np.hypot(b[1], b[2]))
            big, small = 0.95 * (lu + lv), abs(lu - lv) + 0.05 * (lu + lv)
            sweep = 2.0 * (np.sqrt(max(big * big - small * small, 0.0)) - abs(ch[2, 1] - ch[0, 1]))
            out = min(out, max(sweep, 0.2 * self.leg_length) / self.leg_length)
        return float(out)

    def leg_lengths(self) -> np.ndarray:
        """(4,) bone-length sums per leg in FOOT_JOINTS order."""
        return np.array([self.fore_leg_length] * 2 + [self.hind_leg_length] * 2)


def morphology(rest_joints: np.ndarray) -> Morphology:
    """The morphology of a (35, 3) rest skeleton standing on z = 0 and facing −Y."""
    rest = np.asarray(rest_joints, dtype=np.float64)
    if rest.shape != (NUM_JOINTS, 3) or not np.all(np.isfinite(rest)):
        raise KirinError(f"The synthesiser needs ({NUM_JOINTS}, 3) finite rest joints; got shape {rest.shape}.")
    bl = float(body_length(rest))
    fore, hind = (float(x) for x in chain_lengths(rest).reshape(2, 2).mean(axis=1))
    tops = rest[LEG_CHAIN_INDEX[:, 0]]
    feet = rest[LEG_CHAIN_INDEX[:, 3]]
    if bl <= 0 or fore <= 0 or hind <= 0:
        raise KirinError("The rest skeleton has legs or a body of zero length, so it cannot walk.")
    fallen = tops[:, 2] <= feet[:, 2]
    if np.any(fallen):
        # Not a program's fault: the shape itself does not stand (seen with a shape offset that is absolute in a
        # linear shape space and so proportionally huge on a small animal; see recon.synthetic.shape_offset).
        legs = ", ".join(f"{LEG_NAMES[k]} ({'shoulder' if FORE[k] else 'hip'} at z = {tops[k, 2]:.3f} m, paw at "
                         f"{feet[k, 2]:.3f} m)" for k in np.flatnonzero(fallen))
        raise KirinError(f"The rest skeleton does not stand: its {legs} leg{'s' if fallen.sum() > 1 else ''} "
                         f"{'have' if fallen.sum() > 1 else 'has'} the top joint not above the paw, so it cannot "
                         f"walk; check the shape (β) it was built from.")
    return Morphology(rest_joints=rest, body_length=bl, fore_leg_length=fore, hind_leg_length=hind,
                      shoulder_height=float(tops[:2, 2].mean()), hip_height=float(tops[2:, 2].mean()),
                      wheelbase=float(abs(tops[:2, 1].mean() - tops[2:, 1].mean())), foot_rest=feet.copy(),
                      leg_top_rest=tops.copy())
