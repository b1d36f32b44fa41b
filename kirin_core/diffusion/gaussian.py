"""Gaussian diffusion maths in numpy (DESIGN.md §6): the one implementation of the noise schedule, forward noising,
the DDPM posterior, DDIM, step respacing, classifier-free guidance and the sampling loop.

Both samplers use it: the torch sampler (training-time checks, :mod:`kirin_core.diffusion.train`) and the run-time
onnxruntime sampler (:mod:`kirin_core.diffusion.sampler`) pass a *denoiser callable* ``fn(x_t, t) → x̂0`` to
:func:`sample_loop`, which draws every random number from one ``numpy.random.Generator``; so the same seed gives the
same motion on either path (up to the denoiser's float error). No torch here: this module runs inside Blender.

Conventions (MDM's): the network predicts x0; ``t`` runs over the *training* steps 0…N−1 (N = 1000 by default) and
a respaced schedule keeps an evenly spread subset of them (``timestep_map`` gives the training step a respaced step
stands for, which is what the network is fed). Guidance is the paper's ``G(c) + g·(G(c) − G(∅))`` (g = 0 is the
plain conditional model).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import KirinError

DEFAULT_TRAIN_STEPS = 1000
DEFAULT_SAMPLE_STEPS = 50


def cosine_alphas_cumprod(num_steps: int, s: float = 0.008, max_beta: float = 0.999) -> np.ndarray:
    """ᾱ_t of the cosine schedule (Nichol & Dhariwal 2021), t = 0…N−1, with β_t clipped at ``max_beta``."""
    def f(u):
        return math.cos((u + s) / (1 + s) * math.pi / 2) ** 2
    betas = np.array([min(1 - f((i + 1) / num_steps) / f(i / num_steps), max_beta) for i in range(num_steps)])
    return np.cumprod(1.0 - betas)


def linear_alphas_cumprod(num_steps: int) -> np.ndarray:
    scale = 1000.0 / num_steps
    return np.cumprod(1.0 - np.linspace(scale * 1e-4, scale * 0.02, num_steps))


def space_timesteps(num_steps: int, count: int) -> np.ndarray:
    """``count`` training steps spread evenly over 0…N−1, always including 0 and N−1 (sorted)."""
    if not 1 <= count <= num_steps:
        raise KirinError(f"The number of sampling steps must be between 1 and {num_steps}; got {count}.")
    if count == 1:
        return np.array([num_steps - 1])
    return np.unique(np.round(np.linspace(0, num_steps - 1, count)).astype(np.int64))


@dataclass
class Schedule:
    """A (possibly respaced) diffusion schedule. All arrays are float64, indexed by the respaced step 0…K−1."""

    alphas_cumprod: np.ndarray
    timestep_map: np.ndarray      # respaced step → training step (what the network is given)
    train_steps: int

    def __post_init__(self) -> None:
        a = np.asarray(self.alphas_cumprod, dtype=np.float64)
        self.alphas_cumprod = a
        self.timestep_map = np.asarray(self.timestep_map, dtype=np.int64)
        prev = np.concatenate([[1.0], a[:-1]])
        self.alphas_cumprod_prev = prev
        self.betas = 1.0 - a / prev
        self.sqrt_ac = np.sqrt(a)
        self.sqrt_1m_ac = np.sqrt(1.0 - a)
        var = self.betas * (1.0 - prev) / (1.0 - a)
        self.posterior_variance = var
        # log of the variance clipped (the first posterior variance is 0)
        self.posterior_log_variance = np.log(np.append(var[1], var[1:])) if len(a) > 1 else np.log(self.betas)
        self.coef_x0 = self.betas * np.sqrt(prev) / (1.0 - a)
        self.coef_xt = (1.0 - prev) * np.sqrt(1.0 - self.betas) / (1.0 - a)

    @property
    def num_steps(self) -> int:
        return int(self.alphas_cumprod.shape[0])

    # ---- forward process ----
    def q_sample(self, x0: np.ndarray, t: np.ndarray, noise: np.ndarray) -> np.ndarray:
        """x_t = √ᾱ_t x0 + √(1−ᾱ_t) ε for per-row steps t (shape (B,))."""
        t = np.asarray(t)
        shape = (-1,) + (1,) * (np.ndim(x0) - 1)
        return self.sqrt_ac[t].reshape(shape) * x0 + self.sqrt_1m_ac[t].reshape(shape) * noise

    # ---- reverse steps ----
    def posterior(self, x0: np.ndarray, xt: np.ndarray, t: int) -> tuple[np.ndarray, float]:
        """Mean and log-variance of q(x_{t−1} | x_t, x0)."""
        return self.coef_x0[t] * x0 + self.coef_xt[t] * xt, float(self.posterior_log_variance[t])

    def ddpm_step(self, x0: np.ndarray, xt: np.ndarray, t: int, noise: np.ndarray) -> np.ndarray:
        mean, logvar = self.posterior(x0, xt, t)
        return mean if t == 0 else mean + math.exp(0.5 * logvar) * noise

    def ddim_step(self, x0: np.ndarray, xt: np.ndarray, t: int, noise: np.ndarray | None,
                  eta: float = 0.0) -> np.ndarray:
        a, a_prev = self.alphas_cumprod[t], self.alphas_cumprod_prev[t]
        eps = (xt - math.sqrt(a) * x0) / math.sqrt(1.0 - a)
        sigma = eta * math.sqrt((1 - a_prev) / (1 - a) * (1 - a / a_prev))
        out = math.sqrt(a_prev) * x0 + math.sqrt(max(1 - a_prev - sigma ** 2, 0.0)) * eps
        return out + sigma * noise if (t > 0 and sigma > 0) else out


def make_schedule(train_steps: int = DEFAULT_TRAIN_STEPS, sample_steps: int | None = None,
                  kind: str = "cosine") -> Schedule:
    """The training schedule (``sample_steps=None``) or its respacing to ``sample_steps`` steps."""
    if kind == "cosine":
        ac = cosine_alphas_cumprod(train_steps)
    elif kind == "linear":
        ac = linear_alphas_cumprod(train_steps)
    else:
        raise KirinError(f"Unknown noise schedule {kind!r}; use 'cosine' or 'linear'.")
    if sample_steps is None or sample_steps == train_steps:
        return Schedule(ac, np.arange(train_steps), train_steps)
    keep = space_timesteps(train_steps, sample_steps)
    return Schedule(ac[keep], keep, train_steps)


def guide(x0_cond: np.ndarray, x0_uncond: np.ndarray, g: float, rescale: float = 0.0) -> np.ndarray:
    """Classifier-free guidance ``G(c) + g·(G(c) − G(∅))``; with ``rescale`` φ > 0 the guided prediction is pulled back
    towards the spread of the conditional one, ``φ·x·σ(G(c))/σ(x) + (1 − φ)·x`` (σ over each row's frames and
    features; Lin et al. 2024, "Common diffusion noise schedules and sample steps are flawed", §3.4): guidance then
    sharpens what the prompt asks without multiplying it (the turns of the shipped model: 3.55× the asked heading
    change at φ 0, 2.0× at 0.7; MODEL_CARD)."""
    x = x0_cond + g * (x0_cond - x0_uncond)
    if rescale > 0:
        axes = tuple(range(1, x.ndim))
        ratio = x0_cond.std(axis=axes, keepdims=True) / np.maximum(x.std(axis=axes, keepdims=True), 1e-8)
        x = rescale * x * ratio + (1.0 - rescale) * x
    return x


Denoise = Callable[[np.ndarray, np.ndarray], np.ndarray]


def sample_loop(denoise: Denoise, shape: tuple[int, ...], schedule: Schedule, rng: np.random.Generator,
                method: str = "ddpm", eta: float = 0.0, progress: Callable[[int, int], None] | None = None,
                clip_x0: float | None = None) -> np.ndarray:
    """Run the reverse process from x_T ~ N(0, I). ``denoise(x_t, t_train)`` gets float32 x_t and an int64 (B,)
    training-step array and returns x̂0 (already guided). Random numbers: x_T first, then one (B, …) normal draw per
    step where the step adds noise (DDPM, DDIM with ``eta`` > 0); deterministic DDIM draws none after x_T, which is
    the same result — nothing after x_T would read them — and a twentieth of a generation's time not spent (the
    draws of 8 rows × 80 frames, 50 times). Returns float64 x̂0 of the last step."""
    if method not in ("ddpm", "ddim"):
        raise KirinError(f"Unknown sampling method {method!r}; use 'ddpm' or 'ddim'.")
    x = rng.standard_normal(shape)
    x0 = x
    k = schedule.num_steps
    for i, t in enumerate(range(k - 1, -1, -1)):
        tt = np.full((shape[0],), schedule.timestep_map[t], dtype=np.int64)
        x0 = np.asarray(denoise(x.astype(np.float32), tt), dtype=np.float64)
        if clip_x0 is not None:
            x0 = np.clip(x0, -clip_x0, clip_x0)
        noise = rng.standard_normal(shape) if (method == "ddpm" or eta > 0) else None
        x = schedule.ddpm_step(x0, x, t, noise) if method == "ddpm" else schedule.ddim_step(x0, x, t, noise, eta)
        if progress is not None:
            progress(i + 1, k)
    return x


__all__ = ["DEFAULT_SAMPLE_STEPS", "DEFAULT_TRAIN_STEPS", "Schedule", "cosine_alphas_cumprod", "guide",
           "make_schedule", "sample_loop", "space_timesteps"]
