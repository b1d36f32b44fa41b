"""``kirin export scorer``: train the prompt scorer of :mod:`kirin_core.diffusion.rerank` on a dataset's training
split and write it as ONNX (opset 17) + its json. Torch is needed here (export time only).

The network and its training are :mod:`kirin_core.eval.evaluator`'s (one implementation of the text–motion
contrastive model); the scorer is that model trained with its own seed for a fixed number of steps, so the same
command gives the same weights on one machine. The graph: ``motion (B, 200, 425)`` normalised with the dataset's
statistics, ``frame_mask (B, 200)``, ``text_pooled (1, 384)`` (the prompt's mean MiniLM token feature) →
``similarity (B,)``, the cosine of the two embeddings.
"""
from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import torch

from ..errors import KirinError
from ..fileio import atomic_path
from ..motion.features import FEATURE_DIM, LAYOUT, FeatureStats
from .rerank import SCORER_FORMAT, SCORER_FRAMES, SCORER_INPUTS, SCORER_OUTPUT, SCORER_VERSION


class _ScorerGraph(torch.nn.Module):
    """Both encoders of an evaluator as one graph: the cosine of each motion with the prompt."""

    def __init__(self, ev):
        super().__init__()
        self.motion, self.text = ev.m.eval(), ev.t.eval()

    def forward(self, motion: torch.Tensor, frame_mask: torch.Tensor, text_pooled: torch.Tensor) -> torch.Tensor:
        return (self.motion(motion, frame_mask) * self.text(text_pooled)).sum(-1)


def export_scorer(ev, stats: FeatureStats, out: str | os.PathLike, overwrite: bool = False,
                  extra: dict | None = None) -> tuple[Path, Path]:
    """``out.onnx`` + ``out.json`` of a trained :class:`kirin_core.eval.evaluator.Evaluator`."""
    out = Path(out)
    onnx_path, json_path = out.with_suffix(".onnx"), out.with_suffix(".json")
    if not overwrite:
        for p in (onnx_path, json_path):
            if p.exists():
                raise KirinError(f"{p} already exists; pass --overwrite to replace it.")
    onnx_path.parent.mkdir(parents=True, exist_ok=True)
    g = torch.Generator().manual_seed(0)
    example = (torch.randn(2, SCORER_FRAMES, FEATURE_DIM, generator=g), torch.ones(2, SCORER_FRAMES),
               torch.randn(1, 384, generator=g))
    example[1][1, 120:] = 0
    with atomic_path(onnx_path, overwrite=True) as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with torch.no_grad():
            torch.onnx.export(_ScorerGraph(ev), example, str(tmp), input_names=SCORER_INPUTS,
                              output_names=[SCORER_OUTPUT],
                              dynamic_axes={"motion": {0: "B"}, "frame_mask": {0: "B"}, SCORER_OUTPUT: {0: "B"}},
                              opset_version=17, dynamo=False, do_constant_folding=True)
    meta = {"format": SCORER_FORMAT, "version": SCORER_VERSION, "feature_dim": FEATURE_DIM,
            "layout": [f"{n}:{k}" for n, k in LAYOUT], "frames": SCORER_FRAMES,
            "stats": {"mean": [float(v) for v in stats.mean], "std": [float(v) for v in stats.std]},
            "training": dict(ev.meta), **(extra or {})}
    with atomic_path(json_path, overwrite=True) as tmp:
        tmp.write_text(json.dumps(meta, indent=1), encoding="utf-8")
    return onnx_path, json_path


def cli_export(args) -> int:
    """Train on ``--dataset``'s training split (``--steps``, ``--seed``) or take a trained ``--evaluator`` file,
    then write ``--out``."""
    from ..eval.evaluator import Evaluator, train_evaluator
    from ..eval.motion_eval import _caps, _split
    from ..fileio import check_writable
    from .conditions import encoder_tag
    from .train import _git_commit
    from .training_data import TrainingData
    steps = int(args.steps)
    if not args.evaluator and steps < 1:
        raise KirinError(f"The scorer needs at least one training step; got {steps}.")
    out = Path(args.out)
    for p in (out.with_suffix(".onnx"), out.with_suffix(".json")):     # before minutes of training
        check_writable(p, args.overwrite, make_parents=True)
    train = TrainingData(args.dataset, "onnx", split="train", progress=False)
    if args.evaluator:
        ev = Evaluator.load(args.evaluator)
    else:
        print(f"kirin: training the prompt scorer on {len(train)} clips of {args.dataset}, {steps} steps")
        clips = range(len(train))
        ev = train_evaluator([_split(train, i) for i in clips], [_caps(train, i) for i in clips],
                             seconds=float("inf"), max_steps=steps, seed=int(args.seed),
                             say=lambda m: print(f"kirin: {m}"))
    extra = {"encoder_tag": encoder_tag("onnx"), "dataset": str(args.dataset), "commit": _git_commit(),
             "source": str(args.evaluator) if args.evaluator else "kirin export scorer"}
    onnx_path, json_path = export_scorer(ev, train.stats, args.out, overwrite=args.overwrite, extra=extra)
    print(f"{onnx_path} ({onnx_path.stat().st_size / 1e6:.1f} MB) and {json_path} written.")
    return 0


__all__ = ["cli_export", "export_scorer"]
