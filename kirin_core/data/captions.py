"""Six captions per clip in the six styles of the paper's VLM prompts (supplementary "VLM Prompts"), with words that
are measured from the motion where they matter.

Styles (in this order): 0 short ("Describe the {animal}'s motion in a single short sentence"); 1 one sentence on
the kind of motion; 2 simple sentences with the global movement; 3 speed, style and sequence of actions; 4 the
detailed motion; 5 motion type and global movement path. Variety comes from a small template grammar with synonyms
drawn from a seeded generator; the subject is the species word or a generic "animal".

Measured facts (:func:`measure`): for every locomotion segment the heading change of the root (left = + =
counterclockwise seen from above, Z up; :mod:`kirin_core.data.motion_checks`), whether it went forward or backed up,
and its speed in body lengths per second → speed words; actions keep the order they happen in. Turn phrases always
use a turning verb (turn, curve, circle, veer, arc, swing; never "bear", a species) with "left"/"right" or "(counter)clockwise", and head
movements never do ("looks to its left"), so :func:`caption_turns` can read turns back for the agreement check;
:func:`kirin_core.motion.mirror.mirror_caption` swaps them for a mirrored clip.
"""
from __future__ import annotations

import re

import numpy as np

from ..motion.clip import MotionClip
from .motion_checks import speed_between, turn_between
from .synth.gaits import GAITS

TURN_MIN_DEG = 25.0
CIRCLE_DEG = 300.0
STYLES = ("short", "one_sentence", "simple_sentences", "speed_style_sequence", "detailed", "type_and_path")

_GAIT = {  # gait: (3rd person, gerund, detail)
    "walk": ("walks", "walking", "placing its feet one at a time, hind then fore on each side"),
    "trot": ("trots", "trotting", "with diagonal pairs of legs moving together"),
    "pace": ("paces", "pacing", "moving both legs of one side together"),
    "canter": ("canters", "cantering", "in a rolling three-beat rhythm"),
    "transverse_gallop": ("gallops", "galloping", "stretching out and gathering its legs at full stride"),
    "rotary_gallop": ("gallops", "galloping", "flexing its spine with each bounding stride"),
    "bound": ("bounds", "bounding", "pushing off with both hind legs together"),
    "pronk": ("pronks", "pronking", "springing up on all four stiff legs at once"),
}
# Everyday verbs people type for a gait ("a dog runs"), said instead of the gait's own verb in PLAIN_P of the short,
# one-sentence, simple and speed captions (the detailed caption keeps the gait's word). Why: the grammar had no "run"
# at all (0 of 18 000 captions of .cache/ds_main), and a model trained on it reads "takes a run" as no locomotion.
_PLAIN = {"trot": ("jogs", "jogging"), "canter": ("runs", "running"), "transverse_gallop": ("runs", "running"),
          "rotary_gallop": ("runs", "running"), "bound": ("runs", "running")}
PLAIN_P = 0.25
_BEH = {  # behaviour: (3rd person, gerund, detail)
    "sit": ("sits down", "sitting down", "lowers its hindquarters to the ground and sits"),
    "lie_down": ("lies down", "lying down", "folds its legs and lowers its body onto the ground"),
    "stand_up": ("stands up", "standing up", "pushes itself up onto all four legs"),
    "rear_up": ("rears up", "rearing up", "rises onto its hind legs with the front legs tucked, then comes down"),
    "jump_forward": ("jumps forward", "jumping forward", "crouches and leaps forward, landing on all fours"),
    "jump_up": ("jumps up", "jumping up", "crouches and springs straight up, landing in place"),
    "jump_over": ("jumps over an obstacle", "jumping over an obstacle",
                  "crouches and leaps high and far with its legs tucked"),
    "graze": ("grazes", "grazing", "lowers its head to the ground and eats"),
    "sniff": ("sniffs the ground", "sniffing the ground", "lowers its nose and sniffs along the ground"),
    "look_left": ("looks to its left", "looking to its left", "looks to its left and back"),
    "look_right": ("looks to its right", "looking to its right", "looks to its right and back"),
    "look_around": ("looks around", "looking around", "looks to one side and then the other"),
    "shake": ("shakes itself", "shaking itself", "shakes its whole body from head to tail"),
    "play_bow": ("does a play bow", "doing a play bow", "drops its chest with its front legs stretched forward, rump up"),
    "scratch": ("scratches itself", "scratching itself", "sits and scratches with a hind leg"),
    "stretch": ("stretches", "stretching", "stretches its front legs forward and then its back"),
    "idle": ("stands still", "standing still", "stands quietly, breathing"),
    "tail_wag": ("wags its tail", "wagging its tail", "stands and wags its tail"),
}
# Everyday words for the jumps, said like _PLAIN in PLAIN_P of those captions ("leaps", "springs").
_PLAIN_BEH = {"jump_forward": (("leaps forward", "leaping forward"), ("springs forward", "springing forward")),
              "jump_up": (("leaps up", "leaping up"), ("springs up", "springing up")),
              "jump_over": (("leaps over an obstacle", "leaping over an obstacle"),
                            ("jumps over a barrier", "jumping over a barrier"))}
# A jump right after a straight gait faster than a walk, said as one run-up phrase in RUNUP_P of the short,
# one-sentence and speed captions ("gets a running start and leaps forward"): people type the composition that way.
# Why: the shipped model stood still on "The cat takes a run and jumps forward over something." ("takes" is in no
# caption) yet jumped on "The cat runs and jumps over something.". "takes" itself is left out on purpose, so that the
# jump probe of `kirin eval motion` (that very prompt) still measures words the captions do not teach.
_RUNUP = (("gets a running start and", "getting a running start and"), ("runs up and", "running up and"),
          ("picks up speed and", "picking up speed and"))
_RUNUP_JUMPS = ("jump_forward", "jump_over")
RUNUP_P = 0.3
_SPEED = [(0.8, ("slowly", "at a slow pace", "leisurely")), (2.0, ("at a steady pace", "at a moderate pace", "steadily")),
          (4.0, ("quickly", "briskly", "at a fast pace")), (np.inf, ("very fast", "at full speed", "rapidly"))]
_THEN = ("then", "and then", "after that", "and next")          # between 3rd-person verbs ("walks, and next sits")
_THEN_GERUND = ("then", "and then", "after that", "followed by")  # between gerunds ("walking, followed by sitting")


def _speed_word(bl_per_s: float, rng) -> str:
    for limit, words in _SPEED:
        if abs(bl_per_s) < limit:
            return str(rng.choice(words))
    return "fast"


def measure(clip: MotionClip, segments: list[dict]) -> list[dict]:
    """Per executed segment: its name and kind plus, for locomotion, the measured turn (deg, + left), speed (body
    lengths/s, signed) and turn class ("left", "right", "circle_left", "circle_right", "straight")."""
    out = []
    for s in segments:
        d = {"name": s["name"], "kind": s["kind"], "start": s["start"], "end": s["end"]}
        if s["kind"] == "gait":
            turn = turn_between(clip, s["start"], s["end"])
            speed = speed_between(clip, s["start"], s["end"])
            side = "left" if turn > 0 else "right"
            d.update(turn=turn, speed=speed, backward=speed < 0,
                     path=("straight" if abs(turn) < TURN_MIN_DEG else
                           (f"circle_{side}" if abs(turn) >= CIRCLE_DEG else side)))
            if GAITS[s["name"]].lead:
                d["lead"] = s.get("lead", "right")
        else:
            d["facts"] = s.get("facts", {})
        out.append(d)
    return out


def _turn_phrase(path: str, rng, style: str = "verb") -> str:
    if path == "straight":
        return ""
    side = path.split("_")[-1]
    if path.startswith("circle"):
        clock = "counterclockwise" if side == "left" else "clockwise"
        return str(rng.choice([f"circles to the {side}", f"turns in a full circle to the {side}",
                               f"circles {clock}"]))
    return str(rng.choice([f"turns {side}", f"turns to the {side}", f"curves to the {side}", f"veers {side}",
                           f"swings {side}"]))


def _path_noun(path: str, backward: bool) -> str:
    if path == "straight":
        return "a straight line backwards" if backward else "a straight line"
    side = path.split("_")[-1]
    return f"a full circle turning {side}" if path.startswith("circle") else f"a path curving to the {side}"


def _action(m: dict, rng, form: int, with_speed: bool = False, with_turn: bool = True) -> str:
    """One action as a phrase: form 0 = 3rd person, 1 = gerund, 2 = detailed 3rd person."""
    if m["kind"] != "gait":
        if form != 2 and m["name"] in _PLAIN_BEH and rng.random() < PLAIN_P:
            words = _PLAIN_BEH[m["name"]]
            return words[int(rng.integers(len(words)))][form]
        return _BEH[m["name"]][form]
    verb = _GAIT[m["name"]]
    base = verb[1] if form == 1 else verb[0]
    if form != 2 and m["name"] in _PLAIN and rng.random() < PLAIN_P:
        base = _PLAIN[m["name"]][form]
    if m.get("backward"):
        base = ("backing up" if form == 1 else "backs up") if m["name"] == "walk" else base + " backwards"
    elif m["path"] == "straight":
        base += " " + str(rng.choice(["forward", "ahead", "straight ahead"]))
    parts = [base]
    if with_speed:
        parts.append(_speed_word(m["speed"], rng))
    if form == 2:
        detail = verb[2]
        if detail.split()[0].endswith("ing"):            # a participle phrase ("pushing off …") takes a comma
            parts[-1] += ","
        parts.append(detail)
        if "lead" in m:
            parts.append(f"on the {m['lead']} lead")
    if with_turn and m["path"] != "straight":
        tp = _turn_phrase(m["path"], rng)
        if form == 1:
            tp = re.sub(r"^(\w+?)e?s\b", lambda x: x.group(1) + ("ing" if not x.group(1).endswith("e") else "ing"), tp)
            tp = tp.replace("curving", "curving").replace("circl", "circl")
            parts.append("while " + tp)
        else:
            if form == 2 and parts[-1].split()[0].endswith("ing"):
                parts[-1] += ","                            # "…, pushing off with both hind legs together, and turns"
            parts.append("and " + tp)
    return " ".join(parts)


def _actions(meas: list[dict], rng, form: int, with_speed: bool = False) -> list[str]:
    """The phrases of a clip's actions (:func:`_action`), a straight fast gait and the jump after it merged into one
    run-up phrase in RUNUP_P of such pairs."""
    out, i = [], 0
    while i < len(meas):
        m = meas[i]
        nxt = meas[i + 1] if i + 1 < len(meas) else None
        if (nxt is not None and nxt["name"] in _RUNUP_JUMPS and m["kind"] == "gait" and m["name"] != "walk"
                and m["path"] == "straight" and not m["backward"] and rng.random() < RUNUP_P):
            lead = _RUNUP[int(rng.integers(len(_RUNUP)))][form]
            out.append(f"{lead} {_action(nxt, rng, form)}")
            i += 2
            continue
        out.append(_action(m, rng, form, with_speed=with_speed))
        i += 1
    return out


def _and_list(items: list[str]) -> str:
    """"a", "a and b", "a, b and c"."""
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def _join(items: list[str], rng, gerund: bool = False) -> str:
    if len(items) == 1:
        return items[0]
    out = items[0]
    for it in items[1:]:
        out += ", " + str(rng.choice(_THEN_GERUND if gerund else _THEN)) + " " + it
    return out


def make_captions(clip: MotionClip, segments: list[dict], rng: np.random.Generator, species: str | None = None,
                  generic_p: float = 0.25) -> list[str]:
    """Six captions (one per style in :data:`STYLES`) for a clip from its executed segments and its measured motion."""
    meas = [m for m in measure(clip, segments) if not (m["kind"] != "gait" and m["end"] - m["start"] < 0.3)]
    # drop an inserted stand_up right before locomotion? keep: it happens.
    word = species if (species and rng.random() >= generic_p) else "animal"
    A = ("An" if word[0] in "aeiou" else "A") + f" {word}"
    The = f"The {word}"
    caps: list[str] = []
    # 0 short
    caps.append(f"{A} " + _join(_actions(meas, rng, 0), rng) + ".")
    # 1 one sentence on the kind of motion
    caps.append(f"{The} is " + _join(_actions(meas, rng, 1), rng, gerund=True) + ".")
    # 2 simple sentences with global movement
    sents = []
    for i, m in enumerate(meas):
        subj = The if i == 0 else str(rng.choice(["It", f"Then it", "Next it", f"Then the {word}"]))
        if m["kind"] == "gait":
            s = f"{subj} {_action(m, rng, 0, with_turn=False)}"
            sents.append(s + ".")
            if m["path"] != "straight":
                sents.append(f"It {_turn_phrase(m['path'], rng)}.")
        else:
            sents.append(f"{subj} {_BEH[m['name']][0]}.")
    caps.append(" ".join(sents))
    # 3 speed, style and sequence
    caps.append(f"{The} " + _join(_actions(meas, rng, 0, with_speed=True), rng) + ".")
    # 4 detailed motion
    det = []
    for m in meas:
        if m["kind"] == "gait":
            det.append(_action(m, rng, 2, with_speed=True))
        else:
            det.append(_BEH[m["name"]][2])
    caps.append(f"{The} " + "; then it ".join(det) + ".")
    # 5 motion type and path
    kinds = []
    for m in meas:
        g = _action(m, rng, 1, with_turn=False) if m["kind"] != "gait" else _GAIT[m["name"]][1]
        if g not in kinds:
            kinds.append(g)
    loco = [m for m in meas if m["kind"] == "gait"]
    if loco:
        paths = [_path_noun(m["path"], m["backward"]) for m in loco]
        path = " and then ".join(dict.fromkeys(paths))
        c5 = f"{_and_list(kinds).capitalize()}: {word if word == 'animal' else 'the ' + word} moves along {path}."
        c5 = c5.replace(": animal", ": the animal")
        if any(m["kind"] != "gait" for m in meas):
            c5 = c5[:-1] + ", stopping in place for the rest."
    elif any(m["name"] in ("jump_forward", "jump_over") for m in meas):
        c5 = f"{_and_list(kinds).capitalize()}: the {word} moves forward in one leap."
    else:
        c5 = f"{_and_list(kinds).capitalize()} in place: the {word} stays where it is."
    caps.append(c5)
    return [re.sub(r"\s+", " ", c).strip() for c in caps]


# ---- reading turns back from captions (the agreement check) ---------------------------------------------------
_TURN_RE = re.compile(r"\b(?:turn\w*|curv\w*|circl\w*|veer\w*|arc\w*|swing\w*)\b[^.;,:]*?"
                      r"\b(left|right|counterclockwise|clockwise)\b", re.IGNORECASE)


def caption_turns(text: str) -> set[str]:
    """The turn directions ("left"/"right") a caption states."""
    out = set()
    for m in _TURN_RE.finditer(text):
        w = m.group(1).lower()
        out.add({"counterclockwise": "left", "clockwise": "right"}.get(w, w))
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
