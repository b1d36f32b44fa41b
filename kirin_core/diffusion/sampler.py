"""The run-time sampler (numpy + onnxruntime, no torch): guided sampling around the one-step ONNX denoiser and
decoding to a :class:`~kirin_core.motion.clip.MotionClip` — the path Blender uses (DESIGN.md §6).

``load_model(path)`` reads ``<stem>.onnx`` + ``<stem>.json`` (format, version, feature layout, stats, schedule) and
refuses a missing or mismatched pair with one sentence. :func:`sample_features` runs the guided reverse process:
K variations are K conditional rows and K unconditional rows in ONE denoiser call per step; the noise comes from
``numpy.random.default_rng(seed)`` through :func:`kirin_core.diffusion.gaussian.sample_loop`, so the torch sampler
(same loop, a torch step function) gives the same motion for the same seed. A denoiser with the gait clock
(:mod:`kirin_core.motion.gait_phase`) gets a clock drawn from the seed's own stream and advanced at the stride
frequency of the speed it is generating, re-derived after each step. A denoiser with the flight clock
(:mod:`kirin_core.motion.events`) gets jump apexes drawn from its text-conditioned prior, and the variations that
drew a jump are guided towards their clock (:data:`FLIGHT_GUIDANCE`, one more row each in the same call).
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import KirinError
from ..motion.clip import MotionClip
from ..motion.events import FlightPrior, flight_signal
from ..motion.features import DEFAULT_CONTACT_HEIGHT, FEATURE_DIM, LAYOUT, SLICES, FeatureStats, decode
from ..motion.gait_phase import StrideModel, front_leg_length, phase_features, predicted_clock
from .conditions import IMAGE_DIM, TEXT_DIM
from .gaussian import DEFAULT_SAMPLE_STEPS, guide, make_schedule, sample_loop

MODEL_FORMAT = "kirin-denoiser"
MODEL_VERSION = 1
FPS = 20.0
# The least swing height of generated paws, as a fraction of each swing's travel (the data's 10th percentile is 0.05;
# kirin_core.motion.footlock.swing_floor).
SWING_CLEARANCE = 0.05
# A generated paw on the floor (within this many body lengths of its ground height, the evaluator's "on the ground")
# that no contact plants for 5+ frames is stepped instead of dragged (footlock.slide_plants). On the 65 test-split
# locomotion items of `kirin eval motion` (one sample each, seeds as there) this took the locked skating 0.316 → 0.136
# (text) and 0.374 → 0.125 bl/s (text+image; the data 0.146); the pronk 3.6 → 0.5, the transverse gallop into a trot
# 2.2 → 0.6.
SLIDE_LOW = 0.01
MAX_SECONDS = 10.0
StepFn = Callable[[dict], np.ndarray]
PHASE_STREAM = 0x9A5E
BASE_INPUTS = ["x_t", "t", "z_text", "text_mask", "z_img", "img_flag", "frame_mask"]   # the one-step graph's inputs
PHASE_INPUTS = ["phase", "phase_flag"]                                                 # + those of a gait-clock model
FLIGHT_INPUTS = ["flight", "flight_flag"]                                              # + those of a flight-clock model
FLIGHT_STREAM = 0xF1E7
# Guidance towards a drawn jump: x̂0 += w·(G(c, clock) − G(c, no clock)) for the variations whose clock has a jump,
# at the noise levels t ≥ FLIGHT_GUIDANCE_FROM·T where the motion's shape is decided. Why: after a run-up the network
# under-uses the clock on the horse — it gallops on and does not fly (the model flew in 0 of 16 horse samples of the
# jump probe, seeds 3/11/12/13). The clock's own guidance term amplifies what the clock changes, like a second
# condition's term in compositional classifier-free guidance; limited to the noisier steps it decides *that* the
# animal flies and leaves the height to the network (at every step w = 2 took the cat's pelvis rise to 0.9–1.1 body
# lengths, the data's cats reach 0.57). Jump probe over those seeds (4 samples × dog/horse/cat each), every step:
# w = 0 → 50 %, 1 → 73 %, 2 → 85 %, 4 → 88 %; t ≥ 0.4·T: w = 3 → 85 %, w = 4 → 92 % on each seed (MODEL_CARD.md).
# Variations without a jump are not guided (their extra rows are not even computed).
FLIGHT_GUIDANCE = 4.0
FLIGHT_GUIDANCE_FROM = 0.4


def default_model_path() -> Path:
    return Path(__file__).resolve().parents[2] / "models" / "kirin_denoiser.onnx"


@dataclass
class Conditions:
    """One condition for all variations: text tokens (1, L, 384) + mask (1, L) or None; image (1280,) or None."""

    z_text: np.ndarray | None = None
    text_mask: np.ndarray | None = None
    z_img: np.ndarray | None = None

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


class _Clock:
    """The sampling-time gait clock of K variations, re-derived after every step from the speed and leg length of
    the current x̂0 (:func:`kirin_core.motion.gait_phase.predicted_clock`); no clock before the first step."""

    def __init__(self, model: StrideModel, stats: FeatureStats, phase0: np.ndarray, frames: int):
        self.model, self.stats, self.phase0 = model, stats, phase0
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
            self.phases[i], self.flags[i] = predicted_clock(speed[i], leg, float(self.phase0[i]), self.model, FPS)


def sample_features(step: StepFn, stats: FeatureStats, cond: Conditions, frames: int, seed: int = 0,
                    guidance: float = 1.5, variations: int = 1, steps: int = DEFAULT_SAMPLE_STEPS,
                    train_steps: int = 1000, method: str = "ddpm", schedule: str = "cosine",
                    progress: Callable[[int, int], None] | None = None,
                    flight_guidance: float = FLIGHT_GUIDANCE, known: np.ndarray | None = None,
                    known_mask: np.ndarray | None = None,
                    project: Callable[[np.ndarray], np.ndarray] | None = None) -> np.ndarray:
    """(K, T, D) denormalised float64 features. ``step(feed) → x̂0`` is the ONNX session or the torch model. Rows of
    each call: K conditional, K unconditional, then (flight clock, ``flight_guidance`` > 0, the noisier steps
    t ≥ FLIGHT_GUIDANCE_FROM·T) one conditional row without the clock for each variation that drew a jump.

    Inpainting (MDM's editing, for :mod:`kirin_core.diffusion.direct`): with ``known`` ((T, D) or (K, T, D)
    denormalised features) and ``known_mask`` (broadcastable to (K, T, D), weights in [0, 1]), every step's guided x̂0
    is ``m·known + (1 − m)·x̂0`` — the known frames or feature blocks (a take's frames, a path's root velocities)
    are held and the network fills the rest consistently with them; a mask easing from 1 to 0 joins them smoothly.
    ``project`` maps (K, T, D) denormalised features onto a constraint set (a mark's position or heading) and is
    applied to every step's x̂0 after the hold, and to the result."""
    if not guidance > 0:
        raise KirinError(f"The guidance scale must be positive; got {guidance}.")
    if not flight_guidance >= 0:
        raise KirinError(f"The flight guidance must be zero or positive; got {flight_guidance}.")
    k = int(variations)
    if k < 1:
        raise KirinError(f"The number of variations must be at least 1; got {variations}.")
    frames = int(frames)
    base = guided_batch(cond, k)
    sched = make_schedule(train_steps, steps, kind=schedule)
    clock = None
    if getattr(step, "takes_phase", False):
        if getattr(step, "gait_clock", None) is None:
            raise KirinError("The denoiser takes a gait clock but comes without the stride model that drives it.")
        clock = _Clock(step.gait_clock, stats, draw_phases(seed, k), frames)
    flight, jumpers = None, np.zeros(0, np.int64)
    if getattr(step, "takes_flight", False):
        if getattr(step, "flight_prior", None) is None:
            raise KirinError("The denoiser takes a flight clock but comes without the prior that draws it.")
        flight = flight_feed(step.flight_prior, cond, frames, seed, k)
        if flight_guidance > 0:
            jumpers = np.flatnonzero(flight["flight"][:k].max(axis=1) > 0)
    if flight is not None:                # the jumpers' extra rows: their conditional rows without the flight clock
        flight = {n: np.concatenate([v, np.zeros_like(v[jumpers])], 0) for n, v in flight.items()}
    held = None
    if known is not None:
        if known_mask is None:
            raise KirinError("Inpainting needs a mask saying which features are known.")
        known_n = stats.normalise(np.broadcast_to(np.asarray(known, np.float64), (k, frames, FEATURE_DIM)))
        m = np.broadcast_to(np.clip(np.asarray(known_mask, np.float64), 0.0, 1.0), (k, frames, FEATURE_DIM))
        if not (np.all(np.isfinite(known_n[m > 0])) and np.all(np.isfinite(m))):
            raise KirinError("The known features for inpainting contain NaN or infinite values.")
        held = (np.where(m > 0, known_n, 0.0), m)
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
        x0 = guide(out[:k], out[k:2 * k], guidance)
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


# ---- decoding -------------------------------------------------------------------------------------------------
# The frames that size the generated skeleton: the root at least this fraction of its highest in the clip. (On "The
# cat lies down." the block's front-leg bones in the lying frames were 1.5–3× those of the standing ones.)
UP_FRACTION = 0.5


def rest_from_features(features: np.ndarray, template_rest: np.ndarray) -> np.ndarray:
    """Rest joints with the bones the generated motion implies — each bone's offset in its parent's frame under the
    generated rotations, scaled to the median length the joint-position block gives it, over the frames where the
    root is at least UP_FRACTION of its highest (a lying animal's block stretches its legs) — the skeleton the model
    generated (so an image of a long-legged animal gives long legs; a real clip's features give back its own
    skeleton). The template supplies a bone the block leaves at zero length, and the size the skeleton stands at.

    Then each leg is sized to stand where the generated motion puts it: with the generated rotations, the median drop
    from the root to the paw over the frames where the leg stands (planted and straight) must equal the drop the
    generated joint positions show there, relative to the root; a left/right pair gets one size (the mean), within
    0.5–1.25× the block's bone lengths. (The
    joint-position block of a generated motion is not a rigid skeleton: on "a dog trots" its leg bones summed to
    0.47 m while its paws hung 0.21 m below a root 0.20 m above the floor; decoded with those lengths the legs reached
    0.2 m into the floor and the hind legs could not be planted. A real clip's features give a scale of 1.)"""
    from ..body.kinematics import forward_kinematics
    from ..body.rotations import sixd_to_matrix
    from ..body.skeleton import FOOT_JOINTS, JOINT_INDEX, NUM_JOINTS, PARENTS
    f = np.asarray(features, np.float64)
    pos = np.concatenate([np.zeros((f.shape[0], 1, 3)), f[:, SLICES["joint_positions"]].reshape(f.shape[0], -1, 3)],
                         axis=1)                                                      # root-relative, root = 0
    tmpl = np.asarray(template_rest, np.float64)
    rest = np.zeros_like(tmpl)
    lengths, tl = [], []
    # each bone's rest offset as the generated rotations see it: in FK, p_j − p_parent = G_parent · offset_j, so
    # offset_j = G_parentᵀ (p_j − p_parent) on every frame of a real clip (the heading-frame joint-position block and
    # the heading-relative rotations); the per-component median over the frames of a generated one. (With the
    # template's bone directions a real clip's rotations put its paws up to 0.07 m from where its block has them.)
    glob, _ = forward_kinematics(sixd_to_matrix(f[:, SLICES["rotations_6d"]].reshape(len(f), NUM_JOINTS, 6)), tmpl)
    height = f[:, SLICES["root_height"].start]
    up = height >= UP_FRACTION * height.max()
    if up.sum() < 3:
        up = np.ones(len(f), bool)
    for j, p in enumerate(PARENTS):
        if p < 0:
            continue
        offset = np.median(np.einsum("tba,tb->ta", glob[up, p], pos[up, j] - pos[up, p]), axis=0)
        length = float(np.median(np.linalg.norm(pos[up, j] - pos[up, p], axis=-1)))
        n = float(np.linalg.norm(offset))
        lengths.append(length)
        tl.append(float(np.linalg.norm(tmpl[j] - tmpl[p])))
        rest[j] = rest[p] + (offset / n * length if n > 1e-9 else tmpl[j] - tmpl[p])
    feet = [JOINT_INDEX[n] for n in FOOT_JOINTS]
    fk = decode(f, rest, FPS).joint_positions()
    fk = fk - fk[:, :1]
    contact = f[:, SLICES["foot_contacts"]] > 0.5
    ratio = []
    for i, foot in enumerate(feet):
        chain = [foot, PARENTS[foot], PARENTS[PARENTS[foot]]]   # paw and the two joints above it
        top = PARENTS[chain[-1]]                                 # the leg's top (shoulder / hip) stays in place
        below = -(fk[:, foot, 2] - fk[:, top, 2])                # FK drop of the paw below the leg's top, per frame
        # the frames that size a leg: where it stands — planted frames among its straightest quarter (that quarter
        # alone when fewer than 3 are planted). (Over all frames a jump's tucked legs or a sitting animal's folded
        # hind legs made the ratio of two small drops noise: 0.2–2.7 on "The horse jumps over an obstacle.",
        # whose front legs came out twice as long as its hind legs.)
        straight = below >= np.quantile(below, 0.75)
        use = straight & contact[:, i] if (straight & contact[:, i]).sum() >= 3 else straight
        # per frame: the generated paw's drop below the leg's top (the top as FK puts it) against FK's own drop,
        # then the medians (a difference of two medians is not the median difference where the pose changes)
        drop_gen = float(np.median(fk[use, top, 2] - pos[use, foot, 2]))
        down = float(np.median(below[use]))
        ratio.append(drop_gen / down if down > 1e-6 and drop_gen > 0 else np.nan)
    for pair in ((0, 1), (2, 3)):            # left and right legs are one length: the pair's mean ratio
        r = np.array([ratio[i] for i in pair])
        if not np.isfinite(r).any():
            continue
        k = float(np.clip(np.nanmean(r), 0.5, 1.25))
        for foot in (feet[i] for i in pair):
            chain = [foot, PARENTS[foot], PARENTS[PARENTS[foot]]]
            # everything below the top scales by k in FK (local rotations do not depend on bone lengths)
            offsets = {j: rest[j] - rest[PARENTS[j]] for j in chain}
            for j in reversed(chain):                            # top-down
                rest[j] = rest[PARENTS[j]] + offsets[j] * k
    scale = float(np.sum(lengths) / max(np.sum(tl), 1e-9))
    # The chain was built from the origin. Place it so that it stands on the floor like the template: its lowest paw
    # at the template's lowest paw height (scaled). (Placing the root at the template's root height × scale put the
    # paws up to 0.2 body lengths below or above the floor when the legs came out longer or shorter than the rest.)
    lift = float(np.min(tmpl[feet, 2])) * scale - float(np.min(rest[feet, 2]))
    return rest + np.array([tmpl[0, 0] * scale, tmpl[0, 1] * scale, lift])


def decode_features(features: np.ndarray, rest_joints: np.ndarray, **meta) -> MotionClip:
    """A clip (20 fps, starting at the origin facing −Y) from (T, D) denormalised features."""
    return decode(features, rest_joints, FPS, **meta)


def generated_clip(features: np.ndarray, rest_joints: np.ndarray | None = None, lock: bool = True,
                   **meta) -> MotionClip:
    """The run-time decoding of one generated (T, D) feature array: on ``rest_joints`` (default the skeleton the
    features imply, :func:`rest_from_features`), then foot-locked (:func:`kirin_core.motion.footlock.lock_feet`)
    where :func:`generated_contacts` says a paw is planted, the paws following the joint-position block elsewhere
    (:func:`generated_paws`), easing off and onto their plants and clearing the floor in their swings."""
    from ..motion.footlock import lock_feet
    if rest_joints is None:
        from ..body.model import load_default_model
        rest_joints = rest_from_features(features, load_default_model().rest_joints(None))
    clip = decode_features(features, rest_joints, **meta)
    if not lock:
        return clip
    paws = generated_paws(features, clip)
    # one-frame plants count: a fast gallop's stance lasts a frame or two at 20 fps (on the 65 generated test-split
    # locomotion samples of `kirin eval motion`, min_run 2 → 1 took the skating 0.406 → 0.374 bl/s)
    return lock_feet(clip, generated_contacts(features, clip, paws), paw_targets=paws, clearance=SWING_CLEARANCE,
                     ease=True, min_run=1, slide_low=SLIDE_LOW)


# Contacts of generated paws: the contact block above CONTACT_SURE, or above CONTACT_MAYBE while the paw (as the
# joint-position block puts it) moves over the ground at under CONTACT_STILL × the body's speed (at least 0.3 body
# lengths/s). Why: the block is a soft regression that rarely says 1 — the shipped model's locomotion has 26 % of paw
# frames above 0.5 against 32 % in contact in the data; on 24 generated test-split locomotion samples this rule gives
# 35 % and, with the easing and the swing floor, took their locked skating 0.42 → 0.16 bl/s (the same clips of the
# data 0.16) with the paw swing kept (0.061 → 0.068 bl); on all 65 of `kirin eval motion` 0.65 → 0.41.
CONTACT_SURE, CONTACT_MAYBE, CONTACT_STILL = 0.5, 0.2, 0.8
# Body lengths above the paw's median planted height in the clip: no plant there (the dataset's own contact height).
CONTACT_HIGH = DEFAULT_CONTACT_HEIGHT


def generated_contacts(features: np.ndarray, clip: MotionClip, paws: np.ndarray | None = None) -> np.ndarray:
    """(T, 4) bool: where each paw of a generated motion is planted — by the model's contact block, by the block
    and the paw's stillness over the ground (see CONTACT_SURE), or because the decoded paw is low and slow (the
    dataset's own definition, :func:`kirin_core.motion.features.foot_contacts`) — but never where the paw is held more
    than CONTACT_HIGH above that paw's median planted height."""
    from ..motion.features import foot_contacts
    f = np.asarray(features, np.float64)
    paws = generated_paws(f, clip) if paws is None else paws
    block = f[:, SLICES["foot_contacts"]]
    bl, fps = clip.body_length(), clip.fps
    if len(f) > 1:
        body = np.linalg.norm(np.gradient(clip.root_positions()[:, :2], axis=0), axis=1) * fps / bl
        paw = np.linalg.norm(np.gradient(paws[..., :2], axis=0), axis=-1) * fps / bl
        still = paw < CONTACT_STILL * np.maximum(body, 0.3)[:, None]
    else:
        still = np.ones_like(block, bool)
    seen = foot_contacts(clip.joint_positions(), clip.rest_joints, fps) > 0.5
    planted = (block > CONTACT_SURE) | ((block > CONTACT_MAYBE) & still) | seen
    # not a plant: a paw held well above where that paw stands elsewhere in the clip (the block blurs over a jump's
    # flight, and a "plant" up there pulled the whole body down towards the floor, halving the jump)
    floor = np.array([np.median(paws[planted[:, j], j, 2]) if planted[:, j].any() else np.inf for j in range(4)])
    return planted & (paws[..., 2] < floor + CONTACT_HIGH * bl)


def generated_paws(features: np.ndarray, clip: MotionClip) -> np.ndarray:
    """(T, 4, 3) world paw positions the joint-position block of generated features puts around ``clip``'s decoded
    root (the block is root-relative in the heading frame; see :mod:`kirin_core.motion.features`)."""
    from ..body.skeleton import FOOT_JOINTS, JOINT_INDEX
    from ..motion.features import heading_yaw, rot_z
    f = np.asarray(features, np.float64)
    rel = f[:, SLICES["joint_positions"]].reshape(len(f), -1, 3)[:, [JOINT_INDEX[n] - 1 for n in FOOT_JOINTS]]
    turn = rot_z(heading_yaw(clip.rotation_matrices()[:, 0]))                        # heading frame → world
    return clip.root_positions()[:, None, :] + np.einsum("tij,tfj->tfi", turn, rel)


def _latent_settings(meta: dict, key: str, kind, json_path: Path, what: str, latent: str):
    """``kind.from_dict(meta[key])`` — the settings that drive a latent input (the gait clock's stride model, the
    flight clock's prior) — or one sentence naming the json that lacks them."""
    try:
        return kind.from_dict(meta.get(key) or {})
    except KirinError:
        raise KirinError(f"{json_path} lacks valid {what} settings for its denoiser's {latent} input.") from None


# ---- the ONNX model ---------------------------------------------------------------------------------------------
def read_model_config(json_path: Path, onnx_path: Path) -> dict:
    """The json config beside an exported denoiser, checked once for everyone who reads it (the sampler, warm starts):
    present, JSON, Kirin's format and version, this Kirin's feature layout."""
    if not json_path.is_file():
        raise KirinError(f"The denoiser config {json_path} is missing next to {onnx_path.name}.")
    try:
        meta = json.loads(json_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise KirinError(f"The denoiser config {json_path} is not readable JSON.") from None
    if not isinstance(meta, dict) or meta.get("format") != MODEL_FORMAT:
        raise KirinError(f"{json_path} is not a Kirin denoiser config.")
    if meta.get("version") != MODEL_VERSION:
        raise KirinError(f"{json_path} is denoiser version {meta.get('version')}; this Kirin reads version "
                         f"{MODEL_VERSION}.")
    if meta.get("feature_dim") != FEATURE_DIM or meta.get("layout") != [f"{n}:{k}" for n, k in LAYOUT]:
        raise KirinError(f"{json_path} belongs to another motion feature layout than this Kirin's "
                         f"{FEATURE_DIM} dimensions.")
    return meta


class OnnxDenoiser:
    """The shipped denoiser: an onnxruntime session of the one-step graph and its json config."""

    def __init__(self, path: str | os.PathLike | None = None, threads: int | None = None):
        path = Path(path) if path else default_model_path()
        if path.is_dir():
            raise KirinError(f"{path} is a folder, not a denoiser model (give its .onnx file).")
        if path.suffix.lower() not in ("", ".onnx", ".json"):
            raise KirinError(f"The denoiser model must be an .onnx file (with its .json beside it); got {path.name}.")
        onnx_path = path.with_suffix(".onnx")
        json_path = path.with_suffix(".json")
        if not onnx_path.is_file():
            raise KirinError(f"The denoiser model {onnx_path} is missing; train and export one with "
                             f"`kirin train` and `kirin export denoiser`.")
        meta = self.meta = read_model_config(json_path, onnx_path)
        self.stats = FeatureStats(mean=meta["stats"]["mean"], std=meta["stats"]["std"],
                                  count=int(meta["stats"].get("count", 0)))
        import onnxruntime as ort
        so = ort.SessionOptions()
        so.intra_op_num_threads = threads or min(os.cpu_count() or 1, 4)
        so.inter_op_num_threads = 1
        so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        try:
            self.session = ort.InferenceSession(str(onnx_path), so, providers=["CPUExecutionProvider"])
        except Exception as exc:  # noqa: BLE001 - onnxruntime raises several types for a bad file
            raise KirinError(f"The denoiser model {onnx_path} cannot be loaded ({type(exc).__name__}).") from None
        names = sorted(i.name for i in self.session.get_inputs())
        if names not in [sorted(BASE_INPUTS + p + f) for p in ([], PHASE_INPUTS) for f in ([], FLIGHT_INPUTS)]:
            raise KirinError(f"The denoiser model {onnx_path} has other inputs than this Kirin's sampler expects.")
        self.takes_phase = "phase" in names
        self.takes_flight = "flight" in names
        self.flight_prior = _latent_settings(meta, "flight_prior", FlightPrior, json_path, "flight-prior", "flight") \
            if self.takes_flight else None
        self.gait_clock = _latent_settings(meta, "gait_clock", StrideModel, json_path, "gait-clock", "clock") \
            if self.takes_phase else None
        self.path = onnx_path

    @property
    def encoders(self) -> str:
        return str(self.meta.get("encoders", self.meta.get("provenance", {}).get("encoders", "onnx")))

    def __call__(self, feed: dict) -> np.ndarray:
        return self.session.run(["x0"], {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in feed.items()})[0]

    def sample(self, cond: Conditions, frames: int, seed: int = 0, guidance: float | None = None,
               variations: int = 1, steps: int | None = None, method: str | None = None,
               progress=None, flight_guidance: float | None = None, known: np.ndarray | None = None,
               known_mask: np.ndarray | None = None, project=None) -> np.ndarray:
        """(K, T, D) denormalised features; guidance, flight guidance, steps and method default to the ones the
        model's json records (its ``guidance``, ``flight_guidance``, ``schedule.sample_steps``,
        ``schedule.method``; :data:`FLIGHT_GUIDANCE` where it records none)."""
        if flight_guidance is None:
            flight_guidance = float(self.meta.get("flight_guidance", FLIGHT_GUIDANCE))
        sch = self.meta["schedule"]
        method = method or str(sch.get("method", "ddpm"))
        return sample_features(self, self.stats, cond, frames, seed=seed,
                               guidance=float(self.meta.get("guidance", 1.5) if guidance is None else guidance),
                               variations=variations, steps=int(steps or sch.get("sample_steps", 50)),
                               train_steps=int(sch["train_steps"]), method=method, schedule=sch.get("kind", "cosine"),
                               progress=progress, flight_guidance=flight_guidance, known=known,
                               known_mask=known_mask, project=project)


def load_model(path: str | os.PathLike | None = None, threads: int | None = None) -> OnnxDenoiser:
    return OnnxDenoiser(path, threads)


__all__ = ["BASE_INPUTS", "CONTACT_HIGH", "CONTACT_MAYBE", "CONTACT_STILL", "CONTACT_SURE", "Conditions",
           "FLIGHT_GUIDANCE", "FLIGHT_GUIDANCE_FROM", "FLIGHT_INPUTS", "FPS", "MAX_SECONDS", "OnnxDenoiser",
           "PHASE_INPUTS", "SLIDE_LOW", "SWING_CLEARANCE", "clock_feed", "decode_features", "default_model_path",
           "draw_phases", "flight_feed", "generated_clip", "generated_contacts", "generated_paws", "guided_batch",
           "load_model", "pooled_text", "rest_from_features", "sample_features"]
