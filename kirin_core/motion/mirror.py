"""Left↔right mirroring of a clip (a data augmentation; DESIGN.md §4–§5).

The mirror is the reflection ``M = diag(-1, 1, 1)`` through the animal's sagittal plane X = 0 (its left is +X).
With SMAL's convention (local rotations in world axes at rest, ``G_j = G_parent · [R_j | J_j − J_parent]``), the
mirrored clip has, for every joint j and its mirror partner π(j) (:func:`kirin_core.body.skeleton.mirror_permutation`):

* local rotations ``R'_j = M · R_π(j) · M`` — for a quaternion ``(w, x, y, z)`` that is ``(w, x, −y, −z)``;
* rest joints ``J'_j = M · J_π(j)`` (equal to ``J`` for a symmetric skeleton);
* root translation ``t' = M · t``;

so every world joint position becomes ``p'_j = M · p_π(j)``: the exact mirror image. β is kept (the shape space is
left/right symmetric). Captions swap left/right words (any case: left/Left/LEFT, leftward(s), left-hand…) and
clockwise ↔ counterclockwise (also "counter-clockwise", "anticlockwise", "anti-clockwise"), so a left turn's caption
becomes a right turn's.
"""
from __future__ import annotations

import re

import numpy as np

from ..body.skeleton import mirror_permutation
from .clip import MotionClip

_SWAP = {
    "left": "right", "right": "left",
    "clockwise": "counterclockwise", "counterclockwise": "clockwise", "counter-clockwise": "clockwise",
    "anticlockwise": "clockwise", "anti-clockwise": "clockwise",
}
_WORDS = re.compile(r"\b(counter-clockwise|counterclockwise|anti-clockwise|anticlockwise|clockwise|left|right)"
                    r"(?=(?:wards?|most|hand(?:ed)?|-hand(?:ed)?|side)?\b)", re.IGNORECASE)


def _match_case(word: str, like: str) -> str:
    if like.isupper() and len(like) > 1:
        return word.upper()
    if like[0].isupper():
        return word[0].upper() + word[1:]
    return word


def mirror_caption(text: str) -> str:
    """Swap left/right and clockwise/counterclockwise words, keeping their capitalisation."""
    return _WORDS.sub(lambda m: _match_case(_SWAP[m.group(1).lower()], m.group(1)), text)


def mirror_rest_joints(rest_joints: np.ndarray) -> np.ndarray:
    """(..., 35, 3) rest joints reflected through X = 0 with left and right joints swapped."""
    out = np.asarray(rest_joints, dtype=np.float64)[..., mirror_permutation(), :].copy()
    out[..., 0] *= -1.0
    return out


def mirror_quaternions(q: np.ndarray) -> np.ndarray:
    """(..., 35, 4) local quaternions of the mirrored motion: joints swapped and ``R → M R M``."""
    out = np.asarray(q, dtype=np.float64)[..., mirror_permutation(), :].copy()
    out[..., 2:] *= -1.0
    return out


def mirror(clip: MotionClip) -> MotionClip:
    """The left↔right mirror image of a clip (an involution: mirroring twice gives the clip back)."""
    trans = clip.root_translation.copy()
    trans[:, 0] *= -1.0
    return clip.copy(rotations=mirror_quaternions(clip.rotations), root_translation=trans,
                     rest_joints=mirror_rest_joints(clip.rest_joints),
                     captions=[mirror_caption(c) for c in clip.captions],
                     name=f"{clip.name} (mirrored)" if clip.name and not clip.name.endswith("(mirrored)")
                     else clip.name.removesuffix(" (mirrored)"))
