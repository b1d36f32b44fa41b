"""The run-time sampler (numpy, no torch): guided sampling around a one-step denoiser — the ONNX session of
:mod:`kirin_core.diffusion.onnx_model` in Blender (DESIGN.md §6), the torch model in training checks.

:func:`sample_features` runs the guided reverse process: K variations are K conditional rows and K unconditional rows
in ONE denoiser call per step; the noise comes from ``numpy.random.default_rng(seed)`` through
:func:`kirin_core.diffusion.gaussian.sample_loop`, so the torch sampler (same loop, a torch step function) gives the
same motion for the same seed. A denoiser with the gait clock (:mod:`kirin_core.motion.gait_phase`) gets a clock
drawn from the seed's own stream and advanced at the stride frequency of the speed it is generating, re-derived after
each step. A denoiser with the flight clock (:mod:`kirin_core.motion.events`) gets jump apexes drawn from its
text-conditioned prior, and the variations that drew a jump are guided towards their clock (:data:`FLIGHT_GUIDANCE`,
one more row each in the same call). A denoiser with sampling priors has each variation's net turn
(:mod:`kirin_core.motion.turns`) and whether it stays in place (:mod:`kirin_core.motion.stays`) drawn from them and
every step's x̂0 held to what was drawn. The features it returns are decoded by :mod:`kirin_core.motion.generated`.
Why each setting has its value: ``models/MODEL_CARD.md``, "Sampler and decoding settings: why".
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import KirinError
from ..motion.events import FlightPrior, flight_signal
from ..motion.features import FEATURE_DIM, SLICES, FeatureStats
from ..motion.gait_phase import StrideModel, draw_stride_rate, front_leg_length, phase_features, predicted_clock
from ..motion.generated import FPS
from ..motion.stays import StayPrior, stay_projection
from ..motion.turns import TurnPrior, turn_projection
from ..request import MAX_SECONDS, check_candidates, check_flight_guidance, check_guidance, check_variations
from .conditions import IMAGE_DIM, TEXT_DIM
from .gaussian import DEFAULT_SAMPLE_STEPS, guide, make_schedule, sample_loop

StepFn = Callable[[dict], np.ndarray]
PHASE_STREAM = 0x9A5E
FLIGHT_STREAM = 0xF1E7
TURN_STREAM = 0x7043
STAY_STREAM = 0x57A7
RATE_STREAM = 0x5721
# The text-conditioned priors a denoiser's json may carry for the sampler (key → kind), each optional.
SAMPLING_PRIORS = {"turn_prior": TurnPrior, "stay_prior": StayPrior}
# Guidance towards a drawn jump: x̂0 += w·(G(c, clock) − G(c, no clock)) for the variations whose clock has a jump
# (the network under-uses the clock after a run-up), only at the noisier steps t ≥ FLIGHT_GUIDANCE_FROM·T, where the
# motion's shape is decided, so the height stays the network's. Variations without a jump are not guided (their extra
# rows are not even computed).
FLIGHT_GUIDANCE = 4.0
FLIGHT_GUIDANCE_FROM = 0.4


@dataclass
class Conditions:
    """One condition for all variations: text tokens (1, L, 384) + mask (1, L) or None; image (1280,) or None;
    ``back``: the kind of back of the animal the prompt names ('flexible', 'stiff', '' unknown), which sets how far
    its trunk flexes in a stride (:mod:`kirin_core.motion.body_rhythm`)."""

    z_text: np.ndarray | None = None
    text_mask: np.ndarray | None = None
    z_img: np.ndarray | None = None
    back: str = ""

    @property
    def mode(self) -> str:
        has_t = self.z_text is not None and self.text_mask is not None and float(np.max(self.text_mask)) > 0
        has_i = self.z_img is not None
        return {(True, True): "text+image", (True, False): "text", (False, True): "image"}.get((has_t, has_i), "none")


def guided_batch(cond: Conditions, k: int) -> dict:
    """The constant part of the feed: rows 0…K−1 conditional, K…2K−1 unconditional."""
    if cond.mode == "none":
        raise KirinError("Generation needs a prompt or an image (both are empty).")
    if cond.z_text is not None and cond.text_mask is not None and float(np.max(cond.text_mask)) > 0:
        zt = np.asarray(cond.z_text, np.float32).reshape(1, -1, TEXT_DIM)
        tm = np.asarray(cond.text_mask, np.float32).reshape(1, -1)
    else:
        zt, tm = np.zeros((1, 1, TEXT_DIM), np.float32), np.zeros((1, 1), np.float32)
    l = zt.shape[1]
    z_text = np.concatenate([np.repeat(zt, k, 0), np.zeros((k, l, TEXT_DIM), np.float32)], 0)
    text_mask = np.concatenate([np.repeat(tm, k, 0), np.zeros((k, l), np.float32)], 0)
    z_img = np.zeros((2 * k, IMAGE_DIM), np.float32)
    flag = np.zeros(2 * k, np.float32)
    if cond.z_img is not None:
        z_img[:k] = np.asarray(cond.z_img, np.float32).reshape(1, IMAGE_DIM)
        flag[:k] = 1.0
    return {"z_text": z_text, "text_mask": text_mask, "z_img": z_img, "img_flag": flag}


def clock_feed(phases: np.ndarray, flags: np.ndarray) -> dict:
    """The gait-clock inputs for K variations' (K, T) phases (cycles) and flags, the same in a variation's
    conditional and unconditional row: the clock is a latent of the motion like the noise, not a condition to
    guide toward."""
    ph = phase_features(phases).astype(np.float32)
    fl = np.asarray(flags, np.float32)
    return {"phase": np.concatenate([ph, ph], 0), "phase_flag": np.concatenate([fl, fl], 0)}


def draw_phases(seed: int, k: int) -> np.ndarray:
    """The clock phases at frame 0 (cycles) of K variations: uniform, from their own stream of the seed (the noise
    stream of :func:`sample_features` stays the one a model without the clock draws)."""
    return np.random.default_rng([int(seed), PHASE_STREAM]).random(int(k))


def draw_stride_rates(seed: int, k: int) -> np.ndarray:
    """Each of K variations' stride rate (× the data's stride frequency at its speed), drawn as the synthesiser
    draws an individual's (:func:`kirin_core.motion.gait_phase.draw_stride_rate`) on its own stream of the seed:
    without it every seed of a prompt strode at one frequency (realism: CV 0.005–0.02 across seeds; real
    individuals of one species differ, Heglund & Taylor 1988)."""
    rng = np.random.default_rng([int(seed), RATE_STREAM])
    return np.array([draw_stride_rate(rng) for _ in range(int(k))])


def pooled_text(cond: Conditions) -> np.ndarray | None:
    """The mean of the prompt's real token features (the flight prior's input), None without text."""
    if cond.z_text is None or cond.text_mask is None or float(np.max(cond.text_mask)) <= 0:
        return None
    zt = np.asarray(cond.z_text, np.float64).reshape(-1, TEXT_DIM)
    m = np.asarray(cond.text_mask, np.float64).reshape(-1)
    return (zt * m[:, None]).sum(0) / m.sum()


def flight_feed(prior: FlightPrior, cond: Conditions, frames: int, seed: int, k: int) -> dict:
    """The flight-clock inputs of K variations: each one's jump apexes drawn from the text-conditioned prior on its
    own stream of the seed, the same in its conditional and unconditional row (a latent, like the gait clock; the
    flight guidance of :func:`sample_features` adds rows without it)."""
    rng = np.random.default_rng([int(seed), FLIGHT_STREAM])
    pooled = pooled_text(cond)
    sig = np.stack([flight_signal(prior.draw(pooled, frames, rng), frames) for _ in range(int(k))])
    flag = np.ones_like(sig)
    return {"flight": np.concatenate([sig, sig], 0), "flight_flag": np.concatenate([flag, flag], 0)}


def prior_projection(step, cond: Conditions, seed: int, k: int,
                     free: np.ndarray | None = None) -> Callable[[np.ndarray], np.ndarray] | None:
    """The projection the denoiser's sampling priors draw for K variations, each on its own stream of the seed: the
    turn's angle (``step.turn_prior``, :mod:`kirin_core.motion.turns`), then whether it stays where it is
    (``step.stay_prior``, :mod:`kirin_core.motion.stays`); None without either. ``free`` ((K, T) bool, None: all)
    limits both to the frames whose root is the sample's own."""
    pooled = pooled_text(cond)
    parts = []
    turn_prior, stay_prior = getattr(step, "turn_prior", None), getattr(step, "stay_prior", None)
    if turn_prior is not None:
        rng = np.random.default_rng([int(seed), TURN_STREAM])
        parts.append(turn_projection(np.array([turn_prior.draw(pooled, rng) for _ in range(k)]), FPS, free))
    if stay_prior is not None:
        rng = np.random.default_rng([int(seed), STAY_STREAM])
        parts.append(stay_projection(np.array([stay_prior.draw(pooled, rng) for _ in range(k)]), FPS, free))
    if not parts:
        return None

    def project(feats: np.ndarray) -> np.ndarray:
        for part in parts:
            feats = part(feats)
        return feats
    return project


class _Clock:
    """The sampling-time gait clock of K variations, re-derived after every step from the speed and leg length of
    the current x̂0 (:func:`kirin_core.motion.gait_phase.predicted_clock`); no clock before the first step."""

    def __init__(self, model: StrideModel, stats: FeatureStats, phase0: np.ndarray, frames: int,
                 rates: np.ndarray | None = None):
        self.model, self.stats, self.phase0 = model, stats, phase0
        self.rates = np.ones(len(phase0)) if rates is None else np.asarray(rates, np.float64)
        self.phases = np.zeros((len(phase0), frames))
        self.flags = np.zeros((len(phase0), frames))

    def feed(self) -> dict:
        return clock_feed(self.phases, self.flags)

    def update(self, x0_normalised: np.ndarray) -> None:
        f = self.stats.denormalise(x0_normalised)
        speed = -f[:, :, SLICES["root_velocity"].start + 1]
        pos = f[:, :, SLICES["joint_positions"]]
        for i in range(len(f)):
            leg = front_leg_length(pos[i].reshape(len(pos[i]), -1, 3))
            self.phases[i], self.flags[i] = predicted_clock(speed[i], leg, float(self.phase0[i]), self.model, FPS,
                                                            rate=float(self.rates[i]))


def _per_row(a, n_var: int, n_cand: int) -> np.ndarray:
    """A per-variation (K, …) array repeated for each variation's candidates; anything else as it is."""
    a = np.asarray(a, np.float64)
    return np.repeat(a, n_cand, 0) if n_cand > 1 and a.ndim == 3 and a.shape[0] == n_var else a


def sample_features(step: StepFn, stats: FeatureStats, cond: Conditions, frames: int, seed: int = 0,
                    guidance: float = 1.5, variations: int = 1, steps: int = DEFAULT_SAMPLE_STEPS,
                    train_steps: int = 1000, method: str = "ddpm", schedule: str = "cosine",
                    progress: Callable[[int, int], None] | None = None,
                    flight_guidance: float = FLIGHT_GUIDANCE, known: np.ndarray | None = None,
                    known_mask: np.ndarray | None = None,
                    project: Callable[[np.ndarray], np.ndarray] | None = None,
                    guidance_rescale: float = 0.0, free_priors: bool = False,
                    rate_seed: int | None = None, candidates: int = 1) -> np.ndarray:
    """(K, T, D) denormalised float64 features. ``step(feed) → x̂0`` is the ONNX session or the torch model. Rows of
    each call: K conditional, K unconditional, then (flight clock, ``flight_guidance`` > 0, the noisier steps
    t ≥ FLIGHT_GUIDANCE_FROM·T) one conditional row without the clock for each variation that drew a jump.

    Inpainting (MDM's editing, for :mod:`kirin_core.diffusion.direct`): with ``known`` ((T, D) or (K, T, D)
    denormalised features) and ``known_mask`` (broadcastable to (K, T, D), weights in [0, 1]), every step's guided x̂0
    is ``m·known + (1 − m)·x̂0`` — the known frames or feature blocks (a take's frames, a path's root velocities)
    are held and the network fills the rest consistently with them; a mask easing from 1 to 0 joins them smoothly.
    ``project`` maps (K, T, D) denormalised features onto a constraint set (a mark's position or heading) and is
    applied to every step's x̂0 after the hold, and to the result. Without either, the denoiser's sampling priors
    (a turn's angle, staying in place) give the projection (:func:`prior_projection`); with ``known`` and
    ``free_priors`` (a sequence window after the first) they give it over the frames whose root yaw is not held
    (mask < 0.5), so a window's own prompt turns as much as its words say. ``rate_seed`` (default ``seed``) draws
    the variations' stride rates (:func:`draw_stride_rates`): a sequence's windows pass their first window's seed so
    that each animal keeps its rate across the joins. ``candidates`` N > 1 draws each variation N times (rows
    k·N … k·N + N − 1 of the (K·N, T, D) result, each with its own noise, clock phase and priors, all with
    variation k's stride rate and held features) for :mod:`kirin_core.diffusion.rerank` to choose from; N = 1 is
    the plain sampler, row for row."""
    check_guidance(guidance)                  # the request's rules (kirin_core.request), for direct callers too
    if not 0.0 <= float(guidance_rescale) <= 1.0:
        raise KirinError(f"The guidance rescale must be from 0 to 1; got {guidance_rescale}.")
    check_flight_guidance(flight_guidance)
    n_var = check_variations(variations)
    n_cand = check_candidates(candidates)
    k = n_var * n_cand                        # rows: each variation's candidates side by side
    frames = int(frames)
    base = guided_batch(cond, k)
    sched = make_schedule(train_steps, steps, kind=schedule)
    clock = None
    if getattr(step, "takes_phase", False):
        if getattr(step, "gait_clock", None) is None:
            raise KirinError("The denoiser takes a gait clock but comes without the stride model that drives it.")
        clock = _Clock(step.gait_clock, stats, draw_phases(seed, k), frames,
                       np.repeat(draw_stride_rates(seed if rate_seed is None else rate_seed, n_var), n_cand))
    flight, jumpers = None, np.zeros(0, np.int64)
    if getattr(step, "takes_flight", False):
        if getattr(step, "flight_prior", None) is None:
            raise KirinError("The denoiser takes a flight clock but comes without the prior that draws it.")
        flight = flight_feed(step.flight_prior, cond, frames, seed, k)
        if flight_guidance > 0:
            jumpers = np.flatnonzero(flight["flight"][:k].max(axis=1) > 0)
    if flight is not None:                # the jumpers' extra rows: their conditional rows without the flight clock
        flight = {n: np.concatenate([v, np.zeros_like(v[jumpers])], 0) for n, v in flight.items()}
    if project is None and known is None:              # a path, marks or held frames set the root themselves
        project = prior_projection(step, cond, seed, k)
    held = None
    if known is not None:
        if known_mask is None:
            raise KirinError("Inpainting needs a mask saying which features are known.")
        known_n = stats.normalise(np.broadcast_to(_per_row(known, n_var, n_cand), (k, frames, FEATURE_DIM)))
        m = np.broadcast_to(np.clip(_per_row(known_mask, n_var, n_cand), 0.0, 1.0), (k, frames, FEATURE_DIM))
        if not (np.all(np.isfinite(known_n[m > 0])) and np.all(np.isfinite(m))):
            raise KirinError("The known features for inpainting contain NaN or infinite values.")
        held = (np.where(m > 0, known_n, 0.0), m)
        if project is None and free_priors:
            project = prior_projection(step, cond, seed, k, free=m[..., SLICES["root_yaw_velocity"].start] < 0.5)
    both = np.arange(2 * k)
    guided_rows = np.r_[both, jumpers]
    fixed = {}                                        # the constant part of the feed, with and without the extra rows
    for guided, rows in ((False, both), (True, guided_rows)):
        fixed[guided] = {n: v[rows] for n, v in base.items()}
        fixed[guided]["frame_mask"] = np.ones((rows.size, frames), np.float32)
        if flight is not None:
            fixed[guided].update({n: v[:rows.size] for n, v in flight.items()})

    def denoise(x: np.ndarray, t: np.ndarray) -> np.ndarray:
        guided = jumpers.size > 0 and float(t[0]) >= FLIGHT_GUIDANCE_FROM * train_steps
        rows = guided_rows if guided else both
        feed = dict(fixed[guided], x_t=np.concatenate([x, x], 0)[rows],
                    t=np.concatenate([t, t]).astype(np.float32)[rows])
        if clock is not None:
            feed.update({n: v[rows] for n, v in clock.feed().items()})
        out = np.asarray(step(feed), np.float64)
        x0 = guide(out[:k], out[k:2 * k], guidance, guidance_rescale)
        if guided:
            x0[jumpers] += flight_guidance * (out[jumpers] - out[2 * k:])
        if held is not None:
            x0 = held[1] * held[0] + (1.0 - held[1]) * x0
        if project is not None:
            x0 = stats.normalise(project(stats.denormalise(x0)))
        if clock is not None:
            clock.update(x0)
        return x0

    x = sample_loop(denoise, (k, frames, FEATURE_DIM), sched, np.random.default_rng(seed), method=method,
                    progress=progress)
    if held is not None:                     # the last step's posterior mean, held exactly where fully known
        x = np.where(held[1] >= 1.0, held[0], x)
    return stats.denormalise(x) if project is None else project(stats.denormalise(x))


__all__ = ["Conditions", "FLIGHT_GUIDANCE", "FLIGHT_GUIDANCE_FROM", "FLIGHT_STREAM", "MAX_SECONDS", "PHASE_STREAM",
           "RATE_STREAM", "SAMPLING_PRIORS", "STAY_STREAM", "TURN_STREAM", "StepFn", "clock_feed", "draw_phases",
           "draw_stride_rates", "flight_feed", "guided_batch", "pooled_text", "prior_projection", "sample_features"]
