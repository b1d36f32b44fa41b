"""Directing the generated animal (issue 23): long sequences of prompts, a path on the ground, the motion between two
poses, and re-doing part of a take — all with the one shipped denoiser, by inpainting its features (MDM's editing:
the known frames or feature blocks are held in every step's x̂0 and the network fills the rest,
:func:`kirin_core.diffusion.sampler.sample_features`).

* :func:`sequence_features` — segments (prompt, seconds) joined into one motion of any length: each window after
  the first starts with the last :data:`OVERLAP` seconds of the one before, held and then eased free
  (:func:`join_mask`), so the joins have no seam in the features; the whole is decoded once.
* :func:`path_features` — the root's yaw and planar velocity blocks held to follow ground points (times optional: at
  an even pace over ``seconds`` otherwise, or at the prompt's own pace without either); the body faces along the path,
  turns as wide as the path.
* :func:`marks_features` — be here, face this way, be in this pose at chosen times: positions and headings by
  projecting every step's x̂0 onto them (:func:`marks_projection`), poses by holding that frame.
* :func:`inbetween_features` — the first and last frame held to two given poses (two clips' end and start).
* :func:`join_features` — two takes joined by a generated transition, each end held and eased free.
* :func:`redo_features` — frames [a, b) of a take sampled anew with a new seed or prompt, the rest held, the hold
  easing in and out over :data:`REDO_EASE` seconds inside the range so it joins without a pop.

bpy-free. :func:`direct` runs a JSON spec (``kirin direct SPEC.json``, batch jobs' ``direct`` field).
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..errors import KirinError
from ..motion.clip import MotionClip
from ..motion.features import FEATURE_DIM, SLICES, encode, initial_state, rot_z, wrap_angle
from ..motion.generated import FPS
from .paths import path_root_features
from .sampler import MAX_SECONDS

OVERLAP = 1.0           # seconds of the previous window held at the start of the next
REDO_EASE = 0.4         # seconds over which a re-done range's hold eases off and back on
# frames over which an in-between's end poses are eased free into it: with only the two end frames held the network's
# next frame jumped (peak joint acceleration at the ends 0.8–2.5× the data's 99th percentile, `kirin bench direct`),
# eased over 4 frames 0.16–0.69× (3 seeds, trot → lying, 3 s)
INBETWEEN_EASE = 4
MAX_FRAMES = int(round(MAX_SECONDS * FPS))
MAX_TOTAL_SECONDS = 120.0
_ROOT = np.r_[np.arange(SLICES["root_yaw_velocity"].start, SLICES["root_yaw_velocity"].stop),
              np.arange(SLICES["root_velocity"].start, SLICES["root_velocity"].stop)]
Say = Callable[[str], None]


def _frames(seconds: float) -> int:
    return max(int(round(float(seconds) * FPS)), 2)


def _sample(gen, prompt: str, image, frames: int, seed: int, known=None, mask=None, guidance=None,
            say: Say = print, variations: int = 1, **sample_kw) -> np.ndarray:
    """(K, frames, D) features of ``variations`` samples of one window (the prompt under kirin generate's rules);
    ``sample_kw`` go to the generator (steps, method, flight guidance, free priors)."""
    from ..request import check_generation_inputs
    from .prompt_animals import quadruped_prompt
    from .prompt_limits import limited_prompt
    prompt = limited_prompt(quadruped_prompt(check_generation_inputs(prompt, image, guidance, variations, None, seed),
                                             say), say)                       # the same prompt rules as kirin generate
    cond = gen.conditions(prompt, image, say)
    return gen.features(cond, frames / FPS, seed=int(seed), guidance=guidance, known=known, known_mask=mask,
                        variations=variations, **sample_kw)


# ---- long sequences ------------------------------------------------------------------------------------------------
def sequence_features(gen, segments: Sequence[tuple[str, float]], seed: int = 0, image=None, guidance=None,
                      overlap: float = OVERLAP, say: Say = print,
                      progress: Callable[[float, int], None] | None = None, variations: int | None = None,
                      **sample_kw) -> np.ndarray:
    """(T, D) features of the segments one after another (each ``(prompt, seconds)``, seconds ≤ 10 − overlap); with
    ``variations`` K, (K, T, D): K sequences sampled together. Each window after the first holds the last
    ``overlap`` seconds of the one before (:func:`join_mask`) and its own frames keep the sampling priors (the
    turn its words ask for, :func:`kirin_core.diffusion.sampler.sample_features` ``free_priors``).
    ``progress(done, segments)`` after every denoising step, ``done`` counting segments in fractions."""
    if not segments:
        raise KirinError("A sequence needs at least one segment (a prompt and its seconds).")
    k = 1 if variations is None else int(variations)
    ov = _frames(overlap)
    total = sum(float(s) for _, s in segments)
    if total > MAX_TOTAL_SECONDS:
        raise KirinError(f"The sequence is {total:g} s long; Kirin joins up to {MAX_TOTAL_SECONDS:g} s.")
    out = None
    for i, (prompt, seconds) in enumerate(segments):
        if not (np.isfinite(float(seconds)) and float(seconds) > 0):
            raise KirinError(f"Segment {i + 1} ({prompt!r}) needs a positive length in seconds, got {seconds}.")
        own = _frames(seconds)
        if own + (ov if i else 0) > MAX_FRAMES:
            limit = MAX_SECONDS - (overlap if i else 0.0)
            raise KirinError(f"Segment {i + 1} ({prompt!r}) is {float(seconds):g} s; a segment is at most "
                             f"{limit:g} s — split it into two segments.")
        if progress is not None:
            sample_kw["progress"] = lambda step, steps, i=i: progress(i + step / max(steps, 1), len(segments))
        # the frames the next window will hold are a seam of this one too (kept calm among its candidates)
        tail = ov if i + 1 < len(segments) else 0
        if out is None:
            out = _sample(gen, prompt, image, own, seed, guidance=guidance, say=say, variations=k, seam_tail=tail,
                          **sample_kw)
        else:
            frames = own + ov
            known = np.zeros((k, frames, FEATURE_DIM))
            known[:, :ov] = out[:, -ov:]
            # a new seed per window, the first window's stride rates (each animal keeps its own across the joins)
            f = _sample(gen, prompt, image, frames, (seed + 7919 * i) % 2 ** 32, known, join_mask(frames, ov), guidance,
                        say, variations=k, free_priors=True, rate_seed=int(seed), seam_tail=tail,
                        seam_before=out[:, :-ov][:, -MAX_FRAMES:], **sample_kw)   # (its last 10 s: the skeleton)
            out = np.concatenate([out[:, :-ov], f], 1)
    return out[0] if variations is None else out


def join_mask(frames: int, overlap: int) -> np.ndarray:
    """(frames, 1) hold of the previous window's last ``overlap`` frames: fully held over their first half, then
    easing to free (cosine) over the second — a cross-fade the network completes, so the join has neither a seam
    (the held frames are the previous window's own) nor a pop where the held part ends."""
    mask = np.zeros((frames, 1))
    hard = overlap // 2
    mask[:hard] = 1.0
    ease = overlap - hard
    mask[hard:overlap, 0] = 0.5 * (1 + np.cos(np.pi * (np.arange(ease) + 1) / (ease + 1)))
    return mask


# ---- a path on the ground ------------------------------------------------------------------------------------------
def path_features(gen, prompt: str, points: np.ndarray, seconds: float | None = None, seed: int = 0, image=None,
                  guidance=None, say: Say = print) -> tuple[np.ndarray, tuple[float, float, float]]:
    """(T, D) features whose root follows ``points`` (see :func:`path_root_features`), and the decoding start. A path
    without times and without ``seconds`` is walked at the prompt's own pace (:func:`prompt_pace_seconds`)."""
    from .prompt_limits import leg_length_for
    if seconds is None:                               # (points with times keep theirs: path_root_features)
        try:
            untimed = np.asarray(points, dtype=np.float64).ndim == 2 and np.shape(points)[1] == 2
        except (TypeError, ValueError):               # refused in one sentence by path_root_features below
            untimed = False
        if untimed:
            seconds = prompt_pace_seconds(gen, prompt, points, seed, image, guidance, say)
    root, start = path_root_features(points, seconds, leg_length_for(prompt)[0], say)
    frames = len(root)
    known = np.zeros((frames, FEATURE_DIM))
    known[:, _ROOT] = root
    mask = np.zeros((1, FEATURE_DIM))
    mask[0, _ROOT] = 1.0
    return _sample(gen, prompt, image, frames, seed, known, mask, guidance, say)[0], start


MIN_PACE = 0.05        # m/s: a prompt slower than this over its free sample does not travel (no pace to take)


def prompt_pace_seconds(gen, prompt: str, points: np.ndarray, seed: int = 0, image=None, guidance=None,
                        say: Say = print) -> float:
    """How long the path takes at the prompt's own pace — the speed of one unconstrained sample of it (same seed,
    4 s) — the length clamped to what a clip holds, said in one sentence. Why: a path timed against its gait leaves
    the legs behind it: on `kirin bench direct`'s S-curve the trot's paws slide 1.14 bl/s at 1.8× the dog's own trot
    speed, 0.60 at its own (free: 0.40)."""
    path_root_features(points, 1.0)                   # the path's own refusals first (shape, finite, not one place)
    xy = np.asarray(points, dtype=np.float64)[:, :2]
    length = float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())
    free = _sample(gen, prompt, image, _frames(4.0), seed, guidance=guidance, say=lambda m: None)[0]
    speed = float(np.linalg.norm(free[:-1, SLICES["root_velocity"]], axis=1).mean())
    if not speed > MIN_PACE:
        raise KirinError(f"The prompt {prompt!r} does not travel, so it has no pace to walk the path at; give the "
                         "path's seconds (or times at its points), or a prompt that moves.")
    seconds = length / speed
    if seconds > MAX_SECONDS or seconds < 1.0:
        clamped = float(np.clip(seconds, 1.0, MAX_SECONDS))
        say(f"kirin: at the prompt's pace ({speed:.2f} m/s) the path would take {seconds:.1f} s; it takes "
            f"{clamped:g} s instead.")
        seconds = clamped
    else:
        say(f"kirin: the path is walked at the prompt's pace ({speed:.2f} m/s): {seconds:.1f} s.")
    return seconds


# ---- marks ----------------------------------------------------------------------------------------------------------
def root_track(feats: np.ndarray, start: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(..., T) heading ψ and (..., T, 2) ground position of the root from features, as :func:`decode` integrates."""
    dt = 1.0 / FPS
    yaw = start[2] + np.concatenate([np.zeros(feats.shape[:-2] + (1,)),
                                     np.cumsum(feats[..., :-1, SLICES["root_yaw_velocity"].start], -1) * dt], -1)
    v = np.einsum("...tab,...tb->...ta", rot_z(yaw)[..., :2, :2], feats[..., SLICES["root_velocity"]])
    xy = np.asarray(start[:2]) + np.concatenate([np.zeros(feats.shape[:-2] + (1, 2)),
                                                 np.cumsum(v[..., :-1, :], -2) * dt], -2)
    return yaw, xy


def marks_projection(marks: Sequence[dict], start: tuple[float, float, float]) -> Callable[[np.ndarray], np.ndarray]:
    """A projection of (K, T, D) features onto the marks' headings and positions: the yaw velocity over the frames
    before each heading mark (since the previous one) shifted by one constant so the heading at the mark is the
    asked one (the nearer way round), then the world velocity over the frames before each position mark shifted so
    the root is there. The least even change that meets each mark, spread over the approach to it; the network
    re-fits the legs to the new speeds in the steps that follow."""
    dt = 1.0 / FPS
    heads = sorted((int(m["frame"]), float(m["facing"])) for m in marks if m.get("facing") is not None)
    places = sorted((int(m["frame"]), np.asarray(m["at"], np.float64)) for m in marks if m.get("at") is not None)
    yv, sv = SLICES["root_yaw_velocity"].start, SLICES["root_velocity"]

    def project(feats: np.ndarray) -> np.ndarray:
        f = np.array(feats, dtype=np.float64, copy=True)
        prev = 0
        for k, target in heads:
            yaw, _ = root_track(f, start)
            if k > prev:
                miss = wrap_angle(target - yaw[..., k])
                f[..., prev:k, yv] += (miss / ((k - prev) * dt))[..., None]
            prev = k
        yaw, xy = root_track(f, start)
        v = np.einsum("...tab,...tb->...ta", rot_z(yaw)[..., :2, :2], f[..., sv])
        prev = 0
        for k, target in places:
            _, xy = root_track(f, start)
            if k > prev:
                v[..., prev:k, :] += ((target - xy[..., k, :]) / ((k - prev) * dt))[..., None, :]
                f[..., sv] = np.einsum("...tba,...tb->...ta", rot_z(yaw)[..., :2, :2], v)
            prev = k
        return f
    return project


def check_marks(marks, frames: int) -> list[dict]:
    """Marks as given in a spec (``time`` in seconds; ``at`` [x, y]; ``facing`` degrees, 0 = facing −Y, + = to the
    animal's left; ``pose`` a clip file and its ``time``) → dicts with ``frame`` and ``facing`` in radians."""
    if not isinstance(marks, list) or not marks:
        raise KirinError('"marks" must be a list of {"time": SECONDS, "at": [x, y], "facing": DEGREES, "pose": …}.')
    out = []
    for i, m in enumerate(marks):
        if not isinstance(m, dict) or not isinstance(m.get("time"), (int, float)) or isinstance(m.get("time"), bool):
            raise KirinError(f"Mark {i + 1} needs a \"time\" in seconds.")
        if not ({"at", "facing", "pose"} & set(m)):
            raise KirinError(f"Mark {i + 1} says nothing to hit: give \"at\", \"facing\" or \"pose\".")
        k = int(round(float(m["time"]) * FPS))
        if not 1 <= k <= frames - 1:
            raise KirinError(f"Mark {i + 1} at {m['time']} s is outside the motion (0–{(frames - 1) / FPS:g} s).")
        at = m.get("at")
        if at is not None and (np.shape(at) != (2,) or not np.all(np.isfinite(np.asarray(at, np.float64)))):
            raise KirinError(f"Mark {i + 1}'s \"at\" must be two numbers [x, y].")
        facing = m.get("facing")
        if facing is not None and (isinstance(facing, bool) or not isinstance(facing, (int, float))):
            raise KirinError(f"Mark {i + 1}'s \"facing\" must be a number of degrees.")
        out.append({"frame": k, "at": at, "facing": None if facing is None else np.radians(float(facing)),
                    "pose": m.get("pose")})
    for i, a in enumerate(out):                   # two marks on one frame must agree
        for j in range(i + 1, len(out)):
            b = out[j]
            if a["frame"] != b["frame"]:
                continue
            if a["at"] is not None and b["at"] is not None and not np.allclose(a["at"], b["at"]) or \
                    a["facing"] is not None and b["facing"] is not None and not np.isclose(a["facing"], b["facing"]):
                raise KirinError(f"Marks {i + 1} and {j + 1} are both at {a['frame'] / FPS:g} s but ask for "
                                 "different places or headings; move one of them to another time.")
    return out


def check_marks_reachable(marks: Sequence[dict], start: tuple[float, float, float], leg_length: float) -> None:
    """Refuse position marks the animal cannot run between in the time given (faster than its fastest gallop,
    Froude :data:`~kirin_core.diffusion.prompt_limits.MAX_FROUDE`): hitting them would slide the body across."""
    from .prompt_limits import MAX_FROUDE
    v_max = float(np.sqrt(MAX_FROUDE * 9.81 * max(float(leg_length), 1e-3)))
    here, then = np.asarray(start[:2], np.float64), 0
    for i, m in sorted(enumerate(marks), key=lambda im: im[1]["frame"]):
        if m["at"] is None:
            continue
        at = np.asarray(m["at"], np.float64)
        dt = (m["frame"] - then) / FPS
        need = float(np.linalg.norm(at - here)) / dt if dt > 0 else np.inf
        if need > v_max:
            raise KirinError(f"Mark {i + 1} is {np.linalg.norm(at - here):.1f} m from where the animal is "
                             f"{dt:g} s before it ({need:.1f} m/s), faster than its fastest gallop (about "
                             f"{v_max:.1f} m/s); give it more time or a nearer mark.")
        here, then = at, m["frame"]


def marks_features(gen, prompt: str, seconds: float, marks: Sequence[dict], seed: int = 0, image=None,
                   guidance=None, start: tuple[float, float, float] = (0.0, 0.0, 0.0), poses: dict | None = None,
                   say: Say = print) -> np.ndarray:
    """(T, D) features that hit ``marks`` (from :func:`check_marks`): positions and headings by projection in every
    step, poses by holding that frame's pose (eased over ±3 frames). ``poses`` maps a mark's index to the (D,)
    features of its pose."""
    frames = _frames(seconds)
    if frames > MAX_FRAMES:
        raise KirinError(f"A motion with marks is at most {MAX_SECONDS:g} s; got {float(seconds):g} s.")
    known = mask = None
    if poses:
        known = np.zeros((frames, FEATURE_DIM))
        mask = np.zeros((frames, FEATURE_DIM))
        pose_dims = np.r_[SLICES["root_height"].start, np.arange(SLICES["joint_positions"].start,
                                                                 SLICES["rotations_6d"].stop)]
        for i, f in poses.items():
            k = marks[i]["frame"]
            for d, w in ((0, 1.0), (1, 0.75), (2, 0.5), (3, 0.25)):
                for j in {k - d, k + d}:
                    if 0 <= j < frames and w > mask[j, pose_dims[0]]:
                        known[j, pose_dims] = f[pose_dims]
                        mask[j, pose_dims] = w
    from .prompt_limits import leg_length_for
    check_marks_reachable(marks, start, leg_length_for(prompt)[0])
    project = marks_projection(marks, start) if any(m["at"] is not None or m["facing"] is not None
                                                    for m in marks) else None
    cond = gen.conditions(prompt, image, say)
    return gen.features(cond, frames / FPS, seed=int(seed), guidance=guidance, known=known, known_mask=mask,
                        project=project)[0]


# ---- in-betweening ---------------------------------------------------------------------------------------------------
def inbetween_features(gen, prompt: str, start: MotionClip, end: MotionClip, seconds: float, seed: int = 0,
                       image=None, guidance=None, say: Say = print) -> tuple[np.ndarray, tuple[float, float, float]]:
    """(T, D) features from ``start``'s last pose to ``end``'s first (their whole frames: pose, height, velocities),
    and the decoding start that puts it where ``start`` ends. The end frames are held exactly and each is eased
    free over the :data:`INBETWEEN_EASE` frames next to it (held towards the same pose, cosine weights), so the
    motion leaves one pose and arrives at the other without a jolt."""
    frames = _frames(seconds)
    if frames > MAX_FRAMES:
        raise KirinError(f"An in-between is at most {MAX_SECONDS:g} s; got {float(seconds):g} s.")
    a, b = encode(_at_fps(start))[-1], encode(_at_fps(end))[0]
    known = np.zeros((frames, FEATURE_DIM))
    mask = np.zeros((frames, 1))
    ease = min(INBETWEEN_EASE, max((frames - 2) // 2, 0))
    w = 0.5 * (1 + np.cos(np.pi * np.arange(ease + 1) / (ease + 1)))       # 1 at the end frame, easing to 0
    known[:ease + 1], mask[:ease + 1, 0] = a, w
    known[frames - 1 - ease:], mask[frames - 1 - ease:, 0] = b, w[::-1]
    last = start.copy(rotations=start.rotations[-1:], root_translation=start.root_translation[-1:])
    return _sample(gen, prompt, image, frames, seed, known, mask, guidance, say)[0], initial_state(last)


def join_features(gen, prompt: str, first: MotionClip, then: MotionClip, seconds: float = 2.0, seed: int = 0,
                  image=None, guidance=None, overlap: float = OVERLAP,
                  say: Say = print) -> tuple[np.ndarray, tuple[float, float, float]]:
    """Two takes joined into one: ``first``, a generated transition of ``seconds``, then ``then`` — the window
    holds ``first``'s last and ``then``'s first ``overlap`` seconds (each held on its outer half and eased free
    towards the middle, :func:`join_mask`), so neither take is cut with a seam. Returns the (T, D) features of the
    whole and ``first``'s decoding start."""
    a, b = encode(_at_fps(first)), encode(_at_fps(then))
    ov = _frames(overlap)
    mid = _frames(seconds)
    frames = ov + mid + ov
    if frames > MAX_FRAMES:
        raise KirinError(f"A join's transition is at most {MAX_SECONDS - 2 * overlap:g} s; got {float(seconds):g} s.")
    if len(a) < ov or len(b) < ov:
        raise KirinError(f"Each take to join needs at least {overlap:g} s of motion.")
    known = np.zeros((frames, FEATURE_DIM))
    known[:ov], known[-ov:] = a[-ov:], b[:ov]
    mask = join_mask(frames, ov)
    mask[-ov:] = join_mask(ov, ov)[::-1]
    window = _sample(gen, prompt, image, frames, seed, known, mask, guidance, say)[0]
    return np.concatenate([a[:-ov], window, b[ov:]], 0), initial_state(_at_fps(first))


# ---- re-do a range ---------------------------------------------------------------------------------------------------
def redo_features(gen, prompt: str, take: MotionClip, a: float, b: float, seed: int = 0, image=None,
                  guidance=None, ease: float = REDO_EASE,
                  say: Say = print) -> tuple[np.ndarray, tuple[float, float, float]]:
    """The take's (T, D) features with seconds [a, b) generated anew (the window sampled is the range plus up to 2 s
    either side, at most 10 s), and the take's own decoding start."""
    clip = _at_fps(take)
    feats = encode(clip)
    n = len(feats)
    fa, fb = int(round(float(a) * FPS)), int(round(float(b) * FPS))
    if not (0 <= fa < fb <= n):
        raise KirinError(f"The range {float(a):g}–{float(b):g} s is not inside the take (0–{(n - 1) / FPS:g} s).")
    if fb - fa > MAX_FRAMES - 2:
        raise KirinError(f"A re-done range is at most {MAX_SECONDS - 0.1:g} s; got {float(b) - float(a):g} s.")
    context = min(2 * int(FPS), (MAX_FRAMES - (fb - fa)) // 2)
    w0, w1 = max(0, fa - context), min(n, fb + context)
    known = feats[w0:w1]
    mask = np.ones((w1 - w0, 1))
    e = max(int(round(ease * FPS)), 1)
    ramp = np.linspace(1.0, 0.0, e + 2)[1:-1]
    lo, hi = fa - w0, fb - w0
    mask[lo:hi] = 0.0
    head = ramp[: max(0, min(e, (hi - lo) // 2))]
    mask[lo:lo + len(head), 0] = head
    if fb < n:
        mask[hi - len(head):hi, 0] = head[::-1]
    new = _sample(gen, prompt, image, w1 - w0, seed, known, mask, guidance, say)[0]
    out = feats.copy()
    out[w0:w1] = new
    return out, initial_state(clip)


def splice_held(new: MotionClip, source: MotionClip, new_at: int, source_at: int, count: int) -> MotionClip:
    """``new`` with its frames [new_at, new_at + count) replaced by ``source``'s [source_at, source_at + count),
    moved rigidly (a turn about Z and a shift on the ground) so that their first frame's root sits and faces where
    ``new``'s does. Why: held frames decode to the same motion, but foot locking run again on a locked take moves its
    legs a little; the frames that were kept are given back exactly as they were."""
    from ..body.rotations import quat_multiply, matrix_to_quat
    from ..motion.features import heading_yaw
    if count <= 0:
        return new
    rot, root = new.rotations.copy(), new.root_translation.copy()
    s_rot = source.rotation_matrices()[source_at:source_at + count, 0]
    d_yaw = float(heading_yaw(new.rotation_matrices()[new_at, 0]) - heading_yaw(s_rot[0]))
    turn = rot_z(np.array(d_yaw))
    s_root = source.root_positions()[source_at:source_at + count]
    anchor_new, anchor_src = new.root_positions()[new_at], s_root[0]
    moved = (s_root - anchor_src) @ turn.T + anchor_new
    moved[:, 2] = s_root[:, 2]
    rot[new_at:new_at + count] = source.rotations[source_at:source_at + count]
    q_turn = matrix_to_quat(turn)
    rot[new_at:new_at + count, 0] = quat_multiply(np.broadcast_to(q_turn, (count, 4)),
                                                  source.rotations[source_at:source_at + count, 0])
    root[new_at:new_at + count] = moved - new.rest_joints[0]
    # (the contacts decoded over the held frames are kept; the paw targets are not: those frames were moved)
    return new.copy(rotations=rot, root_translation=root, contacts=new.contacts)


def _at_fps(clip: MotionClip) -> MotionClip:
    if abs(clip.fps - FPS) < 1e-9:
        return clip
    from ..motion.resample import resample
    return resample(clip, FPS)


# ---- the spec ---------------------------------------------------------------------------------------------------------
SPEC_KINDS = ("segments", "path", "marks", "inbetween", "join", "redo")


def check_spec(spec) -> str:
    """The kind of a direct spec (one of :data:`SPEC_KINDS`), or a one-sentence refusal."""
    if not isinstance(spec, dict):
        raise KirinError("A direct spec is a JSON object with one of: " + ", ".join(SPEC_KINDS) + ".")
    kinds = [k for k in SPEC_KINDS if k in spec]
    if len(kinds) != 1:
        raise KirinError("A direct spec needs exactly one of " + ", ".join(SPEC_KINDS) +
                         (f"; it has {', '.join(kinds)}." if kinds else "; it has none."))
    unknown = set(spec) - set(SPEC_KINDS) - {"prompt", "seconds", "seed", "image", "guidance", "skeleton", "start"}
    if unknown:
        raise KirinError(f"Unknown key(s) in the direct spec: {', '.join(sorted(unknown))}.")
    kind = kinds[0]
    if kind == "segments":
        segs = spec["segments"]
        if not isinstance(segs, list) or not segs or not all(
                isinstance(s, dict) and isinstance(s.get("prompt"), str) and isinstance(s.get("seconds"), (int, float))
                and not isinstance(s.get("seconds"), bool) for s in segs):
            raise KirinError('"segments" must be a list of {"prompt": TEXT, "seconds": NUMBER}.')
    elif kind != "segments" and not isinstance(spec.get("prompt", ""), str):
        raise KirinError('"prompt" must be text.')
    if kind == "inbetween" and not (isinstance(spec["inbetween"], dict) and
                                    {"from", "to"} <= set(spec["inbetween"])):
        raise KirinError('"inbetween" must be {"from": CLIP, "to": CLIP} (Kirin clip .npz or BVH files).')
    if kind == "join" and not (isinstance(spec["join"], dict) and {"first", "then"} <= set(spec["join"])):
        raise KirinError('"join" must be {"first": CLIP, "then": CLIP} (Kirin clip .npz or BVH files).')
    if kind == "redo" and not (isinstance(spec["redo"], dict) and {"clip", "from", "to"} <= set(spec["redo"])):
        raise KirinError('"redo" must be {"clip": CLIP, "from": SECONDS, "to": SECONDS}.')
    for key in ("seconds", "seed", "guidance"):
        v = spec.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise KirinError(f'"{key}" must be a number.')
    return kind


def direct(gen, spec: dict, base: str | os.PathLike = ".", say: Say = print,
           clips: dict[str, MotionClip] | None = None, lock: bool = True) -> MotionClip:
    """Run a direct spec with a loaded :class:`kirin_core.diffusion.generate.Generator`; one clip, foot-locked on its
    own skeleton unless ``lock`` is False (it then carries its contacts, and the bake locks it on the rig). A clip
    the spec names is read from its file (relative to ``base``) unless ``clips`` has it by that name (the add-on
    passes its takes' own clips)."""
    from ..pipeline import load_motion
    from ..motion.generated import generated_clip, rest_from_features
    kind = check_spec(spec)
    seed = int(spec.get("seed", 0))
    image = spec.get("image")
    guidance = spec.get("guidance")
    prompt = spec.get("prompt", "")
    base = Path(base)
    start = (0.0, 0.0, 0.0)
    own_rest = None             # re-done, joined and in-between motion is decoded on its source clip's skeleton
    kept: list[tuple[MotionClip, int, int, int]] = []     # (source, at in the result, at in the source, frames)

    def clip_file(p) -> MotionClip:
        if clips and isinstance(p, str) and p in clips:
            return clips[p]
        if not isinstance(p, str):
            raise KirinError(f"A clip in the direct spec must be a file name, not {p!r}.")
        return load_motion(base / p if not Path(p).is_absolute() else p)

    if kind == "segments":
        segs = [(s["prompt"], float(s["seconds"])) for s in spec["segments"]]
        feats = sequence_features(gen, segs, seed, image, guidance, say=say)
        caption = " Then ".join(s for s, _ in segs)
    elif kind == "path":
        feats, start = path_features(gen, prompt, spec["path"], spec.get("seconds"), seed, image, guidance, say)
        caption = prompt
    elif kind == "marks":
        seconds = float(spec.get("seconds", 4.0))
        marks = check_marks(spec["marks"], _frames(seconds))
        st = spec.get("start", [0.0, 0.0, 0.0])
        if np.shape(st) != (3,):
            raise KirinError('"start" must be [x, y, facing degrees].')
        start = (float(st[0]), float(st[1]), float(np.radians(st[2])))
        poses = {}
        for i, m in enumerate(marks):
            if m["pose"] is not None:
                pose = m["pose"]
                if not isinstance(pose, dict) or "clip" not in pose:
                    raise KirinError(f'Mark {i + 1}\'s "pose" must be {{"clip": FILE, "time": SECONDS}}.')
                c = _at_fps(clip_file(pose["clip"]))
                j = min(max(int(round(float(pose.get("time", 0.0)) * FPS)), 0), c.num_frames - 1)
                poses[i] = encode(c)[j]
        feats = marks_features(gen, prompt, seconds, marks, seed, image, guidance, start, poses, say)
        caption = prompt
    elif kind == "inbetween":
        ib = spec["inbetween"]
        first = clip_file(ib["from"])
        own_rest = first.rest_joints
        feats, start = inbetween_features(gen, prompt, first, clip_file(ib["to"]),
                                          float(spec.get("seconds", 2.0)), seed, image, guidance, say)
        caption = prompt
    elif kind == "join":
        jn = spec["join"]
        first, then = _at_fps(clip_file(jn["first"])), _at_fps(clip_file(jn["then"]))
        own_rest = first.rest_joints
        feats, start = join_features(gen, prompt, first, then, float(spec.get("seconds", 2.0)), seed, image,
                                     guidance, say=say)
        hard = _frames(OVERLAP) // 2
        kept = [(first, 0, 0, first.num_frames - _frames(OVERLAP) + hard),
                (then, len(feats) - then.num_frames + _frames(OVERLAP) - hard, _frames(OVERLAP) - hard,
                 then.num_frames - _frames(OVERLAP) + hard)]
        caption = prompt
    else:
        rd = spec["redo"]
        take = _at_fps(clip_file(rd["clip"]))
        own_rest = take.rest_joints
        feats, start = redo_features(gen, prompt or (take.captions[0] if take.captions else ""), take,
                                     float(rd["from"]), float(rd["to"]), seed, image, guidance, say=say)
        fa, fb = int(round(float(rd["from"]) * FPS)), int(round(float(rd["to"]) * FPS))
        kept = [(take, 0, 0, fa), (take, fb, fb, take.num_frames - fb)]
        caption = prompt
    from ..body.model import template_rest_joints
    skeleton = spec.get("skeleton", "generated")
    rest = own_rest if "skeleton" not in spec else None
    if skeleton not in (None, "", "generated"):
        rest = template_rest_joints(str(skeleton))
    if rest is None:
        rest = rest_from_features(feats, template_rest_joints(None))
    out = generated_clip(feats, rest, lock=lock, start=start, captions=[caption] if caption else [],
                         source=f"kirin direct ({kind})", name=f"kirin_{kind}")
    for src, new_at, src_at, count in kept:           # the source takes' held frames, exactly as they were
        out = splice_held(out, src, new_at, src_at, count)
    return out


def load_spec(path: str | os.PathLike) -> dict:
    from ..fileio import check_input_file
    p = check_input_file(path, "direct spec")
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise KirinError(f"{p.name} is not a JSON direct spec ({exc}).") from None


def cli_direct(args) -> int:
    import sys
    from ..fileio import check_writable
    from .generate import Generator, save_clip

    def say(msg: str) -> None:
        print(msg, file=sys.stderr)
    spec = load_spec(args.spec)
    check_spec(spec)
    out = Path(args.out)
    if out.suffix.lower() not in (".npz", ".bvh"):
        raise KirinError(f"The output {out} must end in .npz (Kirin clip) or .bvh.")
    check_writable(out, args.overwrite, make_parents=True)
    clip = direct(Generator(args.model), spec, base=Path(args.spec).parent, say=say)
    save_clip(clip, out, args.overwrite)
    say(f"kirin direct: wrote {out} ({clip.num_frames / clip.fps:.1f} s).")
    return 0


__all__ = ["MAX_TOTAL_SECONDS", "OVERLAP", "REDO_EASE", "SPEC_KINDS", "check_marks", "check_spec", "cli_direct",
           "direct", "inbetween_features", "join_features", "join_mask", "load_spec", "marks_features",
           "check_marks_reachable", "marks_projection", "path_features", "redo_features", "root_track",
           "sequence_features"]
