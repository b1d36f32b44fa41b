"""Sampler settings judged on the dataset's own test split (never trained on), before the held-out prompts are read
(MODEL_CARD, "Fourth round"). Every single-segment test clip is prompted with its plainest caption for ``--seconds``:

* turning gait clips: the generated net heading change against the clip's (median ratio, |error|, within 45°);
* every gait clip: the heading within 45° of the clip's, and the footfall family the clip itself shows;
* behaviour clips: the held-out set's judge of that behaviour (sit, lie, still, jump, look, wag, scratch, bow, shake).

    python scripts/validate_sampler.py --model models/kirin_denoiser.onnx --dataset .cache/ds_v4d \\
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
from kirin_core.eval.heldout import judge_clip  # noqa: E402
from kirin_core.eval.realism import analyse, gait_family  # noqa: E402
from kirin_core.motion.clip import load_clip  # noqa: E402
from kirin_core.motion.features import FEATURE_DIM, SLICES  # noqa: E402


# The held-out judge for each synthesised behaviour that has one.
BEHAVIOUR_JUDGE = {"sit": "sit", "lie_down": "lie", "lie_side": "lie", "idle": "still", "jump_forward": "jump",
                   "jump_up": "jump", "jump_over": "jump", "rear_up": "rear", "graze": "head_down",
                   "sniff": "head_down", "look_left": "look", "look_right": "look", "look_around": "look",
                   "tail_wag": "wag", "scratch": "scratch", "play_bow": "bow", "shake": "shake"}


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

    def guide(c, u, _g, _rescale=0.0):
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
    ap.add_argument("--samples", type=int, default=2)
    ap.add_argument("--candidates", type=int, default=None,
                    help="draws per sample, the best kept (default: kirin generate's; 1 = the first draw)")
    ap.add_argument("--gait-prior", default=None,
                    help="gait prior .json (default: the shipped one); 'none': the legs as the network drew them")
    ap.add_argument("--gaits-only", action="store_true", help="judge the gait clips only")
    ap.add_argument("--behaviours-only", action="store_true", help="judge the behaviour clips only")
    ap.add_argument("--behaviour-bank", default=None,
                    help="behaviour bank .npz (default: the shipped one); 'none': prompts read as written")
    a = ap.parse_args()
    ds = Path(a.dataset)
    items = [e for e in map(json.loads, (ds / "index.jsonl").read_text().splitlines())
             if e["split"] == "test" and len(e["segments"]) == 1]
    truth = [analyse(load_clip(ds / e["file"])) for e in items]
    gen = Generator(a.model, threads=1, gait_prior=None if a.gait_prior in (None, "none") else a.gait_prior)
    if a.gait_prior == "none":
        gen.gait_prior = None
    if a.behaviour_bank == "none":
        gen.behaviour_bank = None
    elif a.behaviour_bank:
        from kirin_core.diffusion.prompt_behaviour import BehaviourBank
        gen.behaviour_bank = BehaviourBank.load(a.behaviour_bank)
    base = float(gen.denoiser.meta.get("guidance", 1.5))
    for v in a.variants.split(","):
        sampler.guide = guide_for(v, base)
        ratio, err, heading_ok, gait_ok, beh = [], [], [], [], {}
        for e, t in zip(items, truth):
            seg = e["segments"][0]
            behaviour = BEHAVIOUR_JUDGE.get(seg["name"])
            if seg["kind"] != "gait" and (behaviour is None or a.gaits_only):
                continue
            if seg["kind"] == "gait" and a.behaviours_only:
                continue
            prompt = min(e["captions"], key=len)          # the plainest caption ("A fox trots and turns right.")
            f = gen.features(gen.conditions(prompt, None, say=lambda s: None), a.seconds, seed=0,
                             variations=a.samples, candidates=a.candidates)
            for clip in gen.clips(f, prompt=prompt):
                m = analyse(clip)
                if seg["kind"] == "gait":
                    heading_ok.append(abs(m.heading_change - t.heading_change) <= 45)
                    gait_ok.append(gait_family(m.gait) == gait_family(t.gait))
                    if abs(t.heading_change) > 20:
                        err.append(abs(m.heading_change - t.heading_change))
                        ratio.append(m.heading_change / t.heading_change)
                else:
                    item = {"kind": behaviour, "expect": {"behaviour": behaviour}}
                    beh.setdefault(behaviour, []).append(judge_clip(item, clip, m)[0])
        allb = [x for xs in beh.values() for x in xs] or [np.nan]
        print(f"{v}: turning clips: heading ratio median {np.median(ratio):.2f}, |error| median {np.median(err):.0f}°; "
              f"gait clips: heading within 45° {100 * np.mean(heading_ok):.0f} %, footfall family {100 * np.mean(gait_ok):.0f} %; "
              f"behaviours {100 * np.mean(allb):.0f} % ("
              + ", ".join(f"{k} {100 * np.mean(x):.0f}" for k, x in sorted(beh.items())) + ")", flush=True)

if __name__ == "__main__":
    main()
