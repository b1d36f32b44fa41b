"""Behaviours as keyframed pose targets (channels in :mod:`.channels`), eased from the state the previous segment
left, with small seeded variations of amplitude and timing. Times are fractions of the segment's duration.
"""
from __future__ import annotations

import numpy as np

from ...body.legs import LEG_NAMES
from ...errors import KirinError
from .channels import LEG_CHANNELS, smoothstep  # noqa: F401  (smoothstep re-exported for callers)

_FRONT_TUCK = {"w": 1.0, "a0": -0.7, "a1": 0.9, "a2": 1.3}
_HIND_TUCK = {"w": 1.0, "a0": -0.8, "a1": 1.2, "a2": -1.1}
_FRONT_REACH = {"w": 1.0, "a0": -1.15, "a1": -0.15, "a2": 0.1}       # fore legs stretched forward on the ground
_HIND_FOLD = {"w": 1.0, "a0": -1.0, "a1": 1.9, "a2": -1.6, "abd": 0.35}
_STAND = {"dz": 0.0, "pitch": 0.0, "roll": 0.0, "spine_pitch": 0.0, "spine_yaw": 0.0, "spine_roll": 0.0,
          "neck_pitch": 0.0, "neck_yaw": 0.0, "neck_roll": 0.0, "head_pitch": 0.0, "head_yaw": 0.0,
          "tail_pitch": 0.0, "tail_yaw": 0.0, "ground": 0.0, "wag": 0.0, "shake": 0.0, "chew": 0.0, "breath": 0.0,
          "sniff": 0.0, "scratch": 0.0}


def _legs(which: str, values: dict[str, float]) -> dict[str, float]:
    legs = {"front": ("LF", "RF"), "hind": ("LH", "RH"), "all": LEG_NAMES}.get(which, (which,))
    out = {}
    for leg in legs:
        for k, v in values.items():
            out[f"{leg}_{k}"] = -v if (k == "abd" and leg.startswith("R")) else v
    return out


def _neutral_legs() -> dict[str, float]:
    return _legs("all", {c: 0.0 for c in LEG_CHANNELS})


def _merge(*ds: dict[str, float]) -> dict[str, float]:
    out: dict[str, float] = {}
    for d in ds:
        out.update(d)
    return out


STAND = _merge(_STAND, _neutral_legs())
# Sitting on the haunches: the hips sink to about a quarter of standing height (a sitting dog's hips are at
# 0.1–0.2 of standing, its hip joints a little higher) while the body moves back over the hind paws, the hocks and
# metatarsi flat on the ground, the stifles forward and up, the trunk raised ~35° on straight fore legs, the tail
# lifted against the trunk's pitch so it lies along the ground instead of going through it.
SIT = _merge({"fwd": -0.2, "dz": -0.7, "pitch": 0.6, "neck_pitch": 0.1, "head_pitch": -0.1, "tail_pitch": 0.6,
              "ground": 0.0}, _legs("hind", {"phi": -1.3, "w": 0.0}), _legs("front", {"w": 0.0}))
# The scratching hind leg's override (hip, stifle, hock angles and abduction, mirrored on the right): chosen so the paw
# comes up to the neck (0.18 body lengths from it at the top, held above 0.12 bl for 0.6–0.7 s of a 3-s scratch in a
# dog, cat and horse); the earlier pose swung the leg forward along the ground (paw lift ≤ 0.09 bl).
SCRATCH_LEG = {"a0": -0.8, "a1": -1.2, "a2": 0.0, "abd": 0.35}
LIE = _merge({"dz": -0.7, "pitch": 0.0, "ground": 1.0, "neck_pitch": 0.2, "head_pitch": -0.15, "tail_pitch": -0.2,
              "breath": 1.0}, _legs("front", _FRONT_REACH), _legs("hind", _HIND_FOLD))


def behaviour_keys(name: str, duration: float, rng: np.random.Generator, morph) -> tuple[list, dict]:
    """Keyframes ``[(seconds, {channel: value})]`` of a behaviour and facts about it (``{"side": "left"}``…)."""
    s = float(rng.uniform(0.85, 1.15))          # amplitude variation
    facts: dict = {}
    k: list[tuple[float, dict]]
    if name == "idle":
        k = [(0.3, {"breath": 1.0, "neck_yaw": float(rng.uniform(-0.1, 0.1)), "wag": 0.0}), (1.0, {"breath": 1.0})]
    elif name == "tail_wag":
        k = [(0.15, {"wag": s, "tail_pitch": 0.35 * s, "breath": 0.5}), (0.85, {"wag": s}), (1.0, {"wag": 0.3})]
    elif name in ("look_left", "look_right"):
        sign = 1.0 if name == "look_left" else -1.0
        k = [(0.3, {"neck_yaw": sign * 0.75 * s, "head_yaw": sign * 0.4 * s, "neck_pitch": 0.1}),
             (0.7, {"neck_yaw": sign * 0.75 * s}), (1.0, {"neck_yaw": 0.0, "head_yaw": 0.0, "neck_pitch": 0.0})]
        facts["side"] = "left" if sign > 0 else "right"
    elif name == "look_around":
        first = 1.0 if rng.random() < 0.5 else -1.0
        k = [(0.22, {"neck_yaw": first * 0.75 * s, "head_yaw": first * 0.35 * s, "neck_pitch": 0.1}),
             (0.38, {"neck_yaw": first * 0.75 * s}),
             (0.62, {"neck_yaw": -first * 0.75 * s, "head_yaw": -first * 0.35 * s}),
             (0.8, {"neck_yaw": -first * 0.75 * s}), (1.0, {"neck_yaw": 0.0, "head_yaw": 0.0, "neck_pitch": 0.0})]
        facts["first"] = "left" if first > 0 else "right"
    elif name == "graze":
        down = {"neck_pitch": -1.0 * s, "head_pitch": -0.5, "pitch": -0.08, "dz": -0.05}
        k = [(0.3, _merge(down, {"chew": 0.0})), (0.4, {"chew": 1.0}), (0.85, _merge(down, {"chew": 1.0})),
             (1.0, {"neck_pitch": -0.35, "head_pitch": -0.2, "pitch": 0.0, "dz": 0.0, "chew": 0.0})]
    elif name == "sniff":
        down = {"neck_pitch": -0.85 * s, "head_pitch": -0.45, "pitch": -0.06}
        k = [(0.25, _merge(down, {"sniff": 1.0})), (0.85, _merge(down, {"sniff": 1.0})),
             (1.0, {"neck_pitch": -0.2, "head_pitch": -0.1, "pitch": 0.0, "sniff": 0.0})]
    elif name == "shake":
        k = [(0.1, {"shake": s, "neck_pitch": 0.1}), (0.8, {"shake": s}), (1.0, {"shake": 0.0, "neck_pitch": 0.0})]
    elif name == "sit":
        k = [(0.7, SIT), (1.0, {"breath": 1.0})]
    elif name == "lie_down":
        mid = _merge({"dz": -0.35, "pitch": 0.3}, _legs("hind", {"phi": -1.1}))
        k = [(0.35, mid), (0.8, LIE), (1.0, {"breath": 1.0})]
    elif name == "stand_up":
        k = [(0.75, STAND), (1.0, {})]
    elif name == "rear_up":
        up = _merge({"pitch": 0.95 * s, "dz": 0.05, "neck_pitch": 0.15, "tail_pitch": -0.4}, _legs("front", _FRONT_TUCK),
                    _legs("hind", {"phi": 0.0}))
        k = [(0.18, {"dz": -0.12, "pitch": -0.05}), (0.45, up), (0.65, up),
             (0.95, _merge({"pitch": 0.0, "dz": 0.0, "neck_pitch": 0.0, "tail_pitch": 0.0},
                           _legs("front", {"w": 0.0, "a0": 0.0, "a1": 0.0, "a2": 0.0})))]
    elif name in ("jump_forward", "jump_up", "jump_over"):
        dist = {"jump_forward": 1.3, "jump_up": 0.0, "jump_over": 1.6}[name] * float(rng.uniform(0.8, 1.2))
        height = {"jump_forward": 0.55, "jump_up": 0.9, "jump_over": 1.1}[name] * s
        tuck = 1.0 if name != "jump_over" else 1.3
        air = _merge({"dz": height, "pitch": 0.0, "fwd": 0.5 * dist}, _legs("front", {k2: v * tuck if k2 != "w" else v
                                                                                      for k2, v in _FRONT_TUCK.items()}),
                     _legs("hind", {k2: v * tuck if k2 != "w" else v for k2, v in _HIND_TUCK.items()}))
        k = [(0.22, {"dz": -0.25, "pitch": -0.05, "tail_pitch": 0.2}),
             (0.3, {"dz": 0.0, "pitch": 0.2, "fwd": 0.05 * dist}),
             (0.45, air),
             (0.6, _merge({"dz": 0.0, "pitch": -0.15, "fwd": dist}, _legs("all", {"w": 0.0, "a0": 0.0, "a1": 0.0,
                                                                                     "a2": 0.0}))),
             (0.7, {"dz": -0.18, "pitch": 0.0}), (0.9, {"dz": 0.0, "tail_pitch": 0.0})]
        facts.update(distance=dist, height=height)
    elif name == "play_bow":
        bow = _merge({"pitch": -0.45 * s, "dz": -0.05, "neck_pitch": 0.35, "head_pitch": 0.1, "tail_pitch": 0.6,
                      "wag": 1.0}, _legs("front", _FRONT_REACH))
        k = [(0.35, bow), (0.75, bow), (1.0, _merge({"pitch": 0.0, "dz": 0.0, "neck_pitch": 0.0, "head_pitch": 0.0,
                                                     "tail_pitch": 0.2, "wag": 0.3},
                                                    _legs("front", {"w": 0.0, "a0": 0.0, "a1": 0.0, "a2": 0.0})))]
    elif name == "scratch":                    # sits, brings one hind paw up to the ear and scratches
        side = "LH" if rng.random() < 0.5 else "RH"
        leg = {"w": 1.0, **SCRATCH_LEG, "abd": SCRATCH_LEG["abd"] * (1 if side == "LH" else -1)}
        yaw = 0.45 if side == "LH" else -0.45
        raised = _merge({f"{side}_{c}": v for c, v in leg.items()},
                        {"scratch": 1.0, "neck_yaw": yaw, "neck_roll": 0.3 * np.sign(yaw)})
        # the paw stays up for the whole bout (keyed again at its end: an unkeyed channel would ease back down
        # from the raise onwards, and the paw was on the floor again by 0.6 of the segment)
        k = [(0.3, SIT), (0.42, raised), (0.88, raised),
             (1.0, _merge({f"{side}_w": 0.0, f"{side}_a0": 0.0, f"{side}_a1": 0.0, f"{side}_a2": 0.0,
                           f"{side}_abd": 0.0}, {"scratch": 0.0, "neck_yaw": 0.0, "neck_roll": 0.0}))]
        facts["side"] = "left" if side == "LH" else "right"
    elif name == "stretch":
        bow = _merge({"pitch": -0.35 * s, "neck_pitch": 0.25, "tail_pitch": 0.3}, _legs("front", _FRONT_REACH))
        k = [(0.3, bow), (0.5, bow),
             (0.75, _merge({"pitch": 0.12, "neck_pitch": 0.1, "tail_pitch": 0.0},
                           _legs("front", {"w": 0.0, "a0": 0.0, "a1": 0.0, "a2": 0.0}),
                           _legs("hind", {"phi": 0.25}))),
             (1.0, _merge({"pitch": 0.0, "neck_pitch": 0.0}, _legs("hind", {"phi": 0.0})))]
    elif name == "stalk":
        # a slow, crouched walk (the trajectory steps it): belly low, head level and forward, tail low
        crouch = {"dz": -0.28 * s, "pitch": -0.03, "neck_pitch": -0.3, "head_pitch": 0.25, "tail_pitch": -0.25,
                  "tail_yaw": 0.0, "wag": 0.0}
        k = [(min(0.3, 0.6 / duration), crouch), (1.0, crouch)]
    elif name == "pounce":
        dist = 0.9 * float(rng.uniform(0.8, 1.2))
        height = 0.3 * s
        crouch = {"dz": -0.32, "pitch": -0.06, "neck_pitch": -0.25, "head_pitch": 0.25, "tail_pitch": -0.15}
        air = _merge({"dz": height, "pitch": 0.05, "fwd": 0.5 * dist}, _legs("front", {"w": 1.0, "a0": -0.9,
                                                                                   "a1": 0.2, "a2": 0.3}),
                     _legs("hind", _HIND_TUCK))
        k = [(0.25, crouch), (0.32, {"roll": 0.05, "tail_yaw": 0.3}), (0.38, {"roll": -0.05, "tail_yaw": -0.3}),
             (0.44, {"roll": 0.0, "tail_yaw": 0.0, "dz": -0.34}),
             (0.5, {"dz": 0.0, "pitch": 0.25, "fwd": 0.05 * dist}), (0.6, air),
             (0.7, _merge({"dz": -0.12, "pitch": -0.3, "fwd": dist}, _legs("all", {"w": 0.0, "a0": 0.0, "a1": 0.0,
                                                                                  "a2": 0.0}))),
             (0.88, {"dz": -0.18, "pitch": -0.1, "neck_pitch": -0.35}),
             (1.0, {"dz": 0.0, "pitch": 0.0, "neck_pitch": 0.0, "head_pitch": 0.0, "tail_pitch": 0.0})]
        facts.update(distance=dist, height=height)
    elif name == "buck":
        # the hindquarters thrown up and both hind legs kicked back while the fore legs stay planted
        kick = _merge({"pitch": -0.3 * s, "dz": 0.25 * s, "neck_pitch": -0.35, "tail_pitch": 0.5},
                      _legs("hind", {"w": 1.0, "a0": 0.9, "a1": -0.5, "a2": 0.4}))
        down = _merge({"pitch": 0.0, "dz": 0.0, "neck_pitch": -0.1, "tail_pitch": 0.1},
                      _legs("hind", {"w": 0.0, "a0": 0.0, "a1": 0.0, "a2": 0.0}))
        k = [(0.15, {"dz": -0.08, "pitch": 0.08}), (0.32, kick), (0.48, down), (0.66, kick), (0.84, down),
             (1.0, {"dz": 0.0, "neck_pitch": 0.0, "tail_pitch": 0.0})]
    elif name == "paw_ground":
        side = "LF" if rng.random() < 0.5 else "RF"
        up = {f"{side}_w": 1.0, f"{side}_a0": -0.55, f"{side}_a1": 0.7, f"{side}_a2": 0.4}
        scrape = {f"{side}_w": 1.0, f"{side}_a0": 0.25, f"{side}_a1": 0.0, f"{side}_a2": 0.0}
        k = [(0.12, _merge(up, {"neck_pitch": -0.35, "head_pitch": -0.1})), (0.26, scrape), (0.4, up), (0.54, scrape),
             (0.68, up), (0.8, scrape),
             (0.95, {f"{side}_w": 0.0, f"{side}_a0": 0.0, f"{side}_a1": 0.0, f"{side}_a2": 0.0, "neck_pitch": 0.0,
                     "head_pitch": 0.0})]
        facts["side"] = "left" if side == "LF" else "right"
    elif name in ("lie_side", "roll_over"):
        side = 1.0 if rng.random() < 0.5 else -1.0
        flat = _merge({"dz": -0.75, "pitch": 0.0, "ground": 1.0, "neck_pitch": 0.0, "head_pitch": 0.0,
                       "tail_pitch": 0.0, "breath": 1.0},
                      _legs("front", {"w": 1.0, "a0": -0.35, "a1": 0.2, "a2": 0.2, "abd": 0.0}),
                      _legs("hind", {"w": 1.0, "a0": -0.3, "a1": 0.4, "a2": -0.3, "abd": 0.0}))
        if name == "lie_side":
            k = [(0.3, _merge(LIE, {"pitch": 0.0})), (0.65, _merge(flat, {"roll": side * 1.35})), (1.0, {"breath": 1.0})]
        else:
            # sternal → on its side → over the back (legs up) → the other side; then the roll angle is wrapped by
            # one turn by two keys at the same instant (interpolate_keys jumps there; the rotation is the same)
            tucked = _merge(flat, _legs("all", {"w": 1.0, "a0": -0.6, "a1": 1.2, "a2": -0.4}))
            far = side * (2 * np.pi - 1.35)
            k = [(0.2, LIE), (0.38, _merge(flat, {"roll": side * 1.35})), (0.55, _merge(tucked, {"roll": side * np.pi})),
                 (0.75, _merge(flat, {"roll": far})), (0.86, {"roll": far}), (0.86, {"roll": far - side * 2 * np.pi}),
                 (1.0, {"breath": 1.0})]
        facts["side"] = "left" if side > 0 else "right"
    elif name == "tail_raise":
        k = [(0.3, {"tail_pitch": 0.9 * s, "wag": 0.0}), (0.85, {"tail_pitch": 0.9 * s}), (1.0, {"tail_pitch": 0.5})]
    elif name == "tail_tuck":
        tuck = {"tail_pitch": -1.1 * s, "wag": 0.0, "neck_pitch": -0.15, "dz": -0.05}
        k = [(0.3, tuck), (0.85, tuck), (1.0, {"tail_pitch": -0.6, "neck_pitch": 0.0, "dz": 0.0})]
    else:
        raise KirinError(f"Unknown behaviour {name!r}.")
    return [(float(t) * duration, v) for t, v in k], facts


def locomotion_keys(duration: float) -> list:
    """Locomotion eases every posture channel back to standing over its first 0.4 s (the gait adds its motion)."""
    return [(min(0.4, 0.5 * duration), STAND)]
