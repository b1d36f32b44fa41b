"""A tiny denoiser for plumbing tests of the add-on: 12 training steps on 24 synthetic clips (configs/tiny.json),
exported to ONNX with the hash text/image encoders. Its motion is meaningless; it exercises the run-time path."""
from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def make_tiny_denoiser(folder: Path) -> Path:
    """Train and export into ``folder``; returns the .onnx path (its .json sits next to it). Needs torch."""
    from kirin_core.data.dataset import build
    from kirin_core.diffusion.export_onnx import export_model
    from kirin_core.diffusion.train import TrainConfig, load_checkpoint_model, train
    folder = Path(folder)
    build(folder / "ds", 24, progress=False)
    cfg = TrainConfig.load(ROOT / "configs" / "tiny.json")
    cfg.dataset, cfg.out, cfg.steps, cfg.checkpoint_every = str(folder / "ds"), str(folder / "run"), 12, 12
    train(cfg, progress=False)
    model, stats, _ = load_checkpoint_model(Path(cfg.out) / "latest.pt")
    onnx_path, _ = export_model(model, stats, folder / "den", extra={"encoders": "hash"})
    return Path(onnx_path)
