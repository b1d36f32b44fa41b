"""Fit the sampling priors of an exported denoiser — the turn prior (:mod:`kirin_core.motion.turns`) and the stay
prior (:mod:`kirin_core.motion.stays`) — on its dataset's training split and write them into the model's json
(`python scripts/fit_sampling_priors.py MODEL.onnx DATASET [--only turn_prior|stay_prior] [--write]`): for models
exported before checkpoints carried them. The network is untouched; only what the sampler holds a turn's angle and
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("dataset")
    ap.add_argument("--only", choices=("turn_prior", "stay_prior"), default=None, help="fit only this prior")
    ap.add_argument("--write", action="store_true", help="write the priors into the model's json")
    a = ap.parse_args()
    json_path = Path(a.model).with_suffix(".json")
    meta = json.loads(json_path.read_text(encoding="utf-8"))
    encoders = meta.get("encoders", "onnx")
    data = TrainingData(a.dataset, encoders=encoders, progress=False,
                        feature_weights=(meta.get("train_config") or {}).get("feature_weights"))
    fitted = {}
    if a.only in (None, "turn_prior"):
        fitted["turn_prior"] = prior = data.turn_prior()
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
            p = fitted["turn_prior"].probabilities(pooled)
            expected = float(p @ fitted["turn_prior"].quartiles[:, 1])
            said.append(f"turn class {int(np.argmax(p))} ({p.max():.2f}), expected {expected:.0f}°")
        if "stay_prior" in fitted:
            said.append(f"p(stay) {fitted['stay_prior'].probabilities(pooled)[0]:.2f}")
        print(f"{text!r}: " + "; ".join(said))
    if a.write:
        meta.update({k: v.to_dict() for k, v in fitted.items()})
        save_text(json_path, json.dumps(meta, indent=1), overwrite=True)
        print(f"{json_path}: {', '.join(fitted)} written")


if __name__ == "__main__":
    main()
