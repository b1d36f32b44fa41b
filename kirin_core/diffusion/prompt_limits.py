"""Numbers in a prompt that the skeleton cannot do: a speed past the animal's fastest gallop, a turn of many
revolutions. The network reads words, not numbers, so a stated speed becomes the gait words for it and an impossible
one is clamped to the animal's limit, each said in one sentence (issue #17, bad input).

Speed limits by dynamic similarity (Alexander & Jayes 1983): the fastest gallops in Kirin's data reach a Froude number
of :data:`MAX_FROUDE` (real racing animals go further: a racehorse near 20, a greyhound higher), so the fastest a
generated animal runs is ``√(Fr · g · h)`` for its leg length h (from the shipped template's preset of the animal the
prompt names; a dog's when it names none). Turns: at most :data:`MAX_REVOLUTIONS` full circles in a clip.
"""
from __future__ import annotations

import math
import re
from typing import Callable

MAX_FROUDE = 5.0
MAX_REVOLUTIONS = 2
_UNITS = {"km/h": 1 / 3.6, "kmh": 1 / 3.6, "kph": 1 / 3.6, "km per hour": 1 / 3.6, "kilometres per hour": 1 / 3.6,
          "kilometers per hour": 1 / 3.6, "mph": 0.44704, "miles per hour": 0.44704, "m/s": 1.0,
          "metres per second": 1.0, "meters per second": 1.0}
_SPEED = re.compile(r"\b(?:at\s+)?(\d+(?:\.\d+)?)\s*(" + "|".join(sorted(map(re.escape, _UNITS), key=len,
                                                                          reverse=True)) + r")(?![a-z])", re.I)
_NUMBER_WORDS = {"one": 1, "once": 1, "two": 2, "twice": 2, "three": 3, "thrice": 3, "four": 4, "five": 5, "six": 6,
                 "seven": 7, "eight": 8, "nine": 9, "ten": 10}
_TURNS = re.compile(r"\b(\d+|" + "|".join(_NUMBER_WORDS) + r")\s+(?:full\s+)?(times|circles|laps|loops|revolutions|"
                    r"spins|turns)\b", re.I)
_DEGREES = re.compile(r"\b(\d+(?:\.\d+)?)\s*(?:degrees|degree|deg|°)", re.I)
_GAIT_WORDS = ((0.1, "very slowly"), (0.5, "at a walk"), (2.5, "at a trot"), (math.inf, "at a gallop"))


def leg_length_for(prompt: str) -> tuple[float, str]:
    """The front leg length (m) of the animal a prompt names (the shipped template's preset; a dog's when it names
    none), and that animal's name."""
    from ..body.model import load_default_model
    from ..data.synth.morphology import morphology
    model = load_default_model()
    names = sorted(model.presets, key=len, reverse=True)
    low = prompt.lower()
    animal = next((n for n in names if re.search(rf"\b{re.escape(n)}s?\b", low)), "dog")
    return morphology(model.rest_joints(animal)).leg_length, animal


def limited_prompt(prompt: str, say: Callable[[str], None] = print) -> str:
    """The prompt with stated speeds turned into gait words (clamped at the animal's fastest gallop) and turns of
    more than :data:`MAX_REVOLUTIONS` circles clamped, each change said in one sentence."""
    if not prompt or not any(ch.isdigit() for ch in prompt) and not _TURNS.search(prompt):
        return prompt
    out = prompt
    m = _SPEED.search(out)
    if m:
        v = float(m.group(1)) * _UNITS[m.group(2).lower()]
        h, animal = leg_length_for(prompt)
        v_max = math.sqrt(MAX_FROUDE * 9.81 * h)
        fr = v * v / (9.81 * h)
        if v > v_max:
            say(f"kirin: {m.group(1)} {m.group(2)} is faster than Kirin's fastest gallop for a {animal} (about "
                f"{v_max:.0f} m/s), so it gallops flat out.")
            words = "at full speed"
        else:
            words = next(w for lim, w in _GAIT_WORDS if fr <= lim)
        out = out[:m.start()] + words + out[m.end():]
    m = _TURNS.search(out)
    if m:
        k = m.group(1).lower()
        n = int(k) if k.isdigit() else _NUMBER_WORDS[k]
        if n > MAX_REVOLUTIONS and m.group(2).lower() != "times" or n > MAX_REVOLUTIONS and "circle" in out.lower():
            say(f"kirin: {n} {m.group(2)} is more turning than a clip holds; generating {MAX_REVOLUTIONS}.")
            out = out[:m.start()] + f"two {m.group(2)}" + out[m.end():]
    m = _DEGREES.search(out)
    if m and float(m.group(1)) > 360 * MAX_REVOLUTIONS:
        say(f"kirin: a {m.group(1)}° turn is more turning than a clip holds; generating {MAX_REVOLUTIONS} full "
            f"circles.")
        out = out[:m.start()] + "in two full circles" + out[m.end():]
    return out


__all__ = ["MAX_FROUDE", "MAX_REVOLUTIONS", "leg_length_for", "limited_prompt"]
