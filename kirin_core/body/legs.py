"""The four legs of the 35-joint skeleton and the one way each leg measure is taken.

Every module that needs a leg's joints or a leg's length asks here, so the synthesiser's Froude speeds, the realism
judge's dimensionless stride lengths, the gait clock's stride model and the foot lock all mean the same leg:

- :data:`LEG_CHAINS` / :data:`LEG_CHAIN_INDEX`: per leg, in :data:`.skeleton.FOOT_JOINTS` order (LF, RF, LH, RH), the
  four joints shoulder/hip → elbow/stifle → wrist/hock → paw.
- :func:`leg_height`: Alexander's characteristic length *h* for dynamic similarity (Alexander & Jayes 1983) — the mean
  height of the shoulders and hips above their own paws at rest. Measured top minus paw, so it does not depend on
  where the rest skeleton's floor happens to be.
- :func:`leg_reaches`: the straight shoulder/hip-to-paw distance of each leg — the length every retarget scales by.
- :func:`chain_lengths`: the summed bone lengths of leg chains, per frame (a folded leg keeps its bone lengths).
"""
from __future__ import annotations

import numpy as np

from .skeleton import FOOT_JOINTS, JOINT_INDEX

LEG_CHAINS: tuple[tuple[str, str, str, str], ...] = (
    ("LLeg1", "LLeg2", "LLeg3", "LFoot"),
    ("RLeg1", "RLeg2", "RLeg3", "RFoot"),
    ("LLegBack1", "LLegBack2", "LLegBack3", "LFootBack"),
    ("RLegBack1", "RLegBack2", "RLegBack3", "RFootBack"),
)
LEG_NAMES: tuple[str, ...] = ("LF", "RF", "LH", "RH")
LEG_CHAIN_INDEX: np.ndarray = np.array([[JOINT_INDEX[n] for n in chain] for chain in LEG_CHAINS])   # (4, 4)
FORE: np.ndarray = np.array([True, True, False, False])
LEG_TOPS: np.ndarray = LEG_CHAIN_INDEX[:, 0]
PAWS: np.ndarray = LEG_CHAIN_INDEX[:, 3]
assert tuple(chain[-1] for chain in LEG_CHAINS) == FOOT_JOINTS


def leg_height(rest_joints: np.ndarray) -> float:
    """Alexander's *h* of a (35, 3) rest skeleton: the mean height of the shoulders and hips above their paws."""
    r = np.asarray(rest_joints, dtype=np.float64)
    return float(np.mean(r[LEG_TOPS, 2] - r[PAWS, 2]))


def leg_reaches(joint_positions: np.ndarray) -> np.ndarray:
    """(…, 4) straight shoulder/hip-to-paw distance of each leg from (…, 35, 3) positions."""
    p = np.asarray(joint_positions, dtype=np.float64)
    return np.linalg.norm(p[..., LEG_TOPS, :] - p[..., PAWS, :], axis=-1)


def chain_lengths(joint_positions: np.ndarray, legs: np.ndarray | list[int] | None = None) -> np.ndarray:
    """Summed bone lengths (shoulder/hip → paw) of the chosen legs (default all four) from (…, 35, 3) positions.

    Returns (…, len(legs)): one length per leg, per frame when the positions have a frame axis."""
    p = np.asarray(joint_positions, dtype=np.float64)
    idx = LEG_CHAIN_INDEX if legs is None else LEG_CHAIN_INDEX[np.asarray(legs, dtype=int)]
    return np.linalg.norm(np.diff(p[..., idx, :], axis=-2), axis=-1).sum(-1)


__all__ = ["FORE", "LEG_CHAINS", "LEG_CHAIN_INDEX", "LEG_NAMES", "LEG_TOPS", "PAWS", "chain_lengths", "leg_height",
           "leg_reaches"]
