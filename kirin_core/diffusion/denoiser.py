"""The denoiser (torch): an MDM-style transformer *decoder* conditioned on text tokens and a global image feature
(the paper's Sec. 3.2, DESIGN.md §6).

Inputs (all float32 so the one-step ONNX graph has plain float inputs):

=============  =============  ===================================================================================
x_t            (B, T, D)      noisy normalised motion features (D = 425)
t              (B,)           training step 0…N−1 (float or int; embedded sinusoidally, then an MLP)
z_text         (B, L, 384)    text token features (L ≤ 32)
text_mask      (B, L)         1 for a real token, 0 for padding; an all-zero row = no text (dropped or absent)
z_img          (B, 1280)      global image feature (zeros where there is none)
img_flag       (B,)           1 where an image is given, 0 where it is dropped or absent
frame_mask     (B, T)         1 for a real frame, 0 for padding (variable lengths in one batch)
phase          (B, T, 2)      the gait clock: (cos 2πφ_f, sin 2πφ_f) of each frame's stride phase (models with
                              ``phase``; :mod:`kirin_core.motion.gait_phase`)
phase_flag     (B, T)         1 on frames in a gait with a clock, 0 elsewhere or where it is dropped
flight         (B, T)         the flight clock: a bump (peak 1) at each jump's apex frame (models with ``flight``;
                              :mod:`kirin_core.motion.events`)
flight_flag    (B, T)         1 where the flight clock is given (all zeros in ``flight`` then mean "no jump"), 0 where
                              it is dropped
=============  =============  ===================================================================================

Fusion (the paper's): ``z_c = proj_text(z_text) + proj_img(z_img) + z_t`` broadcast over the text tokens is the
memory of the cross-attention in every block. Absent text: a single learned null token (so attention is defined);
absent image: a learned null image embedding instead of ``proj_img``. Output: x̂0 (B, T, D).

Gait clock (models with ``phase``): ``phase_mlp(harmonics of φ_f)`` gives each frame a scale γ_f and shift β_f of its
input token, ``h_f ← h_f ⊙ (1 + γ_f) + β_f`` (FiLM, Perez et al. 2018), zero where the frame has no clock. The MLP's
last layer starts at zero, so a model warm-started from one without the clock computes the same function at first.
(A single phase for the whole clip, tried first, told the network the paw's place for half a stride only and was
ignored.)

Flight clock (models with ``flight``): the same FiLM from ``flight_mlp([flight_f, flight_flag_f])``, last layer zero at
first, so where a jump reaches its apex is an input rather than a free time the regression averages away.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import nn

from ..motion.features import FEATURE_DIM

NEG = -1e9
PHASE_HARMONICS = 3


@dataclass
class DenoiserConfig:
    feature_dim: int = FEATURE_DIM
    d_model: int = 256
    layers: int = 4
    heads: int = 4
    ff: int = 512
    dropout: float = 0.1
    text_dim: int = 384
    image_dim: int = 1280
    max_frames: int = 256
    train_steps: int = 1000
    phase: bool = False          # the gait-phase input (phase, phase_flag)
    flight: bool = False         # the flight-clock input (flight, flight_flag)

    @classmethod
    def from_dict(cls, d: dict) -> "DenoiserConfig":
        known = set(cls.__dataclass_fields__)
        return cls(**{k: v for k, v in d.items() if k in known})

    def to_dict(self) -> dict:
        return asdict(self)


def sinusoid(pos: torch.Tensor, dim: int) -> torch.Tensor:
    """(...,) positions → (..., dim) sinusoidal embedding (sin on even, cos on odd channels' halves)."""
    half = dim // 2
    freq = torch.exp(torch.arange(half, dtype=torch.float32, device=pos.device) * (-math.log(10000.0) / half))
    ang = pos.to(torch.float32)[..., None] * freq
    return torch.cat([torch.sin(ang), torch.cos(ang)], dim=-1)


class Attention(nn.Module):
    """Multi-head attention with an additive key mask (written out so it exports to plain ONNX ops)."""

    def __init__(self, d: int, heads: int, dropout: float):
        super().__init__()
        self.h, self.dh = heads, d // heads
        self.q, self.k, self.v, self.o = (nn.Linear(d, d) for _ in range(4))
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, mem: torch.Tensor, key_bias: torch.Tensor) -> torch.Tensor:
        b, t, d = x.shape
        s = mem.shape[1]
        q = self.q(x).view(b, t, self.h, self.dh).transpose(1, 2)
        k = self.k(mem).view(b, s, self.h, self.dh).transpose(1, 2)
        v = self.v(mem).view(b, s, self.h, self.dh).transpose(1, 2)
        att = torch.matmul(q, k.transpose(-1, -2)) * (1.0 / math.sqrt(self.dh)) + key_bias[:, None, None, :]
        att = self.drop(torch.softmax(att, dim=-1))
        y = torch.matmul(att, v).transpose(1, 2).reshape(b, t, d)
        return self.o(y)


class DecoderBlock(nn.Module):
    """Pre-norm block: self-attention over frames, cross-attention to z_c, feed-forward."""

    def __init__(self, d: int, heads: int, ff: int, dropout: float):
        super().__init__()
        self.n1, self.n2, self.n3 = nn.LayerNorm(d), nn.LayerNorm(d), nn.LayerNorm(d)
        self.self_attn = Attention(d, heads, dropout)
        self.cross_attn = Attention(d, heads, dropout)
        self.ff = nn.Sequential(nn.Linear(d, ff), nn.GELU(), nn.Dropout(dropout), nn.Linear(ff, d))
        self.drop = nn.Dropout(dropout)

    def forward(self, x, frame_bias, mem, mem_bias):
        h = self.n1(x)
        x = x + self.drop(self.self_attn(h, h, frame_bias))
        x = x + self.drop(self.cross_attn(self.n2(x), mem, mem_bias))
        return x + self.drop(self.ff(self.n3(x)))


class Denoiser(nn.Module):
    def __init__(self, config: DenoiserConfig | None = None):
        super().__init__()
        c = self.config = config or DenoiserConfig()
        d = c.d_model
        self.input_proj = nn.Linear(c.feature_dim, d)
        self.register_buffer("frame_pe", sinusoid(torch.arange(c.max_frames), d), persistent=False)
        self.time_mlp = nn.Sequential(nn.Linear(d, d), nn.SiLU(), nn.Linear(d, d))
        self.proj_text = nn.Linear(c.text_dim, d)
        self.proj_img = nn.Linear(c.image_dim, d)
        self.null_text = nn.Parameter(torch.randn(1, 1, d) * 0.02)
        self.null_img = nn.Parameter(torch.randn(1, d) * 0.02)
        if c.phase:
            self.phase_mlp = nn.Sequential(nn.Linear(2 * PHASE_HARMONICS, d), nn.SiLU(), nn.Linear(d, 2 * d))
            nn.init.zeros_(self.phase_mlp[2].weight)
            nn.init.zeros_(self.phase_mlp[2].bias)
        if c.flight:
            self.flight_mlp = nn.Sequential(nn.Linear(2, d), nn.SiLU(), nn.Linear(d, 2 * d))
            nn.init.zeros_(self.flight_mlp[2].weight)
            nn.init.zeros_(self.flight_mlp[2].bias)
        self.blocks = nn.ModuleList(DecoderBlock(d, c.heads, c.ff, c.dropout) for _ in range(c.layers))
        self.out_norm = nn.LayerNorm(d)
        self.out = nn.Linear(d, c.feature_dim)

    def phase_embedding(self, phase: torch.Tensor, phase_flag: torch.Tensor) -> torch.Tensor:
        """(B, T, 2) (cos, sin) of the clock → (B, T, 2d) FiLM scale and shift: harmonics 1…PHASE_HARMONICS through
        an MLP, 0 where the flag is 0."""
        c, s = phase[..., :1], phase[..., 1:2]
        harm, ck, sk = [c, s], c, s
        for _ in range(PHASE_HARMONICS - 1):                  # angle addition: cos/sin of k·2πφ without atan2
            ck, sk = ck * c - sk * s, sk * c + ck * s
            harm += [ck, sk]
        return phase_flag.to(phase.dtype)[..., None] * self.phase_mlp(torch.cat(harm, dim=-1))

    def condition(self, t, z_text, text_mask, z_img, img_flag):
        """The cross-attention memory z_c (B, 1+L, d) and its additive key bias (B, 1+L)."""
        b = z_text.shape[0]
        z_t = self.time_mlp(sinusoid(t, self.config.d_model))                       # (B, d)
        flag = img_flag.to(z_img.dtype)[:, None]
        z_i = flag * self.proj_img(z_img) + (1.0 - flag) * self.null_img             # (B, d)
        has_text = torch.amax(text_mask, dim=1, keepdim=True)                       # (B, 1)
        tokens = torch.cat([self.null_text.expand(b, 1, -1), self.proj_text(z_text)], dim=1)
        mask = torch.cat([1.0 - has_text, text_mask], dim=1)                         # null token only without text
        mem = tokens + (z_i + z_t)[:, None, :]
        return mem, (1.0 - mask) * NEG

    def forward(self, x_t, t, z_text, text_mask, z_img, img_flag, frame_mask=None, phase=None, phase_flag=None,
                flight=None, flight_flag=None):
        b, n, _ = x_t.shape
        if frame_mask is None:
            frame_mask = torch.ones(b, n, dtype=x_t.dtype, device=x_t.device)
        mem, mem_bias = self.condition(t, z_text, text_mask, z_img, img_flag)
        h = self.input_proj(x_t) + self.frame_pe[:n][None]
        if self.config.phase and phase is not None and phase_flag is not None:
            gamma, beta = self.phase_embedding(phase, phase_flag).chunk(2, dim=-1)
            h = h * (1.0 + gamma) + beta
        if self.config.flight and flight is not None and flight_flag is not None:
            gamma, beta = self.flight_mlp(torch.stack([flight, flight_flag.to(flight.dtype)], dim=-1)).chunk(2, -1)
            h = h * (1.0 + gamma) + beta
        frame_bias = (1.0 - frame_mask) * NEG
        for blk in self.blocks:
            h = blk(h, frame_bias, mem, mem_bias)
        return self.out(self.out_norm(h))


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


__all__ = ["Denoiser", "DenoiserConfig", "count_parameters", "sinusoid"]
