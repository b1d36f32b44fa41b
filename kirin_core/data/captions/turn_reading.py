"""Reading turns back from captions (:func:`caption_turns`) and the agreement check between the captions' turn words
and the measured turns (:func:`turns_agree`) — the one reader of the grammar's turn wording, kept beside it."""
from __future__ import annotations

import re

from .measuring import TURN_MIN_DEG


_TURN_VERB = re.compile(
    r"\b(?:(?:turn(?:s|ed|ing)?|u-turns?)(?!\s+(?:its|the|his|her)\s+(?:head|neck|face|gaze|eyes|ears?)\b)"
    r"|curv(?:e|es|ed|ing)|circl(?:e|es|ed|ing)|veer(?:s|ed|ing)?|arc(?:s|ed|ing)?|swing(?:s|ing)?|swung"
    r"|swerv(?:e|es|ed|ing)|wheel(?:s|ed|ing)?|bend(?:s|ing)?|hook(?:s|ed|ing)?|cut(?:s|ting)?|bank(?:s|ed|ing)?"
    r"|loop(?:s|ed|ing)?|drift(?:s|ed|ing)?|doubl(?:e|es|ed|ing)\s+back|(?:hang(?:s|ing)?|hung)\s+a)\b", re.IGNORECASE)
_DIRECTION = r"\b(counter-?clockwise|anti-?clockwise|clockwise|left|right)(?:wards?)?\b"
_TURN_RE = re.compile(_TURN_VERB.pattern + r"(?:(?!\b(?:look|glanc|peer|check))[^.;,:])*?" + _DIRECTION,
                      re.IGNORECASE)
_TURN_NOUN_RE = re.compile(r"\b(left|right)(?:-hand(?:ed)?)?\s+(?:u-turn|turn|curve|bend|arc|loop|circle|hook)s?\b",
                           re.IGNORECASE)
_CLOCK = {"counterclockwise": "left", "counter-clockwise": "left", "anticlockwise": "left", "anti-clockwise": "left",
          "clockwise": "right"}


def caption_turns(text: str) -> set[str]:
    """The turn directions ("left"/"right") a caption states: a turning word followed in the same clause by a side
    or (counter/anti)clockwise ("veers to the left", "circles anticlockwise"), or "a left turn"; head movements
    ("looks left", "turns its head to the right") are not turns."""
    out = {m.group(1).lower() for m in _TURN_NOUN_RE.finditer(text)}
    for m in _TURN_RE.finditer(text):
        w = m.group(m.lastindex).lower()
        out.add(_CLOCK.get(w, w))
    return out


def turns_agree(captions: list[str], measured: list[dict], margin: float = 0.2) -> bool | None:
    """Whether the captions' turn words match the measured turns (None: the clip does not turn).

    Every direction a caption names must be one the clip turns (by at least (1 − margin)·TURN_MIN_DEG), and where
    the clip clearly turns one way only (by (1 + margin)·TURN_MIN_DEG or more) at least one caption must say so."""
    loco = [m for m in measured if m["kind"] == "gait"]
    side = lambda m: "left" if m["turn"] > 0 else "right"  # noqa: E731
    loose = {side(m) for m in loco if abs(m["turn"]) >= (1 - margin) * TURN_MIN_DEG}
    strict = {side(m) for m in loco if abs(m["turn"]) >= (1 + margin) * TURN_MIN_DEG}
    said = set().union(*(caption_turns(c) for c in captions)) if captions else set()
    if not strict and not said:
        return None
    return said <= loose and (len(strict) != 1 or bool(said))
