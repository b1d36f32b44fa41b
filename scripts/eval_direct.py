"""Measure directing (issue 23) with the shipped denoiser: how well a path is followed, whether joins and re-done
ranges pop, whether in-betweens start and end on their poses. Prints a markdown table (and --json).

    python scripts/eval_direct.py [--seeds 3] [--json]

Pop: the largest second difference of the trunk's joints (root, spine, neck, head; foot locking left out, so what
is measured is the network's motion) over a join, against the median of the same figure over every window of that
length in the clip — about 1× is as smooth as the motion elsewhere.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from kirin_core.body.skeleton import JOINT_INDEX  # noqa: E402
from kirin_core.diffusion import direct as D  # noqa: E402
from kirin_core.diffusion.generate import Generator  # noqa: E402
from kirin_core.motion.generated import FPS, decode_features, rest_from_features  # noqa: E402
from kirin_core.body.model import load_default_model  # noqa: E402
from kirin_core.motion.features import SLICES  # noqa: E402

TRUNK = [JOINT_INDEX[n] for n in ("root", "pelvis0", "spine", "spine0", "spine1", "spine2", "spine3", "Neck", "Head")]
SEQUENCE = [("A dog trots forward.", 4.0), ("The dog stops and looks around.", 3.0), ("The dog lies down.", 3.0)]


def _clip(feats, start=(0.0, 0.0, 0.0)):
    rest = rest_from_features(feats, load_default_model().rest_joints(None))
    return decode_features(feats, rest, start=start)


def _accel(clip) -> np.ndarray:
    p = clip.joint_positions()[:, TRUNK]
    return np.linalg.norm(np.diff(p, 2, axis=0), axis=2).max(1) / clip.body_length()


def pop_ratio(clip, lo: int, hi: int) -> float:
    """The trunk's largest acceleration in frames [lo−2, hi] over the median of the same figure for every window of
    that length in the clip: 1 = as smooth as the rest of the motion, 2 = twice its typical peak."""
    a = _accel(clip)
    width = hi + 1 - max(lo - 2, 0)
    peaks = np.array([a[i:i + width].max() for i in range(0, len(a) - width + 1)])
    return float(a[max(lo - 2, 0):hi + 1].max() / max(np.median(peaks), 1e-9))


def skating(clip, feats) -> float:
    """Paws' ground speed (body lengths/s) on the frames the network's contact block says they are planted, before
    foot locking: what the constraint costs in foot sliding."""
    from kirin_core.motion.features import FOOT_INDICES
    p = clip.joint_positions()[:, FOOT_INDICES, :2]
    speed = np.linalg.norm(np.diff(p, axis=0), axis=2) * FPS / clip.body_length()
    contact = feats[:-1, SLICES["foot_contacts"]] > 0.5
    return float(speed[contact].mean()) if contact.any() else float("nan")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    gen = Generator()
    quiet = lambda m: None  # noqa: E731
    rows = []
    ov = int(round(D.OVERLAP * FPS))
    for seed in range(args.seeds):
        feats = D.sequence_features(gen, SEQUENCE, seed, say=quiet)
        clip = _clip(feats)
        joins, t = [], 0
        for _, s in SEQUENCE[:-1]:
            t += int(round(s * FPS))
            joins.append(t - ov)          # the new window starts here; held, then eased free over the overlap
        rows.append({"what": "sequence (3 prompts, 10 s)", "seed": seed,
                     "pop": max(pop_ratio(clip, j, j + ov) for j in joins)})
        # path: an S-curve, 3 m side to side over 8 m, in 5 s
        u = np.linspace(0, 1, 40)
        pts = np.stack([1.5 * np.sin(2 * np.pi * u), 8 * u], 1)
        pf, start = D.path_features(gen, "A dog trots along.", pts, 5.0, seed, say=quiet)
        root = _clip(pf, start).root_positions()[:, :2]
        d = np.min(np.linalg.norm(root[:, None] - np.asarray(
            [np.interp(np.linspace(0, 1, 400), u, pts[:, c]) for c in range(2)]).T[None], axis=2), axis=1)
        rows.append({"what": "path (S-curve 8 m, 5 s)", "seed": seed, "path_error_m": float(d.mean()),
                     "path_error_max_m": float(d.max())})
        # marks: walk there by 3 s, face the other way there by 6 s — against the same prompt unconstrained
        prompt = "A dog walks forward."
        free = gen.features(gen.conditions(prompt, None, quiet), 6.0, seed=seed)[0]
        marks = D.check_marks([{"time": 3.0, "at": [1.0, -2.5]}, {"time": 6.0 - 1 / FPS, "at": [2.0, -1.0],
                                                                  "facing": 180}], int(6 * FPS))
        mf = D.marks_features(gen, prompt, 6.0, marks, seed, say=quiet)
        mc = _clip(mf)
        hit = max(np.linalg.norm(mc.root_positions()[m["frame"], :2] - m["at"]) for m in marks)
        rows.append({"what": "marks (2 places, 1 heading, 6 s walk)", "seed": seed, "mark_error_m": float(hit),
                     "skating": skating(mc, mf), "skating_free": skating(_clip(free), free)})
        # re-do 2–3.5 s of a generated walk with a new seed
        base = gen.features(gen.conditions("A dog walks forward.", None, quiet), 6.0, seed=seed)[0]
        take = _clip(base)
        redone, start = D.redo_features(gen, "A dog walks forward.", take, 2.0, 3.5, seed + 100, say=quiet)
        clip_r = _clip(redone, start)
        fa, fb = int(2.0 * FPS), int(3.5 * FPS)
        kept = np.abs(redone[:fa] - D.encode(take)[:fa]).max()
        rows.append({"what": "re-do 2–3.5 s of a 6 s walk", "seed": seed,
                     "pop": max(pop_ratio(clip_r, fa, fa + 8), pop_ratio(clip_r, fb - 8, fb)),
                     "kept_frames_max_diff": float(kept)})
        # in-between: from the end of a trot to the start of a lying clip, 3 s
        a = _clip(gen.features(gen.conditions("A dog trots forward.", None, quiet), 3.0, seed=seed)[0])
        b = _clip(gen.features(gen.conditions("A dog lies on the ground.", None, quiet), 3.0, seed=seed + 1)[0])
        ib, start = D.inbetween_features(gen, "The dog lies down.", a, b, 3.0, seed, say=quiet)
        ends = max(np.abs(ib[0] - D.encode(a)[-1]).max(), np.abs(ib[-1] - D.encode(b)[0]).max())
        rows.append({"what": "in-between trot → lying, 3 s", "seed": seed, "end_poses_max_diff": float(ends)})
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print("| what | seed | path / mark error (m) | join pop (× typical) | held frames max diff | skating bl/s (free) |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        path = (f"{r['path_error_m']:.3f} / {r['path_error_max_m']:.3f}" if "path_error_m" in r else
                f"{r['mark_error_m']:.2g}" if "mark_error_m" in r else "—")
        skate = f" {r['skating']:.3f} ({r['skating_free']:.3f}) |" if "skating" in r else " — |"
        pop = f"{r['pop']:.2f}" if "pop" in r else "—"
        held = r.get("kept_frames_max_diff", r.get("end_poses_max_diff"))
        print((f"| {r['what']} | {r['seed']} | {path} | {pop} | {held:.2g} |" if held is not None else
               f"| {r['what']} | {r['seed']} | {path} | {pop} | — |") + skate)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
