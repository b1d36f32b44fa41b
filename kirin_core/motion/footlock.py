"""Foot locking: planted paws stay where they were put down, and no paw goes through the floor.

The last step of generation (``kirin generate``, the add-on's bake), in the spirit of Kovar, Schreiner & Gleicher,
"Footskate cleanup for motion capture editing" (SCA 2002): the contacts say when each paw is planted; every contact
run gets one ground target (the paw's mean ground position over the run, at its rest height — the rest pose stands on
z = 0); the root is first moved up or down (smoothly) so that the planted paws touch on average — its path over the
ground is left as generated — then each leg's three joints are turned by damped least squares so the paw reaches its
target. Targets fade in and out over a few frames around each run, so swings stay as generated. Nothing goes through
the floor: the root is raised where any joint but the paws and the tail beyond its root would be below it, the leg IK
goes for the nearest point in the leg's reach, keeps each leg's best iterate (a joint under the floor counting against
it) and lifts a paw still under onto it, a planted paw is turned level (its sole on the floor, not only its
joint), and a tail that would reach under it is bent up onto it. Only the legs' (paws included) and the tail's local
rotations and the root translation change; bone lengths are untouched (FK is the one in
:mod:`kirin_core.body.kinematics`).
"""
from __future__ import annotations

import numpy as np

from ..body.kinematics import forward_kinematics
from ..body.legs import LEG_CHAIN_INDEX, PAWS, chain_lengths
from ..body.rotations import axis_angle_to_matrix, matrix_to_quat, quat_to_matrix, rotation_between
from ..body.skeleton import JOINT_NAMES, PARENTS
from ..errors import KirinError
from .clip import MotionClip
from .features import contact_runs, foot_contacts
from .resample import interpolate_arrays

FOOT_IDS: tuple[int, ...] = tuple(int(j) for j in PAWS)


# The three joints above each paw whose rotations move it (shoulder/hip … fetlock), in FOOT_JOINTS order.
LEG_CHAINS: tuple[tuple[int, int, int], ...] = tuple(tuple(int(j) for j in chain[:3]) for chain in LEG_CHAIN_INDEX)
# The tail's joints, root to tip; and the joints the root is raised for when they are under the floor: all but the
# paws (their targets keep them on it) and the tail beyond its first joint (bent up instead).
TAIL_IDS: tuple[int, ...] = tuple(i for i, n in enumerate(JOINT_NAMES) if n.startswith("Tail"))
BODY_IDS: tuple[int, ...] = tuple(i for i in range(len(JOINT_NAMES)) if i not in set(FOOT_IDS) | set(TAIL_IDS[1:]))


# In the leg IK's choice of iterate, a leg joint 1 cm under the floor counts as a paw 4 cm off its goal.
UNDER_FLOOR_COST = 4.0


def _window_max(x: np.ndarray, half: int) -> np.ndarray:
    """(T,) running maximum over ±half frames."""
    pad = np.pad(np.asarray(x, np.float64), half, mode="edge")
    return np.lib.stride_tricks.sliding_window_view(pad, 2 * half + 1).max(axis=1)


def body_floor_lift(pos: np.ndarray, smoothing: float) -> np.ndarray:
    """(T,) how far to raise the root so that no BODY_IDS joint is below z = 0: the per-frame need, spread by a
    running maximum and a Gaussian of ``smoothing`` frames (so the body does not jolt), never below the need.
    Why: a generated lying cat had its pelvis 0.02–0.09 m under the floor (the guided x̂0 overshoots the data's
    lowest pelvis, 0.04 m for a lying cat), and no turning of the legs could put its shoulders back above it; a
    lying animal's forearms rest on the floor, and lowering the root for its paws pushed them under."""
    need = np.maximum(0.0, -np.asarray(pos)[:, list(BODY_IDS), 2].min(axis=1))
    if not need.any():
        return need
    half = max(int(np.ceil(2 * smoothing)), 1)
    return np.maximum(_smooth(_window_max(need, half)[:, None], smoothing)[:, 0], need)


def _tail_above_floor(rot: np.ndarray, rest: np.ndarray, trans: np.ndarray) -> np.ndarray:
    """Local rotations with each tail joint turned up, root to tip, where its child would be below z = 0 (the
    child brought onto the floor, the bone's heading and length kept)."""
    g_rot, g_pos = forward_kinematics(rot, rest, trans)
    if g_pos[:, list(TAIL_IDS[1:]), 2].min() >= 0.0:                       # the usual case: nothing to do
        return rot
    rot = rot.copy()
    for n, (k, child) in enumerate(zip(TAIL_IDS[:-1], TAIL_IDS[1:])):
        if n:                                                               # the joints above have turned
            g_rot, g_pos = forward_kinematics(rot, rest, trans)
        low = g_pos[:, child, 2] < 0.0
        if not low.any():
            continue
        b = g_pos[low, child] - g_pos[low, k]
        length = np.linalg.norm(b, axis=-1)
        z = np.clip(-g_pos[low, k, 2], -length, length)
        flat = np.linalg.norm(b[:, :2], axis=-1)
        scale = np.sqrt(np.maximum(length ** 2 - z ** 2, 0.0)) / np.maximum(flat, 1e-12)
        want = np.concatenate([b[:, :2] * scale[:, None], z[:, None]], axis=1)
        d_rot = rotation_between(b, want)
        g_parent = g_rot[low, PARENTS[k]]
        rot[low, k] = np.swapaxes(g_parent, 1, 2) @ d_rot @ g_parent @ rot[low, k]
    return rot


def _smooth(x: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing along axis 0 (edges padded by repetition)."""
    if sigma <= 0 or len(x) < 2:
        return x
    r = int(np.ceil(3 * sigma))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    pad = np.concatenate([np.repeat(x[:1], r, 0), x, np.repeat(x[-1:], r, 0)], 0)
    return np.stack([np.convolve(pad[:, i], k, mode="valid") for i in range(x.shape[1])], 1)


def _split_by_travel(xy: np.ndarray, a: int, b: int, reach: float) -> list[tuple[int, int]]:
    """Split the contact run [a, b) where the paw (as generated) has moved more than ``reach`` from where the current
    piece began: one ground target cannot hold a paw the body has carried out of the leg's reach."""
    out, start = [], a
    for i in range(a + 1, b):
        if np.linalg.norm(xy[i] - xy[start]) > reach:
            out.append((start, i))
            start = i
    out.append((start, b))
    return out


def lock_offsets(feet: np.ndarray, contacts: np.ndarray, ground: np.ndarray, blend: int = 3, min_run: int = 2,
                 reach: float = np.inf, ease: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """How far to move each paw, (T, 4, 3), and where it is planted, (T, 4) bool, from paw positions (T, 4, 3),
    contacts (T, 4) and each paw's ground height (4,).

    Each contact run gets one target (the paw's mean ground position over the run, at its ground height); inside the
    run the paw goes exactly there; for ``blend`` frames either side the run's edge correction fades out linearly, so
    a swing keeps its shape and is only shifted near its ends. With ``ease`` the paw is instead drawn toward the target
    by a smoothstep weight over those frames, so it leaves and reaches its plant slowly, as a real paw rolls off and
    onto the ground (a generated paw path slides through its stance: shifting it made the paw jump on lift-off — on
    24 generated locomotion samples the first frame after a plant moved 0.87 body lengths/s against 0.001 in the data).
    A run shorter than ``min_run`` frames is ignored; a run over which the paw travels more than ``reach`` is locked
    piecewise, the paw moving from one piece's target to the next over ``blend`` frames either side of the split."""
    t_len = feet.shape[0]
    offset = np.zeros_like(feet)
    strength = np.zeros((t_len, 4))
    planted = np.zeros((t_len, 4), bool)
    for f in range(4):
        runs = contact_runs(contacts[:, f] > 0.5)
        pieces = [p for a, b in runs for p in _split_by_travel(feet[:, f, :2], a, b, reach)]
        held_end: dict[int, np.ndarray] = {}             # where a kept piece ends → its ground target
        for a, b in pieces:
            if b - a < min_run:
                continue
            goal = np.array([*feet[a:b, f, :2].mean(0), ground[f]])
            offset[a:b, f] = goal - feet[a:b, f]
            strength[a:b, f] = 1.0
            planted[a:b, f] = True
            # a run split by travel: the paw goes from the piece before's target to this one over `blend` frames
            # either side of the split, not in one frame (a sitting dog's hind paws jumped 0.2 bl between frames)
            if a in held_end:
                prev = held_end.pop(a)
                lo, hi = max(a - blend, 0), min(a + blend, b)
                w = (np.arange(lo, hi) - lo + 0.5) / max(hi - lo, 1)
                w = w * w * (3.0 - 2.0 * w)
                offset[lo:hi, f] = prev + w[:, None] * (goal - prev) - feet[lo:hi, f]
            held_end[b] = goal
            for i in range(max(a - blend, 0), min(b + blend, t_len)):
                if a <= i < b:
                    continue
                edge, gap = (a, a - i) if i < a else (b - 1, i - b + 1)
                ramp = 1.0 - gap / (blend + 1)
                if ramp > strength[i, f]:
                    if ease:
                        w = ramp * ramp * (3.0 - 2.0 * ramp)
                        offset[i, f] = w * (goal - feet[i, f])
                    else:
                        offset[i, f] = ramp * (goal - feet[edge, f])
                    strength[i, f] = ramp
    return offset, planted


def slide_plants(feet: np.ndarray, contacts: np.ndarray, ground: np.ndarray, low: float, min_len: int = 5,
                 gap: int = 2) -> np.ndarray:
    """(T, 4) bool: extra plants for paws dragged along the floor.

    A stretch of at least ``min_len`` frames where a paw is on the floor (below ``ground + low``) and not planted is a
    paw sliding over the ground: a real paw there would be stepping. Such a stretch is planted where the paw moves
    slowest over the ground (the local minima of its horizontal speed, one frame each, none within ``gap``
    frames of a plant already there), which is where a stance falls in the paw's own rhythm; the swing floor then
    lifts the paw between those plants. Why: in the generated pronk and transverse gallop the network carries the
    hind paws along the floor at the body's speed and says no contact (the shipped model's test-split pronk skated
    3.6 body lengths/s against the data's 0.33)."""
    t_len = feet.shape[0]
    out = np.zeros((t_len, 4), bool)
    if t_len < 3:
        return out
    speed = np.linalg.norm(np.gradient(feet[..., :2], axis=0), axis=-1)              # (T, 4) per frame
    free = (feet[..., 2] < ground[None, :] + low) & ~(np.asarray(contacts) > 0.5)
    for f in range(4):
        for a, b in contact_runs(free[:, f]):
            if b - a < max(min_len, 2):
                continue
            s = speed[a:b, f]
            k = np.arange(b - a)
            minima = (s <= np.concatenate([[np.inf], s[:-1]])) & (s < np.concatenate([s[1:], [np.inf]]))
            clear = ((k >= gap) | (a == 0)) & ((k < b - a - gap) | (b == t_len))   # not beside a plant
            out[a + np.nonzero(minima & clear)[0], f] = True
    return out


def swing_floor(feet: np.ndarray, planted: np.ndarray, ratio: float, cap: float, min_travel: float,
                longest: int = 30) -> np.ndarray:
    """(T, 4) least height above its ground each paw keeps while it swings: an arc ``h·sin(π s)^½`` over each swing
    between two planted runs (s from lift-off to touch-down), ``h = min(ratio · travel, cap)`` from the paw's
    horizontal travel over the swing; a clip that starts or ends mid-swing gets the arc's second or first half (its
    travel doubled). 0 while planted, for paws never planted, over swings that travel less than ``min_travel`` (a
    paw put down again where it was lifted need not clear anything) and over gaps longer than ``longest`` frames (not
    a swing: the paw is up for another reason).

    Why: a generated swing often skims the floor (a quarter of the shipped model's locomotion swings peak below 0.0065
    body lengths against ≥ 0.024 in 95 % of the data's), which reads as a dragged paw; in the data the peak is ≥ 0.04
    of the swing's travel in 95 % of moving swings."""
    t_len = feet.shape[0]
    floor = np.zeros((t_len, 4))
    for f in range(4):
        runs = contact_runs(planted[:, f])
        if not runs:
            continue
        gaps = [(b0, a1, 0.0, 1.0, 1.0) for (_, b0), (a1, _) in zip(runs[:-1], runs[1:])]
        if runs[0][0] > 0:                                  # the clip opens mid-swing: the arc's second half
            gaps.append((0, runs[0][0], 0.5, 1.0, 2.0))
        if runs[-1][1] < t_len:                             # it ends mid-swing: the first half
            gaps.append((runs[-1][1], t_len, 0.0, 0.5, 2.0))
        for a, b, s0, s1, scale in gaps:
            if not 0 < b - a <= longest:
                continue
            travel = scale * float(np.linalg.norm(feet[min(b, t_len - 1), f, :2] - feet[max(a - 1, 0), f, :2]))
            if travel < min_travel:
                continue
            s = s0 + (s1 - s0) * (np.arange(a, b) - a + 1) / (b - a + 1)
            floor[a:b, f] = min(ratio * travel, cap) * np.sqrt(np.clip(np.sin(np.pi * s), 0.0, None))
    return floor


def _within_reach(rot: np.ndarray, rest: np.ndarray, trans: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Paw goals (T, 4, 3) no farther from the top of their leg (shoulder or hip) than the leg's length, drawn in
    along the line to it. Out of reach, the damped steps oscillate and the iterate kept changes from frame to frame:
    on a generated lying dog, whose front paw goals lay 0.2 m ahead of paws on straight legs, the wrist snapped 60° in
    one frame and back. The full length, not less: the spoiled walk of tests/test_footlock.py skates 0.087 bl/s
    unclamped, 0.090 drawn in to the length and 0.100 to 0.97 of it (straight stance legs fall short of their plants)."""
    top = forward_kinematics(rot, rest, trans)[1][:, [chain[0] for chain in LEG_CHAINS]]     # (T, 4, 3)
    d = goal - top
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    return top + d * np.minimum(1.0, chain_lengths(rest)[:, None] / np.maximum(n, 1e-9))


def _solve_legs(rot: np.ndarray, rest: np.ndarray, trans: np.ndarray, goal: np.ndarray, iters: int,
                damping: float) -> np.ndarray:
    """Damped least-squares IK of the four legs toward per-frame paw goals (T, 4, 3), each step also lifting a knee
    or hock that is under the floor (a second task in the same solve); returns new local rotations.

    Each leg keeps, per frame, the iterate whose paw came closest to its goal (the start included), counting as
    distance too UNDER_FLOOR_COST × how far its joints went under the floor: where a goal is out of reach the full DLS steps oscillate
    and can end farther away than they began (on a generated lying cat, whose paw goals lay up to 0.5 m from paws
    on legs 0.3 m long, the last iterate was 0.9 m off and 0.4 m below the floor), and a lying animal's forearm,
    flat on the floor, was pushed under it to reach a paw target a centimetre off."""
    rot = rot.copy()
    aim = _within_reach(rot, rest, trans, goal)            # what the steps go for; the iterate kept is judged on goal
    best_err = np.full((rot.shape[0], len(LEG_CHAINS)), np.inf)
    best = np.stack([rot[:, list(chain)] for chain in LEG_CHAINS], axis=1)            # (T, 4, 3, 3, 3)
    joints = [list(chain[1:]) for chain in LEG_CHAINS]                                # the joints that move
    for it in range(iters + 1):
        g_rot, g_pos = forward_kinematics(rot, rest, trans)
        dist = np.linalg.norm(goal - g_pos[:, list(FOOT_IDS)], axis=-1)              # (T, 4)
        dist += UNDER_FLOOR_COST * np.stack([np.maximum(-g_pos[:, j, 2], 0.0).sum(axis=1) for j in joints], axis=1)
        better = dist < best_err
        best_err = np.where(better, dist, best_err)
        for f, chain in enumerate(LEG_CHAINS):
            best[better[:, f], f] = rot[better[:, f]][:, list(chain)]
        if it == iters:
            break
        for f, chain in enumerate(LEG_CHAINS):
            paw = g_pos[:, FOOT_IDS[f]]
            # task rows: the paw to its goal (3), and the knee and hock up onto the floor where they are under it
            # (a sitting dog's folded hind leg: reaching the paw alone left its hock 2–4 % of a body length under)
            err = np.zeros((len(paw), 5))
            err[:, :3] = aim[:, f] - paw
            err[:, 3:] = np.maximum(-g_pos[:, list(chain[1:]), 2], 0.0)
            # d p / d (world axis-angle at joint k) = −[p − p_k]×  →  J = [−[r_1]×, −[r_2]×, −[r_3]×]
            jac = np.zeros((len(paw), 5, 9))
            for c, k in enumerate(chain):
                r = paw - g_pos[:, k]
                z = np.zeros_like(r[:, 0])
                jac[:, :3, 3 * c:3 * c + 3] = np.stack([np.stack([z, r[:, 2], -r[:, 1]], -1),
                                                         np.stack([-r[:, 2], z, r[:, 0]], -1),
                                                         np.stack([r[:, 1], -r[:, 0], z], -1)], 1)
                for row, j in enumerate(chain[1:]):
                    if c <= row:                                  # joint k lies above joint j in the chain
                        rj = g_pos[:, j] - g_pos[:, k]
                        jac[:, 3 + row, 3 * c:3 * c + 3] = np.stack([rj[:, 1], -rj[:, 0], z], -1) * \
                            (err[:, 3 + row] > 0)[:, None]
            jjt = jac @ np.swapaxes(jac, 1, 2) + damping ** 2 * np.eye(5)
            delta = np.einsum("tak,ta->tk", jac, np.linalg.solve(jjt, err[..., None])[..., 0])   # (T, 9)
            for c, k in enumerate(chain):
                g_parent = g_rot[:, PARENTS[k]]
                d_rot = axis_angle_to_matrix(delta[:, 3 * c:3 * c + 3])
                rot[:, k] = np.swapaxes(g_parent, 1, 2) @ d_rot @ g_parent @ rot[:, k]
    for f, chain in enumerate(LEG_CHAINS):
        rot[:, list(chain)] = best[:, f]
    return rot


def _level_planted_paws(rot: np.ndarray, rest: np.ndarray, trans: np.ndarray, planted: np.ndarray) -> np.ndarray:
    """Local rotations whose planted paws lie level: on the frames where a paw is planted its world rotation loses
    its tilt (keeps only its turn about the vertical, the rest pose's paws being level); swinging paws keep their
    drawn rotation. Why: the IK bends the leg above a planted paw and the paw turns with it; a generated dog gallop's
    planted fore paw stood tilted 13° on average, up to 33° (our data's walks and trots: under 3°, gallops under
    19°), and its pad went 1.3 % of the animal's height into the floor at 24 fps. The paws end their chains, so no
    joint moves. (Fading the levelling over the lock's blend frames either side halves the paw's largest turn from
    one frame to the next in that gallop, 86 → 43°, against 86° as drawn, but lifts a synthesised gallop's lowest point
    in its last second 1.1 % of its height above its first, which ``tests/test_rig_floor.py`` reads as drift.)"""
    planted = np.asarray(planted, bool)
    if not planted.any():
        return rot
    rot = rot.copy()
    g_rot, _ = forward_kinematics(rot, rest, trans)
    for f, paw in enumerate(FOOT_IDS):
        use = planted[:, f]
        if not use.any():
            continue
        q = matrix_to_quat(g_rot[use, paw])
        turn = q * np.array([1.0, 0.0, 0.0, 1.0])                   # the twist about world z (w, x, y, z order)
        norm = np.linalg.norm(turn, axis=-1, keepdims=True)
        turn = np.where(norm > 1e-9, turn / np.maximum(norm, 1e-12), np.array([1.0, 0.0, 0.0, 0.0]))
        rot[use, paw] = np.swapaxes(g_rot[use, PARENTS[paw]], -1, -2) @ quat_to_matrix(turn)
    return rot


# How a clip that carries its plants (a generated motion: the network's contacts and paw targets) is locked, on
# whatever skeleton it is put on (MODEL_CARD, "Sampler and decoding settings: why"):
SWING_CLEARANCE = 0.05    # least swing height of a paw, fraction of the swing's travel (the data's 10th percentile)
SLIDE_LOW = 0.01          # body lengths: a paw this near its ground, unplanted 5+ frames, is stepped, not dragged
REACH = 0.3               # body lengths a planted paw may be carried before it is put down afresh
# lock_offsets' settings for said contacts: one-frame plants count (a fast gallop's stance lasts a frame or two at
# 20 fps) and plants ease on and off (also the settings a user rig's toes are planted with, retarget.clip_onto_rig)
CARRIED_OFFSETS = {"min_run": 1, "ease": True}


BETWEEN = (0.2, 0.4, 0.5, 0.6, 0.8)    # where between two frames a paw's played-back height is read
BETWEEN_PASSES = 3


def between_frame_lows(rot: np.ndarray, rest: np.ndarray, trans: np.ndarray) -> np.ndarray:
    """(T − 1, 4) each paw's lowest height between frames t and t + 1 as the motion plays back (local rotations
    slerped, the root linear: :func:`kirin_core.motion.resample.interpolate_arrays`)."""
    quats = matrix_to_quat(rot)
    steps = np.arange(len(rot) - 1, dtype=np.float64)
    lows = np.full((len(steps), 4), np.inf)
    for u in BETWEEN:
        q, tr = interpolate_arrays(quats, trans, steps + u)
        lows = np.minimum(lows, forward_kinematics(quat_to_matrix(q), rest, tr)[1][:, list(FOOT_IDS), 2])
    return lows


def _clear_between_frames(rot: np.ndarray, rest: np.ndarray, trans: np.ndarray, ground: np.ndarray,
                          planted: np.ndarray, iters: int, damping: float, tolerance: float) -> np.ndarray:
    """Local rotations whose swinging paws clear the floor between frames as well as on them: where a paw's arc
    between two frames dips under its ground, its goal at each of those frames that is not planted is raised by the
    dip (twice it beside a plant, which cannot rise) and the legs solved again, a few passes. Why: a 20-fps generated
    gallop, locked on its frames, dipped 3–5 % of a body length under the floor between them (read at 100 fps)."""
    if len(rot) < 2:
        return rot
    free = ~np.asarray(planted, bool)
    for _ in range(BETWEEN_PASSES):
        dip = np.maximum(ground[None, :] - between_frame_lows(rot, rest, trans), 0.0)          # (T − 1, 4)
        if dip.max() <= tolerance:
            break
        both = free[:-1] & free[1:]
        lift = np.zeros(free.shape)
        lift[:-1] = np.maximum(lift[:-1], np.where(both, dip, 2.0 * dip) * free[:-1])
        lift[1:] = np.maximum(lift[1:], np.where(both, dip, 2.0 * dip) * free[1:])
        if not lift.any():
            break
        paws = forward_kinematics(rot, rest, trans)[1][:, list(FOOT_IDS)]
        paws[..., 2] += lift
        rot = _solve_legs(rot, rest, trans, paws, iters=iters, damping=damping)
    return rot


def lock_carried(clip: MotionClip, contacts: np.ndarray, paw_targets: np.ndarray | None = None) -> MotionClip:
    """:func:`lock_feet` of a motion whose contacts were said, not measured (a generated one): with
    :data:`CARRIED_OFFSETS`, swings clearing the floor, and a paw dragged along the floor unplanted stepped."""
    return lock_feet(clip, contacts, paw_targets=paw_targets, clearance=SWING_CLEARANCE, slide_low=SLIDE_LOW,
                     **CARRIED_OFFSETS)


def lock_feet(clip: MotionClip, contacts: np.ndarray | None = None, blend: int = 3, iters: int = 6,
              root_smoothing: float = 2.0, reach: float = REACH, paw_targets: np.ndarray | None = None,
              target_smoothing: float = 1.0, clearance: float = 0.0, ease: bool = False,
              min_run: int = 2, slide_low: float = 0.0) -> MotionClip:
    """A copy of ``clip`` whose planted paws do not slide and whose paws stay above their rest height (the rest pose
    stands on the floor, wherever the skeleton's origin is).

    ``contacts`` (T, 4) in FOOT_JOINTS order (e.g. the denoiser's foot-contact block > 0.5); by default they are
    measured from the clip itself (the dataset's definition in :func:`kirin_core.motion.features.foot_contacts`).
    ``reach`` (body lengths): how far a planted paw may be carried before it is put down afresh. ``paw_targets``
    (T, 4, 3) world positions: where the paws should be outside contacts (a generated motion's joint-position block,
    which carries the paws' lift more faithfully than its rotations), smoothed in time by a Gaussian of
    ``target_smoothing`` frames (a generated block jitters from frame to frame: on 24 generated locomotion samples
    σ = 1 lowered the joint jitter 13.8 → 11.6 bl/s² and the skating 0.31 → 0.30 bl/s; σ = 2 blurred the plants,
    skating 0.70); by default the clip's own paws. ``slide_low`` > 0 (body lengths): a paw left on the floor (within
    that of its ground height, once the root has been moved) with no plant for several frames is stepped instead of
    dragged (:func:`slide_plants`)."""
    t_len = clip.num_frames
    if t_len < 2:
        return clip.copy()
    rest = clip.rest_joints
    bl = clip.body_length()
    rot = clip.rotation_matrices()
    trans = clip.root_translation.copy()
    _, pos = forward_kinematics(rot, rest, trans)
    if contacts is None:
        contacts = foot_contacts(pos, rest, clip.fps)
    contacts = np.asarray(contacts, np.float64)
    if contacts.shape != (t_len, 4):
        raise KirinError(f"Foot contacts must have shape ({t_len}, 4) for this clip; got {contacts.shape}.")
    ground = rest[list(FOOT_IDS), 2]                 # the rest pose stands: each paw's rest height is its floor
    feet = pos[:, list(FOOT_IDS)]
    follow = None
    if paw_targets is not None:
        follow = np.asarray(paw_targets, np.float64)
        if follow.shape != (t_len, 4, 3) or not np.isfinite(follow).all():
            raise KirinError(f"Paw targets must be finite with shape ({t_len}, 4, 3) for this clip.")
        follow = _smooth(follow.reshape(t_len, -1), target_smoothing).reshape(t_len, 4, 3)
        feet = follow
    _, planted = lock_offsets(feet, contacts, ground, blend=blend, reach=reach * bl, min_run=min_run)

    # 1. the root, vertically only: so that planted paws neither float nor sink on average (smoothed in time, so the
    #    body does not bob). Its path over the ground is the prompt's (speed, turns) and stays as generated.
    have = planted.any(1)
    if have.any():
        sink = np.where(planted, ground - feet[..., 2], 0.0).sum(1)[have] / planted.sum(1)[have]
        lift = np.interp(np.arange(t_len), np.nonzero(have)[0], sink)
        lift = _smooth(lift[:, None], root_smoothing)[:, 0]
        trans[:, 2] += lift
        _, pos = forward_kinematics(rot, rest, trans)
        if follow is None:
            feet = pos[:, list(FOOT_IDS)]
        else:                                         # the targets ride on the root
            feet = follow.copy()
            feet[..., 2] += lift[:, None]

    # 1b. the body above the floor (the paw targets stay where they are: planted paws stay on the ground)
    trans[:, 2] += body_floor_lift(forward_kinematics(rot, rest, trans)[1], root_smoothing)

    # 2. the legs: planted paws to their targets (faded in and out around each run); any paw below its ground height
    #    lifted onto it.
    if slide_low > 0:
        contacts = np.maximum(contacts, slide_plants(feet, contacts, ground, slide_low * bl))
    offset, planted = lock_offsets(feet, contacts, ground, blend=blend, reach=reach * bl, ease=ease,
                                   min_run=min_run)
    goal = feet + offset
    lowest = ground
    if clearance > 0:
        lowest = ground + swing_floor(goal, planted, clearance, 0.04 * bl, 0.05 * bl)
    goal[..., 2] = np.maximum(goal[..., 2], lowest)
    rot = _solve_legs(rot, rest, trans, goal, iters=iters, damping=0.05 * bl)
    # 2b. a paw still under the floor (its target out of the leg's reach, e.g. a generated crouch whose paw targets
    #     lie 0.3 m from paws on legs half that long) is lifted straight up onto it: a near, reachable goal; and
    #     a knee or hock the damped solve left under the floor (a sitting dog's folded hock, 0.2 % bl) gets the
    #     same second solve, its paw held where it is
    pos_now = forward_kinematics(rot, rest, trans)[1]
    paws = pos_now[:, list(FOOT_IDS)]
    upper = pos_now[:, [j for chain in LEG_CHAINS for j in chain[1:]], 2]
    if (paws[..., 2] < ground - 1e-4).any() or (upper < -1e-4 * bl).any():
        paws[..., 2] = np.maximum(paws[..., 2], ground)
        rot = _solve_legs(rot, rest, trans, paws, iters=iters, damping=0.05 * bl)
    # 2c. between the frames: played back (slerped), a fast swing sweeps its paw on an arc below the line between two
    #     frames' paws; a swinging paw whose arc dips under the floor is lifted at the frames on either side
    if clearance > 0:
        rot = _clear_between_frames(rot, rest, trans, ground, planted, iters, 0.05 * bl, 1e-3 * bl)
    # 2d. planted paws level on the floor (their soles, not only their joints)
    rot = _level_planted_paws(rot, rest, trans, planted)
    # 3. the tail above the floor
    rot = _tail_above_floor(rot, rest, trans)
    return MotionClip.from_matrices(clip.fps, rot, trans, rest, beta=clip.beta, captions=clip.captions,
                                    category=clip.category, source=clip.source, licence=clip.licence,
                                    name=clip.name)


__all__ = ["BETWEEN", "BETWEEN_PASSES", "BODY_IDS", "CARRIED_OFFSETS", "LEG_CHAINS", "REACH", "SLIDE_LOW",
           "SWING_CLEARANCE", "TAIL_IDS", "between_frame_lows", "body_floor_lift", "lock_carried",
           "lock_feet", "lock_offsets", "slide_plants",
           "swing_floor"]
