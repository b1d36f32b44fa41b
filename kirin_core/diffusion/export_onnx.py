"""Export the denoiser as ONE diffusion step to ONNX (opset 17) plus the model config json the sampler reads.

Graph inputs (float32; batch B, frames T and text tokens L are dynamic): ``x_t (B,T,D)``, ``t (B,)``,
``z_text (B,L,384)``, ``text_mask (B,L)``, ``z_img (B,1280)``, ``img_flag (B,)``, ``frame_mask (B,T)``; output
``x0 (B,T,D)``; a model with the gait clock also takes ``phase (B,T,2)`` and ``phase_flag (B,T)``. Conditional
and unconditional rows go in one batch (the sampler stacks them). The json next to it
(``<name>.json``) holds the format/version, the feature dimension and layout, the dataset statistics, the schedule,
the network config and provenance; :func:`kirin_core.diffusion.onnx_model.load_model` checks them.

Torch is needed here (export time only).
"""
from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np
import torch

from ..errors import KirinError
from ..fileio import atomic_path
from ..motion.features import FEATURE_DIM, LAYOUT, FeatureStats
from .denoiser import Denoiser
from .onnx_model import BASE_INPUTS, FLIGHT_INPUTS, MODEL_FORMAT, MODEL_VERSION, PHASE_INPUTS
from .sampler import SAMPLING_PRIORS

INPUT_NAMES = BASE_INPUTS
PHASE_INPUT_NAMES = PHASE_INPUTS


def input_names(model: Denoiser) -> list[str]:
    """The graph's inputs: the seven above, plus ``phase (B,T,2)`` and ``phase_flag (B,T)`` for a model with the
    gait clock and ``flight (B,T)``, ``flight_flag (B,T)`` for one with the flight clock."""
    return INPUT_NAMES + (PHASE_INPUT_NAMES if model.config.phase else []) + \
        (FLIGHT_INPUTS if model.config.flight else [])


class _ByName(torch.nn.Module):
    """The denoiser called with its graph inputs by name (positions follow :func:`input_names`)."""

    def __init__(self, model: Denoiser):
        super().__init__()
        self.model, self.names = model, input_names(model)

    def forward(self, *args):
        return self.model(**dict(zip(self.names, args)))


def example_inputs(model: Denoiser, b: int = 2, t_len: int = 12, l: int = 5):
    c = model.config
    g = torch.Generator().manual_seed(0)
    tm = torch.ones(b, l)
    tm[-1, 2:] = 0
    base = (torch.randn(b, t_len, c.feature_dim, generator=g), torch.full((b,), 500.0),
            torch.randn(b, l, c.text_dim, generator=g), tm, torch.randn(b, c.image_dim, generator=g),
            torch.ones(b), torch.ones(b, t_len))
    if c.phase:
        ang = torch.rand(b, t_len, generator=g) * 6.2831853
        base = base + (torch.stack([torch.cos(ang), torch.sin(ang)], dim=-1), torch.ones(b, t_len))
    if c.flight:
        base = base + (torch.rand(b, t_len, generator=g), torch.ones(b, t_len))
    return base


def export_step(model: Denoiser, path: str | os.PathLike, overwrite: bool = False) -> Path:
    """Write the one-step ONNX graph of ``model`` (eval mode) atomically."""
    model = model.eval()
    path = Path(path)
    dyn = {"x_t": {0: "B", 1: "T"}, "t": {0: "B"}, "z_text": {0: "B", 1: "L"}, "text_mask": {0: "B", 1: "L"},
           "z_img": {0: "B"}, "img_flag": {0: "B"}, "frame_mask": {0: "B", 1: "T"}, "x0": {0: "B", 1: "T"},
           "phase": {0: "B", 1: "T"}, "phase_flag": {0: "B", 1: "T"},
           "flight": {0: "B", 1: "T"}, "flight_flag": {0: "B", 1: "T"}}
    names = input_names(model)
    dyn = {k: v for k, v in dyn.items() if k in names or k == "x0"}
    with atomic_path(path, overwrite=overwrite) as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with torch.no_grad():
            torch.onnx.export(_ByName(model), example_inputs(model), str(tmp), input_names=names, output_names=["x0"],
                              dynamic_axes=dyn, opset_version=17, dynamo=False, do_constant_folding=True)
    return path


def model_json(model: Denoiser, stats: FeatureStats, schedule: str = "cosine", sample_steps: int = 50,
               guidance: float = 1.5, method: str = "ddpm", extra: dict | None = None) -> dict:
    c = model.config
    return {"format": MODEL_FORMAT, "version": MODEL_VERSION, "feature_dim": FEATURE_DIM,
            "layout": [f"{n}:{k}" for n, k in LAYOUT], "fps": 20.0, "max_frames": c.max_frames,
            "max_text_tokens": 32, "text_dim": c.text_dim, "image_dim": c.image_dim,
            "schedule": {"kind": schedule, "train_steps": c.train_steps, "sample_steps": sample_steps,
                         "method": method},
            "guidance": guidance, "network": c.to_dict(),
            "stats": {"mean": [float(v) for v in stats.mean], "std": [float(v) for v in stats.std],
                      "count": int(stats.count)},
            **(extra or {})}


def export_model(model: Denoiser, stats: FeatureStats, out: str | os.PathLike, overwrite: bool = False,
                 **kw) -> tuple[Path, Path]:
    """``out.onnx`` + ``out.json`` (same stem). A model with the gait clock needs its stride model in
    ``extra["gait_clock"]`` (the checkpoint's), or the sampler could not drive it."""
    out = Path(out)
    if model.config.phase and not (kw.get("extra") or {}).get("gait_clock"):
        raise KirinError("A denoiser with the gait clock is exported with its stride model (extra['gait_clock']).")
    if model.config.flight and not (kw.get("extra") or {}).get("flight_prior"):
        raise KirinError("A denoiser with the flight clock is exported with its prior (extra['flight_prior']).")
    onnx_path = out.with_suffix(".onnx")
    json_path = out.with_suffix(".json")
    if not overwrite:
        for p in (onnx_path, json_path):
            if p.exists():
                raise KirinError(f"{p} already exists; pass --overwrite to replace it.")
    onnx_path.parent.mkdir(parents=True, exist_ok=True)
    export_step(model, onnx_path, overwrite=True)
    with atomic_path(json_path, overwrite=True) as tmp:
        tmp.write_text(json.dumps(model_json(model, stats, **kw), indent=1), encoding="utf-8")
    return onnx_path, json_path


def checkpoint_extra(model: Denoiser, meta: dict, where: str, encoder_tag: str | None = None) -> dict:
    """The json fields an exported checkpoint carries beside the network: provenance, training config, encoders and
    the latent clocks' settings (a model with a clock input and no settings for it is refused)."""
    priors = tuple(SAMPLING_PRIORS)
    extra = {"provenance": {k: v for k, v in meta.items() if k not in ("train_config", "flight_prior") + priors},
             "train_config": meta["train_config"],
             "encoders": meta["encoders"] or "onnx",
             "encoder_tag": encoder_tag or meta.get("encoder_tag", "")}
    if model.config.phase:
        if not meta.get("gait_clock"):
            raise KirinError(f"{where} has the gait-clock input but no stride model to drive it.")
        extra["gait_clock"] = meta["gait_clock"]
    if model.config.flight:
        if not meta.get("flight_prior"):
            raise KirinError(f"{where} has the flight-clock input but no prior to draw it.")
        extra["flight_prior"] = meta["flight_prior"]
    extra.update({k: meta[k] for k in priors if meta.get(k)})    # older checkpoints sample unheld without them
    return extra


def cli_export(args) -> int:
    from .train import load_checkpoint_model
    model, stats, meta = load_checkpoint_model(args.checkpoint, ema=not args.raw)
    extra = checkpoint_extra(model, meta, str(args.checkpoint), getattr(args, "encoder_tag", None))
    onnx_path, json_path = export_model(model, stats, args.out, overwrite=args.overwrite,
                                        sample_steps=args.steps, guidance=args.guidance,
                                        method=getattr(args, "method", "ddpm"), extra=extra)
    size = onnx_path.stat().st_size / 1e6
    print(f"{onnx_path} ({size:.1f} MB) and {json_path} written.")
    return 0


__all__ = ["INPUT_NAMES", "MODEL_FORMAT", "MODEL_VERSION", "PHASE_INPUT_NAMES", "checkpoint_extra", "export_model",
           "export_step",
           "input_names", "model_json"]
