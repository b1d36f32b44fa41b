"""``kirin data supplement``: a dataset folder made of another's clips plus synthesised clips of one composition.

The random programs of ``kirin data build`` make "a run-up, then a jump" in ~4 % of clips (129 of 2852 training
clips of ``.cache/ds_main``), and a model trained on them does not jump after running (a 3000-step fine-tune with
460 supplement clips did not change that either; models/MODEL_CARD.md). A supplement adds N clips of
exactly that (:func:`kirin_core.data.synth.runup_jump_program`, categories that jump dealt out evenly, captions as
for every clip) to a copy of a base dataset: the base's clips are hard-linked (copied where links are impossible),
the new clips are all training clips — the base's test split stays the held-out set, so evaluations stay comparable —
and the index and statistics (training split) are written anew. The result is an ordinary dataset folder for
``kirin train`` and ``kirin eval``.
"""
from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np

from ..errors import KirinError
from ..motion.clip import load_clip
from .dataset import (CATEGORIES, clip_from_program, combine_moments, read_index, save_clip_entry,
                      write_index_and_stats, write_json)

KIND = "runup_jumps"


def _link(src: Path, dst: Path) -> None:
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def supplement(base: str | os.PathLike, out: str | os.PathLike, clips: int, seed: int = 0, recaption: bool = False,
               progress: bool = True, categories: list[str] | None = None) -> dict:
    """Write ``out`` = the clips of ``base`` + ``clips`` run-up-then-jump training clips, dealt out evenly over
    ``categories`` (default: every category that jumps); returns a summary. With ``recaption`` the base's training
    clips get six new captions from today's grammar (:mod:`.captions`, e.g. its "runs"/"jogs"), their motion
    unchanged; the test split keeps its captions."""
    from .captions import make_captions
    from .synth.program import _NO_JUMP, runup_jump_program
    base, out = Path(base), Path(out)
    if int(clips) < (0 if recaption else 1):
        raise KirinError(f"A supplement needs at least one clip; {clips} were asked for.")
    if not (base / "index.jsonl").is_file():
        raise KirinError(f"{base} is not a Kirin dataset folder (no index.jsonl); build one with `kirin data build`.")
    if out.resolve() == base.resolve():
        raise KirinError("The supplemented dataset needs its own folder, not the base's.")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise KirinError(f"{out} exists and is not an empty folder; choose a new one.")
    cats = [c for c in CATEGORIES if c not in _NO_JUMP]
    if categories:
        bad = [c for c in categories if c not in cats]
        if bad:
            raise KirinError(f"{bad[0]!r} is not a category that jumps; choose from {', '.join(cats)}.")
        cats = list(categories)
    entries = read_index(base)
    clips_dir = out / "clips"
    clips_dir.mkdir(parents=True, exist_ok=True)
    acc, counted = None, set()
    for n_e, e in enumerate(entries):
        if recaption and e["split"] == "train":
            clip = load_clip(base / e["file"])
            clip.captions = make_captions(clip, e["segments"], np.random.default_rng([seed, n_e, 13]),
                                          species=e["category"])
            keep = {k: v for k, v in e.items() if k not in ("file", "frames", "fps", "seconds", "captions")}
            entries[n_e], mom = save_clip_entry(clip, keep, clips_dir)
            acc = combine_moments(acc, mom)
            counted.add(e["id"])
            continue
        for suffix in (".npz", ".json"):
            src = base / "clips" / f"{e['id']}{suffix}"
            if src.is_file():
                _link(src, clips_dir / src.name)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=clips, desc="run-up jumps", unit="clip", dynamic_ncols=True)
    new = []
    for k in range(int(clips)):
        rng = np.random.default_rng([seed, k, 11])
        plan = {"id": f"{KIND}-{k:06d}", "index": k, "category": cats[k % len(cats)], "split": "train"}
        meta, mom = save_clip_entry(*clip_from_program(runup_jump_program(rng, plan["category"]), plan, rng), clips_dir)
        new.append(meta)
        acc = combine_moments(acc, mom)
        if bar:
            bar.update(1)
    if bar:
        bar.close()
    everything = entries + new
    n = write_index_and_stats(out, everything, acc, counted=counted | {e["id"] for e in new})
    base_cfg = {}
    if (base / "dataset.json").is_file():
        base_cfg = json.loads((base / "dataset.json").read_text(encoding="utf-8"))
    write_json(out / "dataset.json", {**base_cfg, "supplement": {"base": str(base), "kind": KIND,
                                                                   "clips": int(clips), "seed": int(seed),
                                                                   "categories": cats,
                                                                   "recaptioned": bool(recaption)}})
    return {"base": len(entries), "new": len(new), "train": sum(e["split"] == "train" for e in everything),
            "test": sum(e["split"] == "test" for e in everything), "frames": int(n)}


def cli_supplement(args) -> int:
    cats = [c.strip() for c in (args.categories or "").split(",") if c.strip()] or None
    s = supplement(args.base, args.out, args.clips, seed=args.seed, recaption=args.recaption, categories=cats)
    print(f"{args.out}: {s['base']} clips of {args.base}{' (training clips recaptioned)' if args.recaption else ''}"
          f" + {s['new']} run-up-then-jump clips ({s['train']} train, {s['test']} test); stats over {s['frames']} "
          f"training frames.")
    return 0


__all__ = ["KIND", "cli_supplement", "supplement"]
