"""The held-out prompt set (``data/eval/heldout_prompts.jsonl``) and its judges: did the motion do what was typed?

The prompts were written separately from the caption grammar (no template, vocabulary list or code shared with
:mod:`kirin_core.data.captions`, which never reads this file) and are never trained on. Each line names a kind and
what the motion must show; the judges below read only joint positions (:func:`kirin_core.eval.realism.analyse`), so
they judge any clip the same way. Kinds: turn (net heading within ±45° of the prompt's, no more than one revolution
unless a circle is asked), speed (slow/fast pairs in the right order), gait (the footfall pattern shown), sit, lie,
still, backward, jump (a real flight), rear, graze (head down), look, wag, scratch, bow, shake, and sequence (the
first 40 % and the last 30 % of the clip each judged).
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np

from ..errors import KirinError
from ..fileio import save_text
from ..motion.clip import MotionClip
from .realism import ClipRealism, analyse, gait_family

DEFAULT_SET = Path(__file__).resolve().parents[2] / "data" / "eval" / "heldout_prompts.jsonl"
HEADING_TOLERANCE = 45.0
KINDS = ("turn", "speed", "gait", "sit", "lie", "still", "backward", "jump", "rear", "graze", "look", "wag",
         "scratch", "bow", "shake", "sequence")


def load_set(path: str | os.PathLike | None = None) -> list[dict]:
    p = Path(path) if path else DEFAULT_SET
    if not p.is_file():
        raise KirinError(f"The held-out prompt set {p} does not exist.")
    items = []
    for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
        except ValueError:
            raise KirinError(f"{p} line {i} is not JSON.") from None
        if d.get("kind") not in KINDS or not d.get("prompt") or not isinstance(d.get("expect"), dict):
            raise KirinError(f"{p} line {i} needs a kind (one of {', '.join(KINDS)}), a prompt and an expect object.")
        items.append(d)
    return items


def _moving(m: ClipRealism) -> bool:
    return m.froude_mean > 0.02


def _still(m: ClipRealism) -> bool:
    return m.froude_mean < 0.004 and len(m.strides) <= 1


def state_ok(m: ClipRealism, state: str) -> bool:
    """Whether a clip (or part of one) shows a state: moves, still, sit, lie, stand."""
    return {"moves": _moving(m), "still": _still(m), "stand": m.hip_low > 0.8 and m.withers_low > 0.8,
            "sit": sit_ok(m), "lie": m.withers_low < 0.55}[state]


def sit_ok(m: ClipRealism) -> bool:
    """Hips down (≤ 0.6 of standing), the front still up (withers ≥ 0.6): sitting, not lying."""
    return m.hip_low <= 0.6 and m.withers_low >= 0.6


def _part(clip: MotionClip, a: float, b: float) -> MotionClip:
    i, j = int(round(a * (clip.num_frames - 1))), int(round(b * (clip.num_frames - 1))) + 1
    return clip.copy(rotations=clip.rotations[i:j], root_translation=clip.root_translation[i:j])


def judge_clip(item: dict, clip: MotionClip, m: ClipRealism | None = None) -> tuple[bool, dict]:
    """Whether one clip does what the item asks, and the figures that decided it (speed pairs are judged later)."""
    m = m or analyse(clip)
    e, kind = item["expect"], item["kind"]
    fig: dict = {}
    if kind == "turn":
        h = m.heading_change
        fig["heading"] = h
        if "heading_abs" in e:
            ok = abs(abs(h) - e["heading_abs"]) <= HEADING_TOLERANCE
        else:
            ok = abs(h - e["heading"]) <= HEADING_TOLERANCE
        if not e.get("circle"):
            ok = ok and abs(h) <= 360.0
        return ok, fig
    if kind == "speed":
        fig["speed"] = m.speed
        return True, fig
    if kind == "gait":
        fig["gait"] = m.gait
        return gait_family(m.gait) == e["gait"] and _moving(m), fig
    if kind == "sequence":
        first, then = analyse(_part(clip, 0.0, 0.4)), analyse(_part(clip, 0.7, 1.0))
        fig.update(first_froude=first.froude_mean, then_froude=then.froude_mean, then_hip=then.hip_low)
        return state_ok(first, e["first"]) and state_ok(then, e["then"]), fig
    b = e["behaviour"]
    fig.update(hip=m.hip_low, withers=m.withers_low, froude=m.froude_mean)
    checks = {
        "sit": lambda: sit_ok(m),
        "lie": lambda: m.withers_low < 0.55,
        "still": lambda: _still(m),
        "backward": lambda: m.forward_speed < -0.05 * np.sqrt(9.81 * m.leg_length),
        "jump": lambda: m.airborne >= 0.1,
        "rear": lambda: m.withers_high >= 1.25 and m.front_lift >= 0.3,
        "head_down": lambda: m.mouth_low <= 0.5,
        "look": lambda: m.head_yaw >= 40.0,
        "wag": lambda: m.tail_yaw >= 30.0,
        "scratch": lambda: m.hind_lift >= 0.6,
        "bow": lambda: m.bow >= 0.3,
        "shake": lambda: m.shake >= 10.0,
    }
    fig.update(forward_speed=m.forward_speed, airborne=m.airborne, withers_high=m.withers_high,
               front_lift=m.front_lift, mouth_low=m.mouth_low, head_yaw=m.head_yaw, tail_yaw=m.tail_yaw,
               hind_lift=m.hind_lift, bow=m.bow, shake=m.shake)
    return bool(checks[b]()), fig


def score(items: list[dict], clips_by_id: dict[str, list[MotionClip]]) -> dict:
    """Per item the fraction of its samples that pass; per kind the mean; speed pairs by mean speed order."""
    per_item: dict[str, dict] = {}
    for it in items:
        clips = clips_by_id.get(it["id"], [])
        res = [judge_clip(it, c) for c in clips]
        per_item[it["id"]] = {"prompt": it["prompt"], "kind": it["kind"], "pass": float(np.mean([r[0] for r in res]))
                              if res else 0.0, "figures": [r[1] for r in res]}
    pairs: dict[str, dict[str, str]] = {}
    for it in items:
        if it["kind"] == "speed":
            pairs.setdefault(it["expect"]["pair"], {})[it["expect"]["rank"]] = it["id"]
    for pair in pairs.values():
        if {"slow", "fast"} <= set(pair):
            slow = [f["speed"] for f in per_item[pair["slow"]]["figures"]]
            fast = [f["speed"] for f in per_item[pair["fast"]]["figures"]]
            ok = float(np.mean(fast) > np.mean(slow)) if slow and fast else 0.0
            per_item[pair["slow"]]["pass"] = per_item[pair["fast"]]["pass"] = ok
    kinds: dict[str, float] = {}
    for k in KINDS:
        vals = [v["pass"] for v in per_item.values() if v["kind"] == k]
        if vals:
            kinds[k] = float(np.mean(vals))
    allv = [v["pass"] for v in per_item.values()]
    return {"kinds": kinds, "overall": float(np.mean(allv)) if allv else 0.0, "items": per_item}


def evaluate(model: str | None = None, samples: int = 3, seconds: float = 5.0, path: str | None = None,
             kinds: list[str] | None = None, say=lambda m: print(m, file=sys.stderr),
             candidates: int | None = None, steps: int | None = None) -> dict:
    """Generate every held-out prompt ``samples`` times through the run-time path (each sample the best of
    ``candidates`` draws, None: ``kirin generate``'s default; ``steps`` denoising steps, None: the model's) and score
    it."""
    from ..diffusion.generate import Generator
    from ..pipeline import generate_clips
    items = load_set(path)
    if kinds:
        items = [it for it in items if it["kind"] in kinds]
    gen = Generator(model)
    clips: dict[str, list[MotionClip]] = {}
    for i, it in enumerate(items):
        if i % 20 == 0:
            say(f"held-out prompts: {i}/{len(items)}")
        clips[it["id"]] = generate_clips(gen, it["prompt"], None, seconds, seed=0, variations=samples,
                                         say=lambda m: None, candidates=candidates, steps=steps)[0]
    return score(items, clips)


def to_markdown(res: dict) -> str:
    lines = ["| kind | prompts | pass |", "|---|---|---|"]
    for k, v in res["kinds"].items():
        n = sum(1 for it in res["items"].values() if it["kind"] == k)
        lines.append(f"| {k} | {n} | {v:.0%} |")
    lines.append(f"| **all** | {len(res['items'])} | {res['overall']:.0%} |")
    return "\n".join(lines)


def cli_eval_prompts(args) -> int:
    if args.samples < 1:
        raise KirinError("Give at least one sample per prompt (--samples).")
    if getattr(args, "candidates", None) is not None:
        from ..request import check_candidates
        check_candidates(args.candidates)
    steps = getattr(args, "steps", None)
    if steps is not None:
        from ..request import MAX_STEPS
        if not 1 <= steps <= MAX_STEPS:
            raise KirinError(f"--steps must be from 1 to {MAX_STEPS}; got {steps}.")
    res = evaluate(args.model, args.samples, args.seconds, args.set, args.kinds,
                   candidates=getattr(args, "candidates", None), steps=getattr(args, "steps", None))
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        save_text(out / "heldout.json", json.dumps(res, indent=1, default=float), overwrite=True)
        save_text(out / "heldout.md", to_markdown(res), overwrite=True)
    print(json.dumps(res, indent=1, default=float) if args.json else to_markdown(res))
    return 0


__all__ = ["DEFAULT_SET", "KINDS", "cli_eval_prompts", "evaluate", "judge_clip", "load_set", "score", "sit_ok",
           "state_ok", "to_markdown"]
