"""Programs: the list of segments that drives one synthesised clip, their validation, and a random sampler.

A segment is either locomotion in a gait (``Segment("trot", 3.0, speed=0.5, turn=90)``: 3 s of trot at the middle
of the trot's speed range while turning 90° to the animal's left; ``turn`` < 0 turns right, ±360 is a circle,
``backward=True`` backs up, ``speed_end`` ramps the speed) or a behaviour (``Segment("sit", 2.0)``). Durations are
seconds. A behaviour that needs the animal standing, after a sit or lie down, gets a ``stand_up`` inserted before it
(:func:`normalise`); a sitting animal lies down directly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, asdict

import numpy as np

from ...errors import KirinError
from .gaits import GAITS, MAX_FREQUENCY
from .trajectory import MAX_STANCE_TURN

BEHAVIOURS: tuple[str, ...] = (
    "sit", "lie_down", "stand_up", "rear_up", "jump_forward", "jump_up", "jump_over", "graze", "sniff",
    "look_left", "look_right", "look_around", "shake", "play_bow", "scratch", "stretch", "idle", "tail_wag",
    "stalk", "pounce", "buck", "paw_ground", "lie_side", "roll_over", "tail_raise", "tail_tuck",
)
# Behaviours that travel on the legs: the trajectory steps them in this gait (a stalk is a slow, crouched walk).
LOCOMOTING = {"stalk": "walk"}
# Posture a behaviour leaves the animal in (everything else ends standing).
END_POSTURE = {"sit": "sitting", "lie_down": "lying", "scratch": "sitting", "lie_side": "lying", "roll_over": "lying"}
# Behaviours that start from any posture (the rest need the animal standing).
ANY_POSTURE = {"stand_up", "idle", "tail_wag", "look_left", "look_right", "look_around", "tail_raise", "tail_tuck"}
# Behaviours that also start from sitting (a sitting animal lies down without standing up first).
FROM_SITTING = {"lie_down", "lie_side"}
# … or from lying (rolling over starts lying; a sternal animal can tip onto its side).
FROM_LYING = {"roll_over", "lie_side"}
MIN_DURATION = {"jump_forward": 1.2, "jump_up": 1.2, "jump_over": 1.4, "rear_up": 1.6, "lie_down": 1.6,
                "sit": 1.2, "stand_up": 1.0, "play_bow": 1.6, "scratch": 1.8, "stretch": 2.0, "shake": 1.2,
                "stalk": 2.0, "pounce": 1.6, "buck": 1.4, "paw_ground": 1.5, "lie_side": 2.0, "roll_over": 2.4}
# Who does what (everything else: every category): predators stalk and pounce, hoofed animals buck and paw.
ONLY = {"stalk": {"dog", "wolf", "fox", "husky", "shiba_inu", "cat", "cougar", "leopard", "panther", "tiger", "racoon",
                  "bear"},
        "pounce": {"dog", "wolf", "fox", "husky", "shiba_inu", "cat", "cougar", "leopard", "panther", "tiger"},
        "buck": {"horse", "zebra", "deer", "goat", "sheep", "cow", "alpaca", "moose"},
        "paw_ground": {"horse", "zebra", "cow", "goat", "deer", "alpaca", "boar", "pig", "dog", "moose"},
        "roll_over": {"dog", "wolf", "fox", "husky", "shiba_inu", "cat", "horse", "zebra", "bear", "pig", "goat"}}
MAX_SECONDS = 60.0
# Random programs: a turn of a walking or running animal changes the heading at 45-110 degrees a second (a
# 90-degree turn in about a second; a horse's lateral acceleration at a canter turn, 0.3-0.5 g at 5-7 m/s, gives
# 0.4-0.8 rad/s = 25-45 deg/s on a wide arc, a dog's cutting turn more: the band spans both) and takes at least
# MIN_TURN_S seconds.
TURN_RATE_DEG_S = (45.0, 110.0)
MIN_TURN_S = 0.8


@dataclass
class Segment:
    name: str                      # a gait (GAITS) or a behaviour (BEHAVIOURS)
    duration: float                # seconds
    speed: float = 0.5             # locomotion: level in the gait's speed range, 0…1
    speed_end: float | None = None # locomotion: level at the end (a speed change), default = speed
    turn: float = 0.0              # locomotion: degrees of heading change over the segment, + = left
    turn_start: float | None = None   # locomotion: seconds into the segment where the turn begins (None: at 0) …
    turn_seconds: float | None = None # … and how long it takes (None: the whole segment, as a circle does)
    backward: bool = False         # locomotion: back up (walk only)
    lead: str = "right"            # canter/gallop lead
    extra: dict = field(default_factory=dict)

    @property
    def is_gait(self) -> bool:
        return self.name in GAITS

    @property
    def locomotes(self) -> bool:
        """Travels on stepping legs: a gait, or a behaviour done in one (:data:`LOCOMOTING`)."""
        return self.name in GAITS or self.name in LOCOMOTING

    @property
    def gait(self) -> str:
        """The gait the legs step in (the segment's own, or the one its behaviour is done in)."""
        return LOCOMOTING.get(self.name, self.name)

    def to_dict(self) -> dict:
        d = asdict(self)
        return {k: v for k, v in d.items() if v not in (None, {}, False) or k in ("name", "duration")}


def as_segment(item) -> Segment:
    if isinstance(item, Segment):
        return item
    if isinstance(item, dict):
        return Segment(**item)
    if isinstance(item, (tuple, list)) and len(item) >= 2:
        return Segment(str(item[0]), item[1], **(item[2] if len(item) > 2 else {}))
    raise KirinError(f"A program segment must be a Segment, a dict or a (name, seconds) pair; got {item!r}.")


def validate(program) -> list[Segment]:
    """The program as a list of checked Segments; bad names or durations are one KirinError sentence."""
    segs = [as_segment(s) for s in program]
    if not segs:
        raise KirinError("The motion program is empty; give at least one segment such as ('walk', 2.0).")
    total = 0.0
    for s in segs:
        if s.name not in GAITS and s.name not in BEHAVIOURS:
            raise KirinError(f"Unknown behaviour or gait {s.name!r}; known: {', '.join(list(GAITS) + list(BEHAVIOURS))}.")
        try:
            d = float(s.duration)
        except (TypeError, ValueError):
            raise KirinError(f"The duration of segment {s.name!r} is {s.duration!r}, not a number of seconds.") from None
        if not math.isfinite(d) or d <= 0:
            raise KirinError(f"The duration of segment {s.name!r} is {s.duration!r}; it must be a positive number of seconds.")
        s.duration = d
        for label, v in (("speed", s.speed), ("speed_end", s.speed_end), ("turn", s.turn),
                         ("turn_start", s.turn_start), ("turn_seconds", s.turn_seconds)):
            if v is not None and not math.isfinite(float(v)):
                raise KirinError(f"The {label} of segment {s.name!r} is {v!r}; it must be a finite number.")
        if (s.turn_seconds is not None and s.turn_seconds <= 0) or (s.turn_start is not None and s.turn_start < 0):
            raise KirinError(f"The turn of segment {s.name!r} must start at or after 0 s and last a positive time.")
        if s.backward and s.name != "walk":
            raise KirinError(f"Only a walk can back up; segment {s.name!r} asked to go backward.")
        if s.lead not in ("left", "right"):
            raise KirinError(f"The lead of segment {s.name!r} is {s.lead!r}; it must be 'left' or 'right'.")
        total += d
    if total > MAX_SECONDS:
        raise KirinError(f"The motion program lasts {total:.1f} s; the synthesiser makes clips of at most {MAX_SECONDS:.0f} s.")
    return segs


def normalise(program) -> list[Segment]:
    """Validated segments with a ``stand_up`` inserted where a segment needs the animal standing."""
    out: list[Segment] = []
    posture = "standing"
    for s in validate(program):
        from_sit = (posture == "sitting" and s.name in FROM_SITTING) or (posture == "lying" and s.name in FROM_LYING)
        if posture != "standing" and (s.is_gait or s.name not in ANY_POSTURE) and not from_sit:
            out.append(Segment("stand_up", 1.0))
            posture = "standing"
        out.append(s)
        if s.is_gait or s.name not in ANY_POSTURE:
            posture = END_POSTURE.get(s.name, "standing")
        elif s.name == "stand_up":
            posture = "standing"
    return out


# ---- random programs ------------------------------------------------------------------------------------------
# Gaits a category plausibly uses (everything else walks and trots).
_GAITS_BY_KIND = {
    "horse": ("walk", "trot", "canter", "transverse_gallop", "pace"),
    "zebra": ("walk", "trot", "canter", "transverse_gallop"),
    "dog": ("walk", "trot", "canter", "rotary_gallop", "transverse_gallop", "pace", "bound"),
    "wolf": ("walk", "trot", "canter", "rotary_gallop", "transverse_gallop"),
    "fox": ("walk", "trot", "rotary_gallop", "bound", "pronk"),
    "cat": ("walk", "trot", "rotary_gallop", "bound"),
    "rabbit": ("walk", "bound", "pronk"),
    "deer": ("walk", "trot", "transverse_gallop", "bound", "pronk"),
    "goat": ("walk", "trot", "canter", "pronk", "bound"),
    "elephant": ("walk", "pace"),
    "hippo": ("walk", "trot"),
    "rhino": ("walk", "trot", "transverse_gallop"),
    "bear": ("walk", "pace", "trot", "rotary_gallop"),
    "cow": ("walk", "trot", "canter", "transverse_gallop"),
}
_KIND = {"moose": "deer", "sheep": "goat", "boar": "cow", "pig": "cow", "racoon": "cat", "panther": "cat",
         "leopard": "cat", "tiger": "cat", "cougar": "cat"}
_NO_JUMP = {"elephant", "hippo", "rhino"}


def gaits_for(category: str) -> tuple[str, ...]:
    kind = _KIND.get(category, category)
    return _GAITS_BY_KIND.get(kind, ("walk", "trot", "canter", "transverse_gallop"))


def sample_program(rng: np.random.Generator, category: str = "", min_seconds: float = 1.0,
                   max_seconds: float = 10.0) -> list[Segment]:
    """A random program of 1–4 segments lasting between ``min_seconds`` and ``max_seconds`` in total."""
    total = float(rng.uniform(min_seconds, max_seconds))
    gaits = gaits_for(category)
    behaviours = [b for b in BEHAVIOURS if not (category in _NO_JUMP and (b.startswith("jump") or b == "pounce"))
                  and (b not in ONLY or category in ONLY[b])]
    n = int(rng.integers(1, 5 if total > 4 else 3))
    weights = rng.dirichlet(np.full(n, 2.0))
    segs: list[Segment] = []
    prev_gait = None
    for i in range(n):
        dur = max(0.6, total * float(weights[i]))
        if rng.random() < 0.6:
            g = prev_gait if (prev_gait and rng.random() < 0.35) else str(rng.choice(gaits))
            turn = 0.0
            r = rng.random()
            if r < 0.45:
                turn = float(rng.choice([-1, 1])) * float(rng.uniform(30, 180))
            elif r < 0.52:
                turn = float(rng.choice([-1, 1])) * 360.0
            speed = float(rng.uniform(0.0, 1.0))
            speed_end = float(rng.uniform(0.0, 1.0)) if rng.random() < 0.2 else None
            backward = g == "walk" and rng.random() < 0.08
            if backward:
                turn *= 0.3
                dur = min(dur, 3.0)
            # A stance foot stays put while the body turns over it: keep the heading change per stance within
            # what the legs take (MAX_STANCE_TURN at the capped stride rate; the eased ends peak at 1.25 × mean).
            omega_max = MAX_STANCE_TURN * MAX_FREQUENCY / GAITS[g].duty
            dur = max(dur, math.radians(abs(turn)) / (0.8 * omega_max))
            # A turn short of a circle takes the time it takes (TURN_RATE_DEG_S), wherever it falls in the segment,
            # not the whole segment: spread over the segment, the heading changed at a rate a model learns, so 5 s
            # of "turns left" came out as 250-450 degrees (the held-out turn prompts; MODEL_CARD, fourth round).
            start = seconds = None
            if turn and abs(turn) < 360.0:
                seconds = min(dur, max(MIN_TURN_S, abs(turn) / float(rng.uniform(*TURN_RATE_DEG_S)),
                                       math.radians(abs(turn)) / (0.8 * omega_max)))
                start = float(rng.uniform(0.0, dur - seconds))
            segs.append(Segment(g, dur, speed=speed, speed_end=speed_end, turn=turn, backward=backward,
                                lead=str(rng.choice(["left", "right"])), turn_start=start, turn_seconds=seconds))
            prev_gait = g
        else:
            b = str(rng.choice(behaviours))
            segs.append(Segment(b, max(dur, MIN_DURATION.get(b, 0.8))))
            prev_gait = None
    return segs


RUNUP_JUMPS = ("jump_forward", "jump_over", "jump_up")


def runup_jump_program(rng: np.random.Generator, category: str = "") -> list[Segment]:
    """A run-up then a jump: 1.2–3 s of locomotion (a gait faster than a walk three times in four, mostly straight),
    one of :data:`RUNUP_JUMPS`, and in two of five a short gait or stand after it. :func:`sample_program` makes this
    composition in ~4 % of its programs; the dataset supplement (:mod:`kirin_core.data.supplement`) adds it on its own
    so that a model sees it more often (460 such clips did not yet teach the shipped network to jump after a run-up:
    models/MODEL_CARD.md)."""
    if category in _NO_JUMP:
        raise KirinError(f"A {category} does not jump in the synthesiser.")
    gaits = gaits_for(category)
    fast = [g for g in gaits if g != "walk"] or list(gaits)
    g = str(rng.choice(fast)) if rng.random() < 0.75 else "walk"
    turn = float(rng.choice([-1, 1])) * float(rng.uniform(10, 40)) if rng.random() < 0.25 else 0.0
    segs = [Segment(g, float(rng.uniform(1.2, 3.0)), speed=float(rng.uniform(0.3, 1.0)), turn=turn,
                    lead=str(rng.choice(["left", "right"])))]
    jump = str(rng.choice(RUNUP_JUMPS))
    segs.append(Segment(jump, max(float(rng.uniform(1.2, 2.4)), MIN_DURATION[jump])))
    if rng.random() < 0.4:
        if rng.random() < 0.5:
            segs.append(Segment(g, float(rng.uniform(0.6, 1.5)), speed=float(rng.uniform(0.2, 0.8)),
                                lead=str(rng.choice(["left", "right"]))))
        else:
            segs.append(Segment("idle", float(rng.uniform(0.6, 1.5))))
    return segs
