"""``kirin eval realism``: the realism table (:mod:`.realism` measures beside :mod:`.reference` bands) for generated
motion, our own synthesiser, a dataset split, or any clip/BVH files — plus gait-diagram and side-view pictures.

Cases are (species, gait or posture, prompt). Generated clips go through the run-time path (``kirin generate``:
ONNX sampler, decoding, foot locking); the synthesiser row runs the same cases through our data engine, so the model,
its training data and the literature sit side by side. Nothing here reads what made a clip: every figure comes from
joint positions.
"""
from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import KirinError
from ..fileio import save_text
from . import reference as ref
from .realism import ClipRealism, analyse, judge, seed_spread

SPECIES = ("dog", "horse", "cat")


@dataclass(frozen=True)
class Case:
    species: str
    what: str          # walk, trot, gallop (locomotion) or sit, lie, wag (postures and tail actions)
    prompt: str


def default_cases() -> list[Case]:
    """Plain prompts for each gait of each species and the postures the issue names."""
    out = []
    for sp in SPECIES:
        out += [Case(sp, "walk", f"A {sp} walks forward."), Case(sp, "trot", f"A {sp} trots forward."),
                Case(sp, "gallop", f"A {sp} gallops forward.")]
    out += [Case("dog", "sit", "A dog sits down."), Case("dog", "lie", "A dog lies down."),
            Case("dog", "wag", "A dog wags its tail while standing still.")]
    return out


def reference_pattern(case: Case) -> str:
    """The footfall pattern a real animal of the species uses for the case's gait (horses gallop transversely, dogs
    and cats rotary: Hildebrand 1977)."""
    if case.what == "gallop":
        return "rotary_gallop" if case.species in ref.FLEXIBLE_BACK else "transverse_gallop"
    return case.what


def _synth_program(case: Case, seconds: float):
    from ..data.synth.program import Segment
    gait = {"gallop": "transverse_gallop" if case.species == "horse" else "rotary_gallop"}.get(case.what, case.what)
    if case.what in ("walk", "trot", "gallop"):
        return [Segment(gait, seconds, speed=0.5)]
    beh = {"sit": "sit", "lie": "lie_down", "wag": "tail_wag"}[case.what]
    return [Segment("idle", 1.0), Segment(beh, max(seconds - 1.0, 1.6))]


def synthesised_clips(case: Case, seeds: list[int], seconds: float) -> list:
    from ..body.model import template_rest_joints
    from ..data.synth.engine import synthesize
    rest = template_rest_joints(case.species)
    return [synthesize(_synth_program(case, seconds), rest, category=case.species, seed=s).clip for s in seeds]


def generated_clips(gen, case: Case, seeds: list[int], seconds: float, candidates: int | None = None,
                    fps: float | None = None) -> list:
    from ..pipeline import generate_clips
    out = []
    for s in seeds:
        clips, _ = generate_clips(gen, case.prompt, None, seconds, seed=s, say=lambda m: None, candidates=candidates,
                                  fps=fps)
        out += clips
    return out


def summarise(case: Case, clips: list[ClipRealism]) -> dict:
    """One table row: medians over the clips of a case, and how many of the judged measures are inside."""
    row: dict = {"species": case.species, "what": case.what, "prompt": case.prompt, "n": len(clips)}
    if case.what in ("walk", "trot", "gallop"):
        judged = [judge(m, case.what, case.species) for m in clips]
        keys = sorted({k for j in judged for k in j})
        for k in keys:
            vals = [j[k][0] for j in judged if k in j]
            row[k] = float(np.nanmedian(vals)) if vals else float("nan")
            row[k + " ok"] = float(np.mean([j[k][2] for j in judged if k in j]))
            row[k + " band"] = next(j[k][1] for j in judged if k in j)
        row["shown gait"] = ",".join(sorted({m.gait for m in clips}))
        row["seed CV"] = seed_spread(clips)
        row["seed CV ok"] = float(ref.SEED_FREQUENCY_CV.contains(row["seed CV"]))
        row["seed CV band"] = ref.SEED_FREQUENCY_CV.text()
    elif case.what == "sit":
        _posture(row, "hip low", [m.hip_low for m in clips], ref.SIT_HIP)
        _posture(row, "transition s", [m.transition for m in clips], ref.TRANSITION_SECONDS)
        row["hip at start"] = float(np.median([m.hip_start for m in clips]))
    elif case.what == "lie":
        _posture(row, "withers low", [m.withers_low for m in clips], ref.LIE_WITHERS)
        _posture(row, "transition s", [m.transition for m in clips], ref.TRANSITION_SECONDS)
    elif case.what == "wag":
        _posture(row, "tail yaw °", [m.tail_yaw for m in clips], ref.TAIL_WAG)
    _posture(row, "under floor bl", [m.under_floor for m in clips], ref.UNDER_FLOOR)
    _posture(row, "hover", [m.hover for m in clips], ref.HOVER_FRACTION)
    row["jerk"] = float(np.median([m.jerk for m in clips]))
    return row


def _posture(row: dict, key: str, vals: list[float], band: ref.Band) -> None:
    v = np.array(vals, dtype=np.float64)
    row[key] = float(np.nanmedian(v)) if np.isfinite(v).any() else float("nan")
    row[key + " ok"] = float(np.mean([band.contains(x) for x in v]))
    row[key + " band"] = band.text()


_ORDER = ["Froude", "relative stride / curve", "frequency / curve", "duty factor", "footfall error", "seed CV",
          "spine flexion °", "head vertical bl", "tail pitch °", "tail yaw °", "hip low", "withers low",
          "transition s", "lateral accel g", "under floor bl", "hover", "strides"]


def _fmt(v) -> str:
    if isinstance(v, str):
        return v
    if v is None or not np.isfinite(v):
        return "–"
    return f"{v:.3g}"


def to_markdown(results: dict[str, list[dict]]) -> str:
    """Tables per source: each measure as median (fraction of clips inside the band)."""
    lines = []
    for source, rows in results.items():
        lines.append(f"\n### {source}\n")
        keys = []
        for r in rows:
            keys += [k for k in r if k + " ok" in r and k not in keys]
        keys.sort(key=lambda k: _ORDER.index(k) if k in _ORDER else len(_ORDER))
        lines.append("| case | n | shown | " + " | ".join(keys) + " |")
        lines.append("|---|---|---|" + "---|" * len(keys))
        lines.append("| band | | | " + " | ".join(next((r[k + ' band'] for r in rows if k + ' band' in r), "")
                                                 for k in keys) + " |")
        for r in rows:
            cells = [f"{_fmt(r[k])} ({r[k + ' ok']:.0%})" if k in r else "" for k in keys]
            lines.append(f"| {r['species']} {r['what']} | {r['n']} | {r.get('shown gait', '')} | "
                         + " | ".join(cells) + " |")
    lines.append("\nSources: " + "; ".join(f"[{s.key}] {s.citation}" for s in ref.SOURCES.values()))
    return "\n".join(lines)


def evaluate(sources: list[str], cases: list[Case] | None = None, seeds: int = 4, seconds: float = 5.0,
             model: str | None = None, out: str | os.PathLike | None = None, pictures: bool = True,
             say=lambda m: print(m, file=sys.stderr), candidates: int | None = None,
             fps: float | None = None) -> dict:
    """Measure each source ('model', 'synth') on the cases; returns {source: [row, …]} and writes files to ``out``.
    The model's clips are what ``kirin generate`` gives (``candidates`` per variation, None: its default; at ``fps``,
    None: the model's 20 — 30 is what the add-on keys at the default scene rate)."""
    cases = cases or default_cases()
    seed_list = list(range(seeds))
    results: dict[str, list[dict]] = {}
    clips_by: dict[str, dict[Case, list]] = {}
    gen = None
    for source in sources:
        rows, by = [], {}
        for i, case in enumerate(cases):
            say(f"realism: {source} {i + 1}/{len(cases)}: {case.prompt}")
            if source == "synth":
                clips = synthesised_clips(case, seed_list, seconds)
            elif source == "model":
                if gen is None:
                    from ..diffusion.generate import Generator
                    gen = Generator(model)
                clips = generated_clips(gen, case, seed_list, seconds, candidates, fps)
            else:
                raise KirinError(f"Unknown realism source {source!r}; use model or synth.")
            by[case] = clips
            rows.append(summarise(case, [analyse(c) for c in clips]))
        results[source] = rows
        clips_by[source] = by
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        save_text(out / "realism.json", json.dumps(results, indent=1, default=float), overwrite=True)
        save_text(out / "realism.md", to_markdown(results), overwrite=True)
        if pictures:
            from .realism_pictures import gait_diagrams, stride_strip
            for source, by in clips_by.items():
                loco = [(f"{c.species} {c.what}", cl[0], c.what, reference_pattern(c)) for c, cl in by.items()
                        if c.what in ("walk", "trot", "gallop") and cl]
                if loco:
                    gait_diagrams(loco, out / f"gait_diagrams_{source}.png", title=source)
                for c, cl in by.items():
                    if c.what == "gallop" and cl:
                        stride_strip(cl[0], out / f"stride_{source}_{c.species}_gallop.png")
    return results


def measure_files(paths: list[str], bone_map: str | None = None, gait: str | None = None,
                  species: str = "") -> list[dict]:
    """Rows for clip/BVH files (any skeleton through a bone map JSON {kirin_joint: their_joint})."""
    from ..motion.bvh import import_bvh
    from ..motion.clip import load_clip
    bmap = None
    if bone_map:
        try:
            bmap = json.loads(Path(bone_map).read_text())
        except (OSError, ValueError) as exc:
            raise KirinError(f"The bone map {bone_map} is not a readable JSON object ({exc}).") from None
    rows = []
    for p in paths:
        path = Path(p)
        if not path.is_file():
            raise KirinError(f"The clip file {path} does not exist.")
        clip = import_bvh(path, bmap) if path.suffix.lower() == ".bvh" else load_clip(path)
        m = analyse(clip, name=path.stem)
        j = judge(m, gait, species or clip.category)
        rows.append({"file": str(path), "gait shown": m.gait, "strides": len(m.strides),
                     **{k: v[0] for k, v in j.items()}, **{k + " ok": v[2] for k, v in j.items()},
                     "spine lateral °": m.spine_lateral, "tail yaw °": m.tail_yaw, "heading change °":
                     m.heading_change, "turn rate °/s": m.turn_rate, "turn radius bl": m.turn_radius,
                     "hip low": m.hip_low})
    return rows


def cli_eval_realism(args) -> int:
    if args.clips:
        rows = measure_files(args.clips, args.bone_map, args.gait, args.species or "")
        if args.json:
            print(json.dumps(rows, indent=1, default=float))
        else:
            for r in rows:
                print(", ".join(f"{k}: {_fmt(v) if not isinstance(v, bool) else v}" for k, v in r.items()))
        return 0
    if args.seeds < 2:
        raise KirinError("Give at least 2 seeds (--seeds); the seed spread needs two clips per case.")
    if not 0 < args.seconds <= 60:                  # (NaN fails this too)
        raise KirinError(f"--seconds must be above 0 and at most 60; got {args.seconds}.")
    sources = args.source or ["model", "synth"]
    cases = default_cases()
    if args.quick:
        cases = [c for c in cases if c.species == "dog"]
    candidates = getattr(args, "candidates", None)
    if candidates is not None:
        from ..request import check_candidates
        check_candidates(candidates)
    fps = None
    if getattr(args, "fps", None) is not None:
        from ..request import check_fps
        fps = check_fps(args.fps)
    res = evaluate(sources, cases, seeds=args.seeds, seconds=args.seconds, model=args.model, out=args.out,
                   pictures=not args.no_pictures, candidates=candidates, fps=fps)
    print(json.dumps(res, indent=1, default=float) if args.json else to_markdown(res))
    if args.out:
        print(f"written: {Path(args.out) / 'realism.md'}, realism.json and pictures", file=sys.stderr)
    return 0


__all__ = ["Case", "cli_eval_realism", "default_cases", "evaluate", "measure_files", "summarise", "to_markdown"]
