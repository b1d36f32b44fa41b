"""Do generated turns turn by the angle the caption's clip turned? On the dataset's own test split (never trained on):
the single-gait turning clips, prompted with their plain caption for ``--seconds``, the generated net heading change
against the clip's (median ratio and |error|), for guidance variants. Used to choose a guidance before the held-out
prompts are read (MODEL_CARD, "Fourth round").

    python scripts/validate_turns.py --model models/kirin_denoiser.onnx --dataset .cache/ds_v4d \\
        --variants none,g=0.5,rescale=0.7,rotations_6d=0.5+root_yaw_velocity=0.5
A variant is ``none`` or ``+``-joined ``g=G`` (the whole guidance scale), ``BLOCK=G`` (one feature block's scale) and
``rescale=PHI`` (the guided prediction rescaled to the conditional one's spread, Lin et al. 2024).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import kirin_core.diffusion.sampler as sampler  # noqa: E402
from kirin_core.diffusion.generate import Generator  # noqa: E402
from kirin_core.eval.realism import analyse  # noqa: E402
from kirin_core.motion.clip import load_clip  # noqa: E402
from kirin_core.motion.features import FEATURE_DIM, SLICES  # noqa: E402


def guide_for(variant: str, base: float):
    gv, phi = np.full(FEATURE_DIM, base), None
    for part in variant.split("+"):
        if part == "none":
            continue
        key, val = part.split("=")
        if key == "g":
            gv[:] = float(val)
        elif key == "rescale":
            phi = float(val)
        else:
            gv[SLICES[key]] = float(val)

    def guide(c, u, _g):
        x = c + gv * (c - u)
        if phi is not None:
            sc, sx = c.std(axis=(1, 2), keepdims=True), x.std(axis=(1, 2), keepdims=True)
            x = phi * x * sc / np.maximum(sx, 1e-8) + (1 - phi) * x
        return x
    return guide


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=None)
    ap.add_argument("--dataset", required=True)
    ap.add_argument("--variants", default="none")
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--clips", type=int, default=12)
    ap.add_argument("--samples", type=int, default=2)
    a = ap.parse_args()
    ds = Path(a.dataset)
    items = [e for e in map(json.loads, (ds / "index.jsonl").read_text().splitlines())
             if e["split"] == "test" and len(e["segments"]) == 1 and e["segments"][0]["kind"] == "gait"
             and abs(e["segments"][0]["turn"]) > 20][:a.clips]
    truth = [analyse(load_clip(ds / e["file"])).heading_change for e in items]
    gen = Generator(a.model, threads=1)
    base = float(gen.denoiser.meta.get("guidance", 1.5))
    for v in a.variants.split(","):
        sampler.guide = guide_for(v, base)
        err, ratio = [], []
        for e, t in zip(items, truth):
            prompt = min(e["captions"], key=len)          # the plainest caption ("A fox trots and turns right.")
            f = gen.features(gen.conditions(prompt, None, say=lambda s: None), a.seconds, seed=0,
                             variations=a.samples)
            for clip in gen.clips(f, prompt=prompt):
                h = analyse(clip).heading_change
                err.append(abs(h - t))
                ratio.append(h / t)
        print(f"{v}: heading ratio median {np.median(ratio):.2f}, |error| median {np.median(err):.0f}°, "
              f"within 45° {100 * np.mean(np.array(err) <= 45):.0f} % ({len(err)} samples)", flush=True)


if __name__ == "__main__":
    main()
