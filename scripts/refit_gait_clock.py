"""Refit a checkpoint's sampling-time gait clock (stride model) on its dataset and write a fixed copy
(`python scripts/refit_gait_clock.py CKPT DATASET OUT`): for checkpoints of runs with feature weights trained before
the stride model decoded the cache with the dataset's own statistics (train.py `TrainingData.decoded`). The network
is untouched (it trains on each clip's own clock); only the clock the sampler drives it with changes."""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from kirin_core.diffusion.train import load_checkpoint  # noqa: E402
from kirin_core.diffusion.training_data import TrainingData  # noqa: E402


def main(ckpt: str, dataset: str, out: str) -> None:
    import torch
    state = load_checkpoint(Path(ckpt))
    weights = (state.get("train_config") or {}).get("feature_weights")
    data = TrainingData(dataset, encoders=state.get("train_config", {}).get("encoders", "onnx"), progress=False,
                        feature_weights=weights)
    old, new = state.get("gait_clock") or {}, data.stride_model().to_dict()
    state["gait_clock"] = new
    torch.save(state, out)
    print(f"{out}: gait clock refitted (clock from √Froude {old.get('min_froude', float('nan')):.3f} → "
          f"{new['min_froude']:.3f})")


if __name__ == "__main__":
    if len(sys.argv) != 4:
        raise SystemExit(__doc__)
    main(*sys.argv[1:4])
