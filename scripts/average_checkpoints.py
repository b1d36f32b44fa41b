"""Average the EMA weights of denoiser checkpoints fine-tuned from one start ("model soup", Wortsman et al. 2022):
each checkpoint is first re-expressed in the last one's feature statistics (``train.warm_start``'s refit of the
input and output layers, exact), then the weights are averaged; the result is the last checkpoint with the averaged
weights (its priors, clock and provenance, and ``averaged_from`` naming the inputs), ready for ``kirin export
denoiser``.

    python scripts/average_checkpoints.py A.pt B.pt --out .cache/train/soup.pt
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> None:
    import torch

    from kirin_core.diffusion.denoiser import Denoiser, DenoiserConfig
    from kirin_core.diffusion.train import load_checkpoint, save_checkpoint, warm_start
    from kirin_core.motion.features import FeatureStats
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoints", nargs="+")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    last = load_checkpoint(a.checkpoints[-1])
    stats = FeatureStats(mean=np.asarray(last["stats_mean"]), std=np.asarray(last["stats_std"]),
                         count=int(last.get("stats_count", 0)))
    mcfg = DenoiserConfig.from_dict(last["model_config"])
    sds = []
    for path in a.checkpoints:
        model = Denoiser(mcfg)
        warm_start(model, path, stats, mcfg)                  # in the last checkpoint's statistics
        sds.append(model.state_dict())
    avg = {k: torch.stack([sd[k].float() for sd in sds]).mean(0).to(sds[-1][k].dtype) for k in sds[-1]}
    out = dict(last, ema=avg, model=avg, opt=None, averaged_from=[str(p) for p in a.checkpoints])
    save_checkpoint(Path(a.out), out)
    print(f"{a.out}: the mean of {len(sds)} checkpoints' EMA weights, in {a.checkpoints[-1]}'s statistics")


if __name__ == "__main__":
    main()
