"""``kirin export gait-prior --dataset D [--out models/kirin_gait_prior.json]``: fit the gait a prompt names
(:class:`kirin_core.motion.gait_prior.GaitPrior`) on a dataset's training captions and write it (numpy; minutes,
mostly reading the captions through the text encoder)."""
from __future__ import annotations

from pathlib import Path

from ..fileio import check_writable
from ..motion.gait_prior import DEFAULT_PATH


def cli_export(args) -> int:
    from .train import _git_commit
    from .training_data import TrainingData
    out = Path(args.out or DEFAULT_PATH)
    check_writable(out, args.overwrite, make_parents=True)          # before minutes of fitting
    data = TrainingData(args.dataset, "onnx", split="train", progress=False)
    print(f"kirin: fitting the gait prior on the captions of {len(data.entries)} clips of {args.dataset}")
    prior = data.gait_prior()
    prior.meta = {"dataset": str(args.dataset), "commit": _git_commit(), "clips": len(data.entries),
                  "source": "kirin export gait-prior"}
    prior.save(out, overwrite=args.overwrite)
    print(f"{out} written.")
    return 0


__all__ = ["cli_export"]
