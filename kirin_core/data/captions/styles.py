"""The six caption styles of the paper's VLM prompts (:data:`STYLES`) and :func:`make_captions`, which renders one
caption per style for a clip, each again more tersely while :func:`approx_tokens` puts it over :data:`MAX_TOKENS`.
The sentence shapes live here; the words come from :mod:`.phrases`."""
from __future__ import annotations

import re
from typing import Callable

import numpy as np

from ...motion.clip import MotionClip
from .measuring import measure
from .phrases import _and_list, _beh_phrase, _cap, _gait_phrase, _join, _path_noun, _phrases, _Subject, _turn_phrase
from .vocabulary import _GAIT, _TRAVELS

MAX_TOKENS = 32
STYLES = ("short", "one_sentence", "simple_sentences", "speed_style_sequence", "detailed", "type_and_path")
NO_PERIOD_P = 0.15           # short captions typed without a full stop


# ---- length ------------------------------------------------------------------------------------------------------
def approx_tokens(text: str) -> int:
    """A cautious estimate of the text encoder's token count (WordPiece, [CLS] and [SEP] included): a word is one
    token, one more per 4 letters past 6 and one more for an inflection (-s, -ing, -ly, -ed) on a word of 5+ letters;
    a punctuation mark is one."""
    n = 2 + len(re.findall(r"[^\w\s]", text))
    for w in re.findall(r"\w+", text):
        n += 1 + max(0, (len(w) - 6) // 4) + (len(w) >= 5 and w.endswith(("s", "ing", "ly", "ed")))
    return n


def _fit(render: Callable[[int], str]) -> str:
    """The richest rendering (level 0 → 2) whose estimate fits MAX_TOKENS (else the tersest)."""
    for lvl in range(3):
        text = re.sub(r"\s+", " ", render(lvl)).strip()
        if approx_tokens(text) <= MAX_TOKENS:
            return text
    return text


# ---- the six styles ----------------------------------------------------------------------------------------------
def _end(text: str, rng: np.random.Generator, casual: bool = False) -> str:
    return text if casual and rng.random() < NO_PERIOD_P else text + "."


def _style_short(meas, subj: _Subject, rng, sp, lvl: int) -> str:
    acts = _phrases(meas, rng, sp, lvl)
    r = rng.random() if lvl == 0 else 1.0
    if r < 0.12 and not subj.generic:                               # "Dog trotting along."
        text = f"{subj.word} {_join(acts, rng, True, lvl)}"
    elif r < 0.24:                                                  # "A dog trotting along." / "A horse, galloping."
        text = f"{subj.a}{',' if rng.random() < 0.5 else ''} {_join(acts, rng, True, lvl)}"
    elif r < 0.36:
        text = f"{subj.the} {_join(acts, rng, False, lvl)}"
    else:
        text = f"{subj.a} {_join(acts, rng, False, lvl)}"
    return _end(_cap(text), rng, casual=True)


_ONE_SENTENCE = ("{The} is {g}", "{The} is {g}", "{A} is {g}", "{A} {g}", "This is {a} {g}", "Here {a} is {g}",
                 "{A} can be seen {g}", "We see {a} {g}", "The clip shows {a} {g}")


def _style_one_sentence(meas, subj: _Subject, rng, sp, lvl: int) -> str:
    g = _join(_phrases(meas, rng, sp, lvl), rng, True, lvl)
    tmpl = str(rng.choice(_ONE_SENTENCE)) if lvl == 0 else "{The} is {g}"
    return _end(_cap(tmpl.format(The=subj.the, A=subj.a, a=subj.a, g=g)), rng, casual=True)


def _style_simple(meas, subj: _Subject, rng, sp, lvl: int) -> str:
    sents, said = [], ""
    for i, m in enumerate(meas):
        prev = meas[i - 1] if i else None
        if i == 0:
            s = _cap(subj.the if rng.random() < 0.7 else subj.a)
        elif lvl >= 1:
            s = "Then it" if lvl == 1 else "It"
        else:
            last = i == len(meas) - 1 and len(meas) >= 3
            s = str(rng.choice([x for x in ["It", "Then it", "Next it", "After that it", f"Then the {subj.word}"]
                                + (["Finally it"] if last else []) if x != said]))
        said = s
        if m["kind"] == "gait":
            p = _gait_phrase(m, prev, rng, sp, technical=False, with_speed=False, with_turn=lvl >= 1, lvl=lvl,
                             nodir=False)[0]
            sents.append(f"{s} {p}.")
            if m["path"] != "straight" and lvl == 0:
                tp = _turn_phrase(m, rng, lvl, nodir=False)[0]
                k = int(rng.integers(3)) if lvl == 0 else 0
                sents.append(f"It {tp}." if k == 0 else f"Along the way it {tp}." if k == 1 else f"It {tp} as it goes.")
        else:
            sents.append(f"{s} {_beh_phrase(m, prev, rng, sp, lvl=lvl, manner=False)[0]}.")
    return " ".join(sents)


def _style_speed(meas, subj: _Subject, rng, sp, lvl: int) -> str:
    acts = _phrases(meas, rng, sp, lvl, True)
    return f"{_cap(subj.the)} {_join(acts, rng, False, lvl)}."


def _style_detailed(meas, subj: _Subject, rng, sp, lvl: int) -> str:
    det = []
    for i, m in enumerate(meas):
        prev = meas[i - 1] if i else None
        if m["kind"] == "gait":
            det.append(_gait_phrase(m, prev, rng, sp, technical=True, with_speed=True, with_turn=True, lvl=lvl,
                                    detail=True, nodir=False)[0])
        else:
            det.append(_beh_phrase(m, prev, rng, sp, lvl=lvl, detail=True)[0])
    if lvl >= 2:
        return f"{_cap(subj.the)} {_join([(d, d) for d in det], rng, False, lvl)}."
    out = det[0]
    for d in det[1:]:
        out += (str(rng.choice(["; then it ", "; then it ", "; after that it ", "; next it "])) if lvl == 0
                else "; then it ") + d
    return f"{_cap(subj.the)} {out}."


def _style_path(meas, subj: _Subject, rng, sp, lvl: int) -> str:
    kinds = []
    for i, m in enumerate(meas):
        g = _GAIT[m["name"]][1] if m["kind"] == "gait" else \
            _beh_phrase(m, None, rng, sp, lvl=lvl, manner=False, context=False)[1]
        if g not in kinds:
            kinds.append(g)
    what = _cap(_and_list(kinds))
    loco = [m for m in meas if m["kind"] == "gait"]
    k = int(rng.integers(4)) if lvl == 0 else 0
    if loco:
        paths = list(dict.fromkeys(_path_noun(m, rng, lvl) for m in loco))
        path = _and_list(paths) if lvl >= 2 else " and then ".join(paths)
        stops = any(m["kind"] != "gait" and m["name"] not in _TRAVELS for m in meas)
        rest = ", stopping in place for the rest" if stops and lvl < 2 else ""
        if k == 0:
            return f"{what}: {subj.the} moves along {path}{rest}."
        if k == 1:
            return f"{what} along {path}{rest}."
        if k == 2:
            return f"Motion: {what.lower()}; path: {path}{rest}."
        return f"{what}, following {path}{rest}."
    travel = next((_TRAVELS[m["name"]] for m in meas if m["name"] in _TRAVELS), None)
    if travel:
        return f"{what}: {subj.the} moves forward {travel}."
    if k == 1:
        return f"{what} on the spot: {subj.the} does not travel."
    if k == 2:
        return f"{what}, staying in one place."
    return f"{what} in place: {subj.the} stays where it is."


_RENDER = (_style_short, _style_one_sentence, _style_simple, _style_speed, _style_detailed, _style_path)


def make_captions(clip: MotionClip, segments: list[dict], rng: np.random.Generator, species: str | None = None,
                  generic_p: float = 0.25) -> list[str]:
    """Six captions (one per style in :data:`STYLES`) for a clip from its executed segments and its measured motion."""
    meas = [m for m in measure(clip, segments) if not (m["kind"] != "gait" and m["end"] - m["start"] < 0.3)]
    subj = _Subject.draw(species, rng, generic_p)
    return [_fit(lambda lvl, f=f: f(meas, subj.at(lvl), rng, species, lvl)) for f in _RENDER]
