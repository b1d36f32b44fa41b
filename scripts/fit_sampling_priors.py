"""Fit the sampling priors of an exported denoiser — the turn prior (:mod:`kirin_core.motion.turns`; the token
reader, or ``--pooled`` the first one) and the stay prior (:mod:`kirin_core.motion.stays`) — on its dataset's
training split and write them into the model's json (`python scripts/fit_sampling_priors.py MODEL.onnx DATASET
[--only turn_prior|stay_prior] [--pooled] [--test] [--write]`): for models exported before checkpoints carried them.
``--test`` also reads the dataset's test split: how often a caption's drawn turn is within 45° of its clip's. The network is untouched; only what the sampler holds a turn's angle and
staying in place to is added. Prints the bands' training quartiles and what the priors say of a few plain prompts."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from kirin_core.diffusion.conditions import get_encoders, stack_text  # noqa: E402
from kirin_core.diffusion.sampler import Conditions, pooled_text  # noqa: E402
from kirin_core.diffusion.training_data import TrainingData  # noqa: E402
from kirin_core.fileio import save_text  # noqa: E402
from kirin_core.motion.turns import TURN_EDGES, turn_label  # noqa: E402

PROBES = ("A dog walks forward.", "A fox trots and turns right.", "A horse walks in a circle to the left.",
          "A deer turns around.", "A cat stands still.", "A fox backs up slowly.", "A dog sits down.")


def within_45(prior, test: TrainingData) -> None:
    """Print the share of the test split's captions whose drawn turn (the prior's probabilities, each class's angle
    uniform between its quartiles) lands within 45° of their clip's heading change: turning and straight apart."""
    tokens, h = test.caption_tokens(list(test.headings()))
    lo, hi = prior.quartiles[:, 0], prior.quartiles[:, 2]
    ok = []
    for tok, hv in zip(tokens, h):
        p = prior.probabilities(np.asarray(tok, np.float64) if prior.READS_TOKENS else tok.astype(np.float64).mean(0))
        a, b = np.clip(hv - 45, lo, hi), np.clip(hv + 45, lo, hi)
        frac = np.where(hi - lo > 1e-6, (b - a) / np.maximum(hi - lo, 1e-9), (np.abs(lo - hv) <= 45).astype(float))
        ok.append(float(p @ frac))
    ok, turning = np.array(ok), np.abs(h) >= TURN_EDGES[len(TURN_EDGES) // 2]
    print(f"test split: drawn turn within 45° of the clip's: turning captions {ok[turning].mean():.1%} "
          f"({int(turning.sum())}), straight {ok[~turning].mean():.1%} ({int((~turning).sum())})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("dataset")
    ap.add_argument("--only", choices=("turn_prior", "stay_prior"), default=None, help="fit only this prior")
    ap.add_argument("--pooled", action="store_true", help="the first turn prior (a mean of the tokens)")
    ap.add_argument("--test", action="store_true", help="score the turn prior on the test split's captions")
    ap.add_argument("--write", action="store_true", help="write the priors into the model's json")
    a = ap.parse_args()
    json_path = Path(a.model).with_suffix(".json")
    meta = json.loads(json_path.read_text(encoding="utf-8"))
    encoders = meta.get("encoders", "onnx")
    data = TrainingData(a.dataset, encoders=encoders, progress=False,
                        feature_weights=(meta.get("train_config") or {}).get("feature_weights"))
    fitted = {}
    if a.only in (None, "turn_prior"):
        fitted["turn_prior"] = prior = data.turn_prior() if a.pooled else data.token_turn_prior(
            progress=lambda e, n, loss: print(f"turn reader: epoch {e}/{n}, loss {loss:.3f}", flush=True))
        counts = np.bincount(turn_label(data.headings()), minlength=len(TURN_EDGES) + 1)
        for c, (n, q) in enumerate(zip(counts, prior.quartiles)):
            print(f"turn class {c}: {n:5d} clips, heading quartiles {q[0]:7.1f} {q[1]:7.1f} {q[2]:7.1f}°")
    if a.only in (None, "stay_prior"):
        fitted["stay_prior"] = stay = data.stay_prior()
        for c, q in enumerate(stay.quartiles):
            print(f"stay band {c}: root path quartiles {q[0]:.3f} {q[1]:.3f} {q[2]:.3f} leg lengths")
    text_enc = get_encoders(encoders)[0]
    for text in PROBES:
        z, m = stack_text(text_enc.encode_tokens([text]))
        pooled = pooled_text(Conditions(z, m))
        said = []
        if "turn_prior" in fitted:
            p = fitted["turn_prior"].probabilities(
                np.asarray(z, np.float64).reshape(-1, z.shape[-1])[np.asarray(m).reshape(-1) > 0]
                if fitted["turn_prior"].READS_TOKENS else pooled)
            expected = float(p @ fitted["turn_prior"].quartiles[:, 1])
            said.append(f"turn class {int(np.argmax(p))} ({p.max():.2f}), expected {expected:.0f}°")
        if "stay_prior" in fitted:
            said.append(f"p(stay) {fitted['stay_prior'].probabilities(pooled)[0]:.2f}")
        print(f"{text!r}: " + "; ".join(said))
    if a.test and "turn_prior" in fitted:
        within_45(fitted["turn_prior"], TrainingData(a.dataset, encoders=encoders, split="test", progress=False))
    if a.write:
        meta.update({k: v.to_dict() for k, v in fitted.items()})
        save_text(json_path, json.dumps(meta, indent=1), overwrite=True)
        print(f"{json_path}: {', '.join(fitted)} written")


if __name__ == "__main__":
    main()
