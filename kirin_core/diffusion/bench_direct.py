"""``kirin bench direct [--seeds N] [--json]``: how well directing (:mod:`kirin_core.diffusion.direct`) meets its
targets (issue 23), each figure beside the same figure unconstrained, measured in one run on the shipped denoiser.

- **Path**: an 8 m S-curve in 5 s — the root's largest distance from the drawn path in % of the path's length
  (target ≤ 2 %) and the heading's largest angle from the path's tangent while moving (≤ 15°).
- **Marks**: two places and a heading — position error in % of body length (≤ 2 %) and heading error (≤ 10°).
- **Joins and in-betweens**: the largest per-frame joint acceleration in the join windows of a 3-prompt sequence
  and at the ends of an in-between, against the 99th percentile of the same figure over our training data's clips
  (synthesised here, :func:`kirin_core.data.dataset.make_clip`): target ≤ 1×.
- **Skating**: the paws' ground speed where the network says they are planted, before foot locking, constrained vs
  free (target: no worse than free, within 10 %).
- **Semantics**: the gait the prompt asks for (footfall pattern, :mod:`kirin_core.eval.realism`) on the path and
  marks samples, and the sequence's last state (lying), against the same prompts unconstrained.
- **Speed**: a constrained 4 s motion over an unconstrained one, same seed, median of repeats (target ≤ 2×).
"""
from __future__ import annotations

import json
import time
from typing import Callable

import numpy as np

from ..motion.clip import MotionClip
from ..motion.features import FOOT_INDICES, SLICES, encode, initial_state, wrap_angle
from ..motion.generated import FPS, decode_features, rest_from_features
from ..motion.jerk import frame_accel
from . import direct as D

PATH_PROMPT = "A dog trots along."
MARKS_PROMPT = "A dog walks forward."
SEQUENCE = [("A dog trots forward.", 4.0), ("The dog stops and looks around.", 3.0), ("The dog lies down.", 3.0)]
DATA_CLIPS = 24
TARGETS = {"path_error_pct": 2.0, "path_heading_deg": 15.0, "mark_error_pct_bl": 2.0, "mark_heading_deg": 10.0,
           "join_accel_over_p99": 1.0, "skating_over_free": 1.1, "time_ratio": 2.0}


def _clip(feats: np.ndarray, start=(0.0, 0.0, 0.0)) -> MotionClip:
    from ..body.model import template_rest_joints
    return decode_features(feats, rest_from_features(feats, template_rest_joints(None)), start=start)


def data_accel_p99(clips: int = DATA_CLIPS, seed: int = 0) -> float:
    """The 99th percentile of :func:`frame_accel` over ``clips`` clips of our training data (kirin data build's
    synthesiser, its first clips for ``seed``)."""
    from ..data.dataset import make_clip
    vals = [frame_accel(make_clip(seed, i, clips)[0]) for i in range(clips)]
    return float(np.percentile(np.concatenate(vals), 99))


def skating(clip: MotionClip, feats: np.ndarray) -> float:
    """The paws' ground speed (body lengths/s) on the frames the contact block says they are planted, before foot
    locking: what a constraint costs in sliding."""
    p = clip.joint_positions()[:, FOOT_INDICES, :2]
    speed = np.linalg.norm(np.diff(p, axis=0), axis=2) * clip.fps / clip.body_length()
    contact = feats[:-1, SLICES["foot_contacts"]] > 0.5
    return float(speed[contact].mean()) if contact.any() else float("nan")


def ground_speed(clip: MotionClip) -> float:
    """The root's mean ground speed in body lengths per second."""
    xy = clip.root_positions()[:, :2]
    return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).mean()) * clip.fps / clip.body_length() \
        if clip.num_frames > 1 else 0.0


def locked_skating(feats: np.ndarray, start=(0.0, 0.0, 0.0)) -> float:
    """The same figure on the clip as ``kirin direct`` writes it (foot-locked, :func:`generated_clip`), on the frames
    its foot lock plants: what the artist sees."""
    from ..body.model import template_rest_joints
    from ..motion.generated import generated_clip, generated_contacts
    clip = generated_clip(feats, rest_from_features(feats, template_rest_joints(None)), start=start)
    p = clip.joint_positions()[:, FOOT_INDICES, :2]
    speed = np.linalg.norm(np.diff(p, axis=0), axis=2) * clip.fps / clip.body_length()
    planted = generated_contacts(feats, clip)[:-1]
    return float(speed[planted].mean()) if planted.any() else float("nan")


def path_errors(root_xy: np.ndarray, yaw: np.ndarray, points: np.ndarray) -> tuple[float, float]:
    """(largest root distance from the polyline ``points`` in % of its length, largest heading angle from the
    tangent of the nearest path point while the root moves, degrees)."""
    seg_a, seg_b = points[:-1], points[1:]
    d = seg_b - seg_a
    length = float(np.linalg.norm(d, axis=1).sum())
    w = np.clip(np.einsum("tsk,sk->ts", root_xy[:, None] - seg_a[None], d) / np.einsum("sk,sk->s", d, d), 0, 1)
    near = seg_a[None] + w[..., None] * d[None]
    dist = np.linalg.norm(root_xy[:, None] - near, axis=2)
    seg = np.argmin(dist, axis=1)
    tangent = np.arctan2(d[seg, 0], -d[seg, 1])                  # ψ = 0 faces −Y, + to the left
    moving = np.r_[np.linalg.norm(np.diff(root_xy, axis=0), axis=1) * FPS > 0.2, False]
    err = np.abs(np.degrees(wrap_angle(yaw - tangent)))[moving]
    return 100.0 * float(dist.min(1).max()) / length, float(err.max()) if err.size else 0.0


def _gait(clip: MotionClip) -> str:
    from ..eval.realism import analyse, gait_family
    return gait_family(analyse(clip).gait)


def _lying_at_end(clip: MotionClip) -> bool:
    from ..eval.heldout import _part, state_ok
    from ..eval.realism import analyse
    return bool(state_ok(analyse(_part(clip, 0.7, 1.0)), "lie"))


def run(seeds: int = 2, repeats: int = 3, model: str | None = None,
        say: Callable[[str], None] = lambda m: None) -> dict:
    """Every figure of the module docstring, per seed, and the medians against the targets."""
    from .generate import Generator
    gen = Generator(model)
    quiet = lambda m: None  # noqa: E731
    u = np.linspace(0.0, 1.0, 40)
    s_curve = np.stack([1.5 * np.sin(2 * np.pi * u), 8.0 * u], 1)
    ov = int(round(D.OVERLAP * FPS))
    say("data: per-frame joint acceleration of our training clips")
    p99 = data_accel_p99()
    rows = []
    for seed in range(int(seeds)):
        say(f"seed {seed}: path, marks, sequence, in-between")
        r: dict = {"seed": seed}
        pf, start = D.path_features(gen, PATH_PROMPT, s_curve, 5.0, seed, say=quiet)
        pc = _clip(pf, start)
        yaw, xy = D.root_track(pf, start)
        r["path_error_pct"], r["path_heading_deg"] = path_errors(pc.root_positions()[:, :2], yaw, s_curve)
        free = gen.features(gen.conditions(PATH_PROMPT, None, quiet), 5.0, seed=seed)[0]
        fc = _clip(free)
        r["path_skating"], r["path_skating_free"] = skating(pc, pf), skating(fc, free)
        r["path_skating_locked"], r["path_skating_locked_free"] = locked_skating(pf, start), locked_skating(free)
        r["path_speed"], r["path_speed_free"] = ground_speed(pc), ground_speed(fc)
        r["path_gait"], r["path_gait_free"] = _gait(pc), _gait(fc)

        marks = D.check_marks([{"time": 3.0, "at": [1.0, -2.5]},
                               {"time": 6.0 - 1 / FPS, "at": [2.0, -1.0], "facing": 180}], int(6 * FPS))
        mf = D.marks_features(gen, MARKS_PROMPT, 6.0, marks, seed, say=quiet)
        mc = _clip(mf)
        myaw, _ = D.root_track(mf, (0.0, 0.0, 0.0))
        bl = mc.body_length()
        r["mark_error_pct_bl"] = 100.0 * max(float(np.linalg.norm(mc.root_positions()[m["frame"], :2] - m["at"]))
                                             for m in marks) / bl
        r["mark_heading_deg"] = max(abs(float(np.degrees(wrap_angle(myaw[m["frame"]] - m["facing"]))))
                                    for m in marks if m["facing"] is not None)
        mfree = gen.features(gen.conditions(MARKS_PROMPT, None, quiet), 6.0, seed=seed)[0]
        mfc = _clip(mfree)
        r["mark_skating"], r["mark_skating_free"] = skating(mc, mf), skating(mfc, mfree)
        r["mark_speed"], r["mark_speed_free"] = ground_speed(mc), ground_speed(mfc)
        r["mark_gait"], r["mark_gait_free"] = _gait(mc), _gait(mfc)

        sf = D.sequence_features(gen, SEQUENCE, seed, say=quiet)
        sc = _clip(sf)
        acc = frame_accel(sc)
        joins, t = [], 0
        for _, s in SEQUENCE[:-1]:
            t += int(round(s * FPS))
            joins.append(t - ov)
        r["join_accel_over_p99"] = max(float(acc[max(j - 2, 0):j + ov].max()) for j in joins) / p99
        r["sequence_lies_at_end"] = _lying_at_end(sc)
        lie_free = _clip(gen.features(gen.conditions(SEQUENCE[-1][0], None, quiet), 3.0, seed=seed)[0])
        r["lies_free"] = _lying_at_end(lie_free)

        a = _clip(gen.features(gen.conditions("A dog trots forward.", None, quiet), 3.0, seed=seed)[0])
        b = _clip(gen.features(gen.conditions("A dog lies on the ground.", None, quiet), 3.0, seed=seed + 1)[0])
        ib, ib_start = D.inbetween_features(gen, "The dog lies down.", a, b, 3.0, seed, say=quiet)
        ic = _clip(ib, ib_start)
        # b's frames put where the in-between ends (b was generated at the origin)
        b_there = _clip(encode(b), initial_state(ic.copy(rotations=ic.rotations[-1:],
                                                             root_translation=ic.root_translation[-1:])))
        whole = np.concatenate([a.joint_positions()[-3:], ic.joint_positions()[1:-1], b_there.joint_positions()[:3]])
        jolt = np.linalg.norm(np.diff(whole, 2, axis=0), axis=2).max(1) * FPS ** 2 / ic.body_length()
        r["inbetween_accel_over_p99"] = float(max(jolt[:4].max(), jolt[-4:].max())) / p99
        rows.append(r)

    say("speed: constrained and free 4-s motions")
    pts4 = s_curve * 0.5
    cond = gen.conditions(PATH_PROMPT, None, quiet)
    times_free, times_path = [], []
    for i in range(max(int(repeats), 1)):
        t0 = time.perf_counter()
        gen.features(cond, 4.0, seed=i)
        times_free.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        D.path_features(gen, PATH_PROMPT, pts4, 4.0, i, say=quiet)
        times_path.append(time.perf_counter() - t0)
    summary = {
        "path_error_pct": max(r["path_error_pct"] for r in rows),
        "path_heading_deg": max(r["path_heading_deg"] for r in rows),
        "mark_error_pct_bl": max(r["mark_error_pct_bl"] for r in rows),
        "mark_heading_deg": max(r["mark_heading_deg"] for r in rows),
        "join_accel_over_p99": max(max(r["join_accel_over_p99"], r["inbetween_accel_over_p99"]) for r in rows),
        "skating_over_free": max(max(r["path_skating"] / r["path_skating_free"],
                                     r["mark_skating"] / r["mark_skating_free"]) for r in rows),
        "time_ratio": float(np.median(times_path) / np.median(times_free)),
    }
    # the same skating per distance travelled: a path timed faster than the prompt's own pace makes the paws slide
    # more per second as free generation does at that speed (not a target; it says how much is the speed)
    def per_distance(sk: float, v: float) -> float:            # a sample that stands still has no distance
        return np.float64(sk) / v if v > 0 else np.float64("nan")
    per_travel = np.nanmax([[per_distance(r[f"{k}_skating"], r[f"{k}_speed"])
                             / per_distance(r[f"{k}_skating_free"], r[f"{k}_speed_free"]) for k in ("path", "mark")]
                            for r in rows])
    semantics = {
        "trot on the path": (sum(r["path_gait"] == "trot" for r in rows), sum(r["path_gait_free"] == "trot"
                                                                             for r in rows)),
        "walk with marks": (sum(r["mark_gait"] == "walk" for r in rows), sum(r["mark_gait_free"] == "walk"
                                                                            for r in rows)),
        "lying after the sequence": (sum(r["sequence_lies_at_end"] for r in rows), sum(r["lies_free"] for r in rows)),
    }
    return {"seeds": int(seeds), "data_accel_p99_bl_s2": p99, "rows": rows, "summary": summary,
            "targets": TARGETS, "met": {k: bool(summary[k] <= TARGETS[k]) for k in TARGETS},
            "skating_per_travel_over_free": float(per_travel),
            "semantics": {k: {"constrained": a, "free": b, "of": int(seeds)} for k, (a, b) in semantics.items()},
            "seconds": {"free_4s": float(np.median(times_free)), "path_4s": float(np.median(times_path))}}


def to_markdown(res: dict) -> str:
    names = {"path_error_pct": "path: root off the path, % of its length (worst frame)",
             "path_heading_deg": "path: heading off the tangent while moving, ° (worst frame)",
             "mark_error_pct_bl": "marks: position off, % of body length", "mark_heading_deg": "marks: heading off, °",
             "join_accel_over_p99": "joins / in-betweens: peak joint acceleration ÷ data p99",
             "skating_over_free": "skating constrained ÷ free (worst)", "time_ratio": "time: constrained ÷ free 4 s"}
    lines = [f"Directing, {res['seeds']} seeds (data p99 joint acceleration {res['data_accel_p99_bl_s2']:.0f} bl/s²)",
             "", "| measure | value | target | met |", "|---|---|---|---|"]
    for k, name in names.items():
        lines.append(f"| {name} | {res['summary'][k]:.3g} | ≤ {res['targets'][k]:g} | "
                     f"{'yes' if res['met'][k] else 'no'} |")
    lines += ["", "| semantics | constrained | free |", "|---|---|---|"]
    for k, v in res["semantics"].items():
        lines.append(f"| {k} | {v['constrained']}/{v['of']} | {v['free']}/{v['of']} |")
    rows = res["rows"]
    lines += ["", "Skating (bl/s, paws planted): the network's paws on the path {:.3f} (free {:.3f}); as written, "
              "foot-locked, {:.3f} (free {:.3f}).".format(*(float(np.mean([r[k] for r in rows])) for k in (
                  "path_skating", "path_skating_free", "path_skating_locked", "path_skating_locked_free"))),
              ""]
    speeds = [float(np.mean([r[k] for r in rows])) for k in ("path_speed", "path_speed_free", "mark_speed",
                                                                 "mark_speed_free")]
    lines += ["Ground speed (bl/s): on the path {:.2f} (free {:.2f}), with marks {:.2f} (free {:.2f}); ".format(*speeds)
              + "skating per distance travelled, constrained ÷ free (worst): "
              f"{res['skating_per_travel_over_free']:.2f}."]
    s = res["seconds"]
    lines += ["", f"4-s motion: free {s['free_4s']:.2f} s, on a path {s['path_4s']:.2f} s."]
    return "\n".join(lines)


def cli_bench_direct(args) -> int:
    import sys
    res = run(args.seeds, args.repeats, args.model, say=lambda m: print(f"kirin: {m}", file=sys.stderr))
    print(json.dumps(res, indent=1, default=float) if args.json else to_markdown(res))
    return 0


__all__ = ["TARGETS", "cli_bench_direct", "data_accel_p99", "frame_accel", "ground_speed", "locked_skating",
           "path_errors", "run", "skating", "to_markdown"]
