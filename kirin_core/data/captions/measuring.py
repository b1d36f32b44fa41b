"""The measured facts the captions say (:func:`measure`): per locomotion segment the root's heading change, speed in
body lengths per second and speed change, with the thresholds that band them (turn classes, :data:`SPEED_LIMITS`).
Apart from the wording so the facts a caption must agree with are defined once."""
from __future__ import annotations

import numpy as np

from ...motion.clip import MotionClip
from ..motion_checks import speed_between, turn_between
from ..synth.gaits import GAITS

TURN_MIN_DEG = 25.0
SLIGHT_DEG = 60.0            # a turn under this is "veers", "drifts"; from it "turns", "wheels"
UTURN_DEG = 150.0            # from here to CIRCLE_DEG the animal turns around ("makes a U-turn")
CIRCLE_DEG = 300.0
SPEED_LIMITS = (0.8, 2.0, 4.0)   # body lengths/s: slow | moderate | fast | very fast
SPEED_CHANGE = (1.3, 0.3)        # end/start speed ratio and difference (bl/s) that count as speeding up/slowing down


def _turn_band(turn: float) -> str:
    a = abs(turn)
    return "slight" if a < SLIGHT_DEG else "turn" if a < UTURN_DEG else "around" if a < CIRCLE_DEG else "circle"


# ---- measuring ---------------------------------------------------------------------------------------------------
def speed_band(bl_per_s: float) -> int:
    """0 slow, 1 moderate, 2 fast, 3 very fast (:data:`SPEED_LIMITS`, body lengths/s, either direction)."""
    return int(np.searchsorted(SPEED_LIMITS, abs(bl_per_s), side="right"))


def _speed_change(clip: MotionClip, start: float, end: float) -> str | None:
    d = end - start
    if d < 1.5:
        return None
    v0, v1 = speed_between(clip, start, start + 0.3 * d), speed_between(clip, end - 0.3 * d, end)
    if v0 <= 0 or v1 <= 0:
        return None
    ratio, diff = SPEED_CHANGE
    if v1 >= ratio * v0 and v1 - v0 >= diff:
        return "up"
    if v0 >= ratio * v1 and v0 - v1 >= diff:
        return "down"
    return None


def measure(clip: MotionClip, segments: list[dict]) -> list[dict]:
    """Per executed segment: its name and kind plus, for locomotion, the measured turn (deg, + left), speed (body
    lengths/s, signed), turn class ("left", "right", "circle_left", "circle_right", "straight") and, where the speed
    clearly changed over the segment, ``speed_change`` "up"/"down"."""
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
            change = _speed_change(clip, s["start"], s["end"])
            if change:
                d["speed_change"] = change
            if GAITS[s["name"]].lead:
                d["lead"] = s.get("lead", "right")
        else:
            d["facts"] = s.get("facts", {})
        out.append(d)
    return out
