"""``kirin bench recon``: the synthetic reconstruction benchmark — per scene, initial vs refined, Kirin's refinement
(:mod:`.prior`) beside the paper's (:mod:`.refine`), and a table shaped like the paper's Table 3.

Scenes (:data:`SCENES`): motion from the procedural synthesiser with real gait timing (:mod:`kirin_core.data.synth`:
Froude-scaled stride rates, Hildebrand footfalls, per-individual stride rate) rendered by :func:`.synthetic.make_scene`
(side-on dolly camera, noisy AP-10K detections with the left/right labels of a leg pair swapped in
:data:`SWAPS` of the frames, per-frame estimator-like errors): a dog's walk with turns, a wolf's
trot, a horse's transverse gallop, a dog's walk → sit → lie down, and the benchmark's original walk + trot program.

Per scene and method, initial → refined: MPJPE (% body length) and its split (:func:`.metrics.pose_shape_mpjpe`):
**pose-only** (the poses on the true shape) and **shape-only** (the true poses on the estimated shape); the leg bones'
angular-speed ratio and gain against the truth (:func:`.metrics.leg_speed`); silhouette IoU (mean and worst decile
of frames); PCK@0.05; side-view KT-PCK@0.05; refinement seconds per frame; global translation error (mean and end
point, % of the true path length, after both paths are put in the clip's canonical frame), Kirin's translation for
Kirin's refinement and the paper's translation (:data:`~.translation.PAPER_TRANSLATION`) for the paper's.
Full: every scene (4–5 s at 20 fps), Kirin's 100 steps and the paper's 20 × 50; ``--quick``: two 2-s scenes,
Kirin 80 steps, the paper 20 × 10.
"""
from __future__ import annotations

import json
import time

import numpy as np

from .metrics import evaluate
from .refine import BodyPoints, RefineConfig

COLUMNS = ("IoU", "PCK@0.1", "PCK@0.05", "KT-PCK@0.1", "KT-PCK@0.05", "MPJVE", "MPJPE%")
SCENE_COLUMNS = ("MPJPE%", "pose%", "shape%", "leg_speed", "leg_gain", "IoU", "IoU_worst10", "PCK@0.05",
                 "KT-PCK@0.05")
METHODS = ("kirin", "paper")
# name: (category, seed, program as (segment name, seconds, keywords) triples; None = make_scene's walk + trot)
SCENES: dict[str, tuple[str, int, tuple | None]] = {
    "walk+turns": ("dog", 3, (("walk", 2.5, dict(speed=0.5, turn=70)), ("walk", 2.5, dict(speed=0.7, turn=-90)))),
    "trot": ("wolf", 3, (("trot", 5.0, dict(speed=0.6, turn=30)),)),
    "gallop": ("horse", 3, (("transverse_gallop", 4.0, dict(speed=0.5, turn=-20)),)),
    "walk-sit-lie": ("dog", 3, (("walk", 1.5, dict(speed=0.5)), ("sit", 1.6, {}), ("lie_down", 1.9, {}))),
    "walk+trot (old)": ("dog", 0, None),
}
QUICK_SCENES = ("trot", "gallop")
SWAPS = 0.05          # frames whose detections swap the left/right labels of the fore or hind legs


def _canonical(path: np.ndarray, root_rot: np.ndarray, fps: float) -> np.ndarray:
    n = max(1, int(round(0.5 * fps)))
    f = (root_rot[:n] @ np.array([0.0, -1.0, 0.0])).mean(0)
    a = -np.pi / 2 - np.arctan2(f[1], f[0])
    R = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    return (path - path[0]) @ R.T


def translation_error(clip, truth_clip) -> dict:
    p = _canonical(clip.root_positions(), clip.rotation_matrices()[:, 0], clip.fps)
    g = _canonical(truth_clip.root_positions(), truth_clip.rotation_matrices()[:, 0], truth_clip.fps)
    length = float(np.linalg.norm(np.diff(g[:, :2], axis=0), axis=1).sum())
    e = np.linalg.norm(p - g, axis=1)
    return {"path_m": length, "mean_pct": float(100 * e.mean() / max(length, 1e-9)),
            "end_pct": float(100 * e[-1] / max(length, 1e-9))}


def bench_scene(name: str, model, seconds: float | None = None):
    """(inputs, truth) of a benchmark scene; ``seconds`` shortens it (the program's first segment only)."""
    from ..data.synth import Segment
    from ..errors import KirinError
    from .synthetic import make_scene
    if name not in SCENES:
        raise KirinError(f"Unknown benchmark scene {name!r}; known: {', '.join(SCENES)}.")
    category, seed, prog = SCENES[name]
    if prog is None:
        return make_scene(seed, seconds=seconds or 5.0, category=category, model=model, swaps=SWAPS)
    segs = [Segment(n, d, **kw) for n, d, kw in prog]
    if seconds:
        segs = [Segment(segs[0].name, seconds, **prog[0][2])]
    return make_scene(seed, category=category, model=model, program=segs, swaps=SWAPS)


def method_config(method: str, quick: bool = False) -> RefineConfig:
    if method == "paper":
        return RefineConfig(iters_per_epoch=10) if quick else RefineConfig()
    return RefineConfig(method=method, steps=80) if quick else RefineConfig(method=method)


def _score(model, pts, inp, truth, R, b, cam_t=None) -> dict:
    vis = np.ones(truth["kp2d"].shape[:2], bool)
    return evaluate(model, pts, R, b, inp.cam_t if cam_t is None else cam_t, inp.crop_size, truth["kp2d"], vis,
                    truth["masks"], truth["kp3d"], truth["rotmats_cam"], truth["beta"])


def run_benchmark(quick: bool = False, scenes: tuple[str, ...] | None = None, methods: tuple[str, ...] = METHODS,
                  model=None, seconds: float | None = None, configs: dict | None = None) -> dict:
    """Run the benchmark (module docstring); ``configs`` overrides a method's :class:`RefineConfig`."""
    from ..body.model import load_default_model
    from .inputs import validate
    from .pipeline import reconstruct
    from .translation import PAPER_TRANSLATION
    model = model or load_default_model()
    scenes = tuple(scenes or (QUICK_SCENES if quick else SCENES))
    seconds = seconds or (2.0 if quick else None)
    cfgs = {m: (configs or {}).get(m) or method_config(m, quick) for m in methods}
    per_scene, rows = [], {m: {"initial": [], "refined": []} for m in methods}
    for name in scenes:
        t0 = time.perf_counter()
        inp, truth = bench_scene(name, model, seconds)
        validate(inp, model.num_shapes)
        pts = BodyPoints(model, inp.keypoint_set)
        init = _score(model, pts, inp, truth, inp.poses, inp.betas)
        entry = {"scene": name, "category": SCENES[name][0], "frames": inp.num_frames, "initial": init,
                 "setup_seconds": time.perf_counter() - t0}
        for m in methods:
            clip, rep = reconstruct(inp, model, cfgs[m])
            res = rep["_refined"]
            ref = _score(model, pts, inp, truth, res.rotmats, res.beta, res.cam_t)
            ref["seconds_per_frame"] = res.seconds / inp.num_frames
            true_sw = truth["swapped"]
            got = np.zeros_like(true_sw) if res.swapped is None else res.swapped
            ref["swaps"] = {"true": int(true_sw.sum()), "found": int((got & true_sw).sum()),
                            "false": int((got & ~true_sw).sum())}
            tr = translation_error(clip, truth["clip"])
            if m == "paper":
                clip_p, _ = reconstruct(inp, model, cfgs[m], translation=PAPER_TRANSLATION, refined=res)
                tr = translation_error(clip_p, truth["clip"])
            ref["translation"] = tr
            entry[m] = ref
            rows[m]["initial"].append(init)
            rows[m]["refined"].append(ref)
        per_scene.append(entry)
    tables = {}
    for m in methods:
        t = {k: {c: float(np.mean([r[c] for r in rs])) for c in COLUMNS + SCENE_COLUMNS}
             for k, rs in rows[m].items()}
        t["refined"]["seconds_per_frame"] = float(np.mean([r["seconds_per_frame"] for r in rows[m]["refined"]]))
        for key in ("mean_pct", "end_pct"):
            t["refined"]["translation_" + key] = float(np.mean([r["translation"][key] for r in rows[m]["refined"]]))
        tables[m] = t
    return {"scenes": per_scene, "tables": tables, "quick": quick, "methods": list(methods),
            "frames": int(sum(e["frames"] for e in per_scene)),
            "config": {m: {k: v for k, v in vars(c).items()} for m, c in cfgs.items()}}


def _f(x: float, nd: int = 2) -> str:
    return f"{x:.{nd}f}"


def format_table(rep: dict) -> str:
    """Markdown: one row per scene and method (initial → refined), the means, and the Table-3-shaped summary."""
    head = ["scene", "method", "MPJPE %bl", "pose-only %bl", "shape-only %bl", "leg speed", "leg gain",
            "IoU worst 10 %", "IoU", "PCK@0.05", "side KT-PCK@0.05", "s/frame", "transl. err %", "L/R swaps fixed"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def row(label, m, ini, ref):
        arrow = lambda c, nd=2: f"{_f(ini[c], nd)} → {_f(ref[c], nd)}"   # noqa: E731
        tr = ref.get("translation") or {"mean_pct": ref.get("translation_mean_pct", float("nan"))}
        s = ref.get("swaps")
        sw = f"{s['found']}/{s['true']} ({s['false']} wrong)" if s else ""
        return (f"| {label} | {m} | {arrow('MPJPE%', 1)} | {arrow('pose%')} | {arrow('shape%')} | "
                f"{arrow('leg_speed')} | {arrow('leg_gain')} | {arrow('IoU_worst10')} | {arrow('IoU')} | "
                f"{arrow('PCK@0.05')} | {arrow('KT-PCK@0.05')} | {_f(ref['seconds_per_frame'])} | "
                f"{_f(tr['mean_pct'], 1)} | {sw} |")
    for e in rep["scenes"]:
        for m in rep["methods"]:
            lines.append(row(f"{e['scene']} ({e['category']}, {e['frames']} f)", m, e["initial"], e[m]))
    for m in rep["methods"]:
        t = rep["tables"][m]
        lines.append(row("**mean**", m, t["initial"], t["refined"]))
    lines += ["", "Table 3 shape (mean over the scenes):", ""]
    h3 = ["Method", "IoU ↑", "PCK@0.1 ↑", "PCK@0.05 ↑", "KT-PCK@0.1 ↑", "KT-PCK@0.05 ↑", "MPJVE ↓", "MPJPE %BL ↓",
          "Time ↓"]
    lines += ["| " + " | ".join(h3) + " |", "|" + "---|" * len(h3)]
    first = rep["methods"][0]
    lines.append("| initial | " + " | ".join(f"{rep['tables'][first]['initial'][c]:.3f}" for c in COLUMNS)
                 + " | (given) |")
    for m in rep["methods"]:
        r = rep["tables"][m]["refined"]
        lines.append(f"| refined ({m}) | " + " | ".join(f"{r[c]:.3f}" for c in COLUMNS)
                     + f" | {r['seconds_per_frame']:.2f} s/frame |")
    lines.append("")
    lines.append(f"{len(rep['scenes'])} scene(s), {rep['frames']} frames; leg speed: refined/true mean angular speed "
                 f"of the 12 leg bones (noise raises it); leg gain: regression of their angular velocity on the "
                 f"truth's (damping lowers it); translation: Kirin's for kirin, the paper's for paper.")
    return "\n".join(lines)


def cli_bench(args) -> int:
    rep = run_benchmark(quick=args.quick)
    print(json.dumps(rep, indent=1, default=str) if args.json else format_table(rep))
    return 0
