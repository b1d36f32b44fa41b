"""A tiny denoiser for plumbing tests of the add-on: 12 training steps on 24 synthetic clips (configs/tiny.json),
exported to ONNX with the hash text/image encoders. Its motion is meaningless; it exercises the run-time path."""
from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def train_tiny(folder: Path, steps: int, **model_flags: bool):
    """24 synthetic clips in ``folder/ds`` and configs/tiny.json trained ``steps`` steps into ``folder/run`` (the
    model's latent inputs switched by ``model_flags``, e.g. phase=True); returns the TrainConfig. Needs torch."""
    from kirin_core.data.dataset import build
    from kirin_core.diffusion.train import TrainConfig, train
    folder = Path(folder)
    build(folder / "ds", 24, progress=False)
    cfg = TrainConfig.load(ROOT / "configs" / "tiny.json")
    cfg.dataset, cfg.out, cfg.steps, cfg.checkpoint_every = str(folder / "ds"), str(folder / "run"), steps, steps
    cfg.model = {**cfg.model, **model_flags}
    train(cfg, progress=False)
    return cfg


def make_tiny_denoiser(folder: Path) -> Path:
    """Train and export into ``folder``; returns the .onnx path (its .json sits next to it). Needs torch."""
    from kirin_core.diffusion.export_onnx import export_model
    from kirin_core.diffusion.train import load_checkpoint_model
    folder = Path(folder)
    cfg = train_tiny(folder, 12)
    model, stats, _ = load_checkpoint_model(Path(cfg.out) / "latest.pt")
    onnx_path, _ = export_model(model, stats, folder / "den", extra={"encoders": "hash"})
    return Path(onnx_path)


def copy_without(onnx_path: Path, key: str, folder: Path) -> Path:
    """A copy of an exported model in ``folder`` whose json lacks ``key``; returns the copy's .onnx path."""
    import json
    onnx_path, folder = Path(onnx_path), Path(folder)
    meta = json.loads(onnx_path.with_suffix(".json").read_text())
    meta.pop(key)
    bad = folder / "bad"
    bad.with_suffix(".onnx").write_bytes(onnx_path.read_bytes())
    bad.with_suffix(".json").write_text(json.dumps(meta))
    return bad.with_suffix(".onnx")


def warm_started(ckpt: Path, **latents: bool):
    """(old EMA model, a model with the given clock inputs switched on warm-started from it), both in eval mode."""
    from kirin_core.diffusion.denoiser import Denoiser, DenoiserConfig
    from kirin_core.diffusion.train import load_checkpoint, load_checkpoint_model, warm_start
    old, stats, _ = load_checkpoint_model(ckpt)
    mcfg = DenoiserConfig.from_dict({**load_checkpoint(ckpt)["model_config"], **latents})
    new = Denoiser(mcfg)
    warm_start(new, ckpt, stats, mcfg)
    return old, new.eval()


def step_args(g):
    """The seven base inputs of one denoiser call (2 rows, 15 frames, 3 tokens) and a random gait-clock phase."""
    import torch
    args = (torch.randn(2, 15, 425, generator=g), torch.tensor([10.0, 700.0]), torch.randn(2, 3, 384, generator=g),
            torch.ones(2, 3), torch.zeros(2, 1280), torch.zeros(2), torch.ones(2, 15))
    return args, torch.nn.functional.normalize(torch.randn(2, 15, 2, generator=g), dim=-1)
