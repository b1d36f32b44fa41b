"""Sequence prompts judged on our own clips before the held-out prompts are read (MODEL_CARD, issue 17): every clip
of ``--dataset`` with two or more segments whose first and last segments have a judgeable state (a gait: moves; an
idle or a look: still; sit; lie; standing up: stand) is prompted with its captions that read as a sequence, and
the generated motion's first 40 % and last 30 % are judged like the held-out set's sequences, and its net heading
change against the clip's (within 45°). Each caption is
sampled whole (one window) and composed (one window per action, :mod:`kirin_core.diffusion.prompt_sequence`), the
same seeds, on the clip's own length (≤ 10 s).

    python scripts/validate_sequences.py --dataset .cache/ds_seq --limit 60
Build a dataset the shipped model never saw first: ``kirin data build --out .cache/ds_seq --clips 600 --seed 4242``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from kirin_core.diffusion.generate import Generator  # noqa: E402
from kirin_core.eval.heldout import _part, state_ok  # noqa: E402
from kirin_core.eval.realism import analyse  # noqa: E402
from kirin_core.motion.clip import load_clip  # noqa: E402
from kirin_core.pipeline import generate_clips  # noqa: E402

STILL = {"idle", "look_left", "look_right", "look_around"}


def state(seg: dict) -> str | None:
    if seg["kind"] == "gait" and not seg.get("backward"):
        return "moves"
    return {"sit": "sit", "lie_down": "lie", "lie_side": "lie", "stand_up": "stand"}.get(
        seg["name"], "still" if seg["name"] in STILL else None)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=None)
    ap.add_argument("--dataset", required=True)
    ap.add_argument("--limit", type=int, default=60, help="clips judged")
    ap.add_argument("--samples", type=int, default=2)
    a = ap.parse_args()
    from kirin_core.diffusion.prompt_sequence import sequence_parts
    ds = Path(a.dataset)
    rows = []
    for e in map(json.loads, (ds / "index.jsonl").read_text().splitlines()):
        first, then = state(e["segments"][0]), state(e["segments"][-1])
        if len(e["segments"]) < 2 or first is None or then is None or first == then:
            continue
        seconds = min(float(e["seconds"]), 10.0)
        caps = [c for c in e["captions"] if sequence_parts(c, seconds)]
        if caps:
            rows.append((e, first, then, min(caps, key=len), seconds))
    rows = rows[:a.limit]
    gen = Generator(a.model, threads=1)
    res: dict[str, list[bool]] = {"whole": [], "composed": []}
    heading: dict[str, list[bool]] = {"whole": [], "composed": []}
    by_pair: dict[str, dict[str, list[bool]]] = {}
    for n, (e, first, then, cap, seconds) in enumerate(rows):
        truth = analyse(load_clip(ds / e["file"])).heading_change
        for mode in res:
            clips = generate_clips(gen, cap, None, seconds, seed=0, variations=a.samples, say=lambda m: None,
                                   compose=mode == "composed")[0]
            for c in clips:
                heading[mode].append(abs(analyse(c).heading_change - truth) <= 45.0)
                ok = state_ok(analyse(_part(c, 0.0, 0.4)), first) and state_ok(analyse(_part(c, 0.7, 1.0)), then)
                res[mode].append(ok)
                by_pair.setdefault(f"{first}->{then}", {"whole": [], "composed": []})[mode].append(ok)
        print(f"{n + 1}/{len(rows)} {cap!r}: whole {np.mean(res['whole']):.2f}, composed "
              f"{np.mean(res['composed']):.2f}", file=sys.stderr, flush=True)
    print(f"{len(rows)} sequence clips x {a.samples}: whole {100 * np.mean(res['whole']):.0f} %, composed "
          f"{100 * np.mean(res['composed']):.0f} %; net heading within 45° of the clip's: whole "
          f"{100 * np.mean(heading['whole']):.0f} %, composed {100 * np.mean(heading['composed']):.0f} %")
    for k, v in sorted(by_pair.items()):
        print(f"  {k} ({len(v['whole'])}): whole {100 * np.mean(v['whole']):.0f} %, "
              f"composed {100 * np.mean(v['composed']):.0f} %")


if __name__ == "__main__":
    main()
