"""A tiny Guo et al.-style text–motion evaluator, trained contrastively (symmetric InfoNCE) on the TRAIN split.

- motion encoder: normalised features (T ≤ 200, 425) → 1-D conv stack (strides 1, 2, 2) → masked mean + max pool →
  linear → 256, L2-normalised;
- text encoder: the cached MiniLM token features (the shipped ONNX text encoder), mean-pooled over tokens → MLP →
  256, L2-normalised.

Saved as a small torch file (config + state dicts). torch is needed to train and to embed (an evaluation tool, not
part of the run-time path).
"""
from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..errors import KirinError
from ..motion.features import FEATURE_DIM

EMBED = 256
MAX_FRAMES = 200
TEXT_DIM = 384


class MotionEncoder(nn.Module):
    def __init__(self, width: int = 192, dim: int = EMBED, in_dim: int = FEATURE_DIM):
        super().__init__()
        self.inp = nn.Linear(in_dim, width)
        self.convs = nn.ModuleList([nn.Conv1d(width, width, 5, stride=s, padding=2) for s in (1, 2, 2)])
        self.out = nn.Sequential(nn.Linear(2 * width, width), nn.GELU(), nn.Linear(width, dim))

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        h = self.inp(x).transpose(1, 2)                   # (B, W, T)
        m = mask[:, None, :]
        for conv in self.convs:
            h = nn.functional.gelu(conv(h * m))
            if conv.stride[0] > 1:
                m = nn.functional.max_pool1d(m, 2, 2, ceil_mode=True)[..., :h.shape[-1]]
                if m.shape[-1] < h.shape[-1]:
                    m = nn.functional.pad(m, (0, h.shape[-1] - m.shape[-1]))
        mean = (h * m).sum(-1) / m.sum(-1).clamp(min=1)
        mx = (h + (m - 1) * 1e4).max(-1).values
        return nn.functional.normalize(self.out(torch.cat([mean, mx], -1)), dim=-1)


class TextEncoder(nn.Module):
    def __init__(self, width: int = 512, dim: int = EMBED, in_dim: int = TEXT_DIM):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(in_dim, width), nn.GELU(), nn.Dropout(0.1), nn.Linear(width, width),
                                 nn.GELU(), nn.Linear(width, dim))

    def forward(self, pooled: torch.Tensor) -> torch.Tensor:
        return nn.functional.normalize(self.net(pooled), dim=-1)


def pad_motions(feats: list[np.ndarray], max_frames: int = MAX_FRAMES) -> tuple[torch.Tensor, torch.Tensor]:
    t = max(min(f.shape[0], max_frames) for f in feats)
    x = np.zeros((len(feats), t, FEATURE_DIM), np.float32)
    m = np.zeros((len(feats), t), np.float32)
    for i, f in enumerate(feats):
        k = min(f.shape[0], max_frames)
        x[i, :k] = f[:k]
        m[i, :k] = 1
    return torch.from_numpy(x), torch.from_numpy(m)


class Evaluator:
    """Both encoders; ``motion(list of (T, 425) normalised features)`` and ``text(list of (l, 384) tokens)``."""

    def __init__(self, motion: MotionEncoder | None = None, text: TextEncoder | None = None, meta: dict | None = None):
        self.m = motion or MotionEncoder()
        self.t = text or TextEncoder()
        self.meta = meta or {}

    @torch.no_grad()
    def motion(self, feats: list[np.ndarray], batch: int = 64) -> np.ndarray:
        self.m.eval()
        out = []
        for i in range(0, len(feats), batch):
            x, m = pad_motions([np.asarray(f, np.float32) for f in feats[i:i + batch]])
            out.append(self.m(x, m).numpy())
        return np.concatenate(out, 0) if out else np.zeros((0, EMBED), np.float32)

    @torch.no_grad()
    def text(self, tokens: list[np.ndarray]) -> np.ndarray:
        self.t.eval()
        pooled = np.stack([np.asarray(t, np.float32).mean(0) if len(t) else np.zeros(TEXT_DIM, np.float32)
                           for t in tokens])
        return self.t(torch.from_numpy(pooled)).numpy()

    def save(self, path: str | os.PathLike) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        torch.save({"format": "kirin-evaluator", "version": 1, "motion": self.m.state_dict(),
                    "text": self.t.state_dict(), "meta": self.meta}, path)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Evaluator":
        path = Path(path)
        if not path.is_file():
            raise KirinError(f"The evaluator {path} does not exist; train it with `kirin eval motion` "
                             f"(it trains one when missing).")
        from ..fileio import load_torch_data
        d = load_torch_data(path, "evaluator")                  # data only: a crafted file cannot run code
        if not isinstance(d, dict) or d.get("format") != "kirin-evaluator":
            raise KirinError(f"{path} is not a Kirin evaluator file.")
        ev = cls(meta=d.get("meta", {}))
        ev.m.load_state_dict(d["motion"])
        ev.t.load_state_dict(d["text"])
        return ev


def train_evaluator(motions: list[np.ndarray], captions: list[list[np.ndarray]], seconds: float = 150.0,
                    max_steps: int = 100000, batch: int = 128, lr: float = 1e-3, temperature: float = 0.07,
                    seed: int = 0, crop: int = MAX_FRAMES, say=print) -> Evaluator:
    """Contrastive training: each step draws ``batch`` clips and one random caption of each; symmetric InfoNCE.
    Stops after ``seconds`` of wall time or ``max_steps``."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    ev = Evaluator()
    params = list(ev.m.parameters()) + list(ev.t.parameters())
    opt = torch.optim.AdamW(params, lr=lr, weight_decay=1e-4)
    pooled = [np.stack([c.astype(np.float32).mean(0) for c in cs]) for cs in captions]
    n = len(motions)
    batch = min(batch, n)
    t0 = time.time()
    step = 0
    smooth = None
    ev.m.train()
    ev.t.train()
    while step < max_steps and time.time() - t0 < seconds:
        pick = rng.choice(n, batch, replace=False)
        crops = []
        for i in pick:
            f = motions[i]
            k = min(len(f), crop)
            s = int(rng.integers(0, len(f) - k + 1))
            crops.append(np.asarray(f[s:s + k], np.float32))
        x, m = pad_motions(crops, crop)
        txt = torch.from_numpy(np.stack([pooled[i][rng.integers(0, len(pooled[i]))] for i in pick]))
        zm, zt = ev.m(x, m), ev.t(txt)
        logits = zm @ zt.T / temperature
        lab = torch.arange(batch)
        loss = 0.5 * (nn.functional.cross_entropy(logits, lab) + nn.functional.cross_entropy(logits.T, lab))
        opt.zero_grad()
        loss.backward()
        opt.step()
        step += 1
        smooth = loss.item() if smooth is None else 0.95 * smooth + 0.05 * loss.item()
        if step % 50 == 0:
            say(f"evaluator step {step}: InfoNCE {smooth:.3f} ({time.time() - t0:.0f} s)")
    ev.meta = {"steps": step, "batch": batch, "temperature": temperature, "seconds": round(time.time() - t0, 1),
               "final_loss": smooth, "train_clips": n, "seed": seed}
    return ev
