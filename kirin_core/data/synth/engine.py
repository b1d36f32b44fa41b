"""The synthesiser: a program of segments → a MotionClip at 20 fps on a given skeleton (seeded, deterministic).

Order of work: pose channels from the keyframes of every segment (continuity: each segment starts from the state the
previous one left) → root trajectory and gait phases (:mod:`.trajectory`, at the individual's stride rate,
:mod:`.individual`) → the gait's trunk motion (height bob, pitch/roll, spine flexion scaled by the kind's back, lean
into turns), the head nod, the stride-driven tail and the ears → trunk/neck/head/tail rotations with secondary
motion (:mod:`.body`) → foot plan (:mod:`.footsteps`) → the root lowered where a stance foot would be out of reach → leg IK (:mod:`.ik`)
blended with posed legs → the root raised where anything would go below the ground (or lowered to rest the body on
it while lying) → IK again. The clip is synthesised with one second of lead-in and lead-out and cropped, so it may
start and end mid-stride like a clip cut from a video.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...body.kinematics import forward_kinematics
from ...body.legs import FORE, LEG_CHAIN_INDEX
from ...body.rotations import matrix_to_quat, quat_slerp, quat_to_matrix
from ...body.skeleton import JOINT_INDEX, NUM_JOINTS
from ..synth import behaviours as beh
from .channels import CH, NUM_CHANNELS, interpolate_keys, leg_channel, neutral, smoothstep
from .footsteps import _runs, gait_stance, plan_feet
from .gaits import GAITS
from .ik import _rx, _ry, parent_pitch, solve_leg
from .individual import ASYMMETRICAL, Individual, back_kind
from .morphology import Morphology, morphology
from .program import Segment, normalise
from .rhythm import stride_rhythm
from .trajectory import _smooth, plan
from ...motion.clip import MotionClip

FPS = 20.0
PAD_SECONDS = 1.0
_PARENT = {0: JOINT_INDEX["spine3"], 1: JOINT_INDEX["spine3"], 2: 0, 3: 0}
HEEL_FOLLOW = 0.8                                     # how far c turns with the leg line when the paw is behind
SWING_FOLD = np.array([1.1, 1.1, 0.5, 0.5])          # distal bone's backward fold at mid-swing (rad)


@dataclass
class SynthResult:
    clip: MotionClip
    segments: list[dict]                      # executed segments: name, kind, start, end (s, clip time), params
    planted: np.ndarray                       # (4, T) planned stance of each foot
    targets: np.ndarray                       # (4, T, 3) planned paw positions
    info: dict = field(default_factory=dict)


def _leg_posed(ch: np.ndarray, leg: int, times: np.ndarray) -> np.ndarray:
    a0 = ch[:, leg_channel(leg, "a0")]
    if leg >= 2:
        a0 = a0 + ch[:, CH["scratch"]] * 0.35 * np.sin(2 * np.pi * 5.0 * times) * ch[:, leg_channel(leg, "w")]
    rot = np.empty((len(times), 4, 3, 3))
    rot[:, 0] = _ry(ch[:, leg_channel(leg, "abd")]) @ _rx(a0)
    rot[:, 1] = _rx(ch[:, leg_channel(leg, "a1")])
    rot[:, 2] = _rx(ch[:, leg_channel(leg, "a2")])
    rot[:, 3] = np.eye(3)
    return rot


HEEL_RELEASE = 0.4                                   # of a swing: the heel lift eases out over its first 40 %


def heel_follow(planted: np.ndarray, follow: np.ndarray) -> np.ndarray:
    """(T,) fraction by which a leg's distal bone turns with the leg line (:func:`.ik.solve_leg`'s ``follow``):
    ``follow`` in stance; in a swing it eases from the lift-off frame's value to 0 over the swing's first
    :data:`HEEL_RELEASE`, so the pushed-off heel folds forward smoothly instead of snapping back at lift-off (a
    snap of φ made the two-link solve above it swing the upper arm up to 64° in one 20-fps frame)."""
    out = np.where(planted, follow, 0.0).astype(np.float64)
    for a, b in _runs(~np.asarray(planted, bool)):
        if a == 0:
            continue
        u = (np.arange(a, b) - a + 1) / (b - a + 1)
        out[a:b] = follow[a - 1] * (1.0 - smoothstep(np.clip(u / HEEL_RELEASE, 0.0, 1.0)))
    return out


def _solve_legs(rot: np.ndarray, rest: np.ndarray, root_t: np.ndarray, targets: np.ndarray, planted: np.ndarray,
                phi_world: np.ndarray, posed: list[np.ndarray], wpose: np.ndarray,
                follow: np.ndarray | None = None) -> np.ndarray:
    """Fill the leg rotations of ``rot`` in place (IK blended with the posed legs); returns (4, N) residuals."""
    g_rot, g_pos = forward_kinematics(rot, rest, root_t)
    res = np.zeros(targets.shape[:2])
    for leg in range(4):
        chain = LEG_CHAIN_INDEX[leg]
        gp = g_rot[:, _PARENT[leg]]
        phi = phi_world[leg] - parent_pitch(gp)
        f = np.full(len(phi), HEEL_FOLLOW) if follow is None else follow[leg]
        ik_rot, res[leg] = solve_leg(rest[chain], gp, g_pos[:, chain[0]], targets[leg], phi,
                                     follow=heel_follow(planted[leg], f))
        w = wpose[leg]
        if np.any(w > 0):
            q = quat_slerp(matrix_to_quat(ik_rot), matrix_to_quat(posed[leg]), w[:, None])
            ik_rot = quat_to_matrix(q)
        rot[:, chain] = ik_rot
    return res


class _LegPlane:
    """A leg's paw target in the leg's plane as :func:`.ik.solve_leg` sees it (heading frame; trunk pitch ignored):
    ``y`` backward and ``plane_z`` (< 0) downward after the top joint's roll took up the sideways offset."""

    def __init__(self, chain: np.ndarray, top: np.ndarray, target: np.ndarray, yaw: np.ndarray):
        a, b, c = np.diff(chain, axis=0)
        self.c = c
        self.x_rest = float(a[0] + b[0] + c[0])
        lu, lv = float(np.hypot(a[1], a[2])), float(np.hypot(b[1], b[2]))
        self.reach, self.fold_min = lu + lv, abs(lu - lv) + 0.03 * (lu + lv)
        rel = target - top
        cs, sn = np.cos(yaw), np.sin(yaw)
        self.lat = cs * rel[:, 0] + sn * rel[:, 1]
        self.y = -sn * rel[:, 0] + cs * rel[:, 1]
        self.z = rel[:, 2]
        self.plane_z = -np.sqrt(np.maximum(self.lat ** 2 + self.z ** 2 - self.x_rest ** 2, 1e-12))
        line_rest = np.arctan2(a[2] + b[2] + c[2], a[1] + b[1] + c[1])
        self.swing = np.pi - np.mod(np.pi - (np.arctan2(self.plane_z, self.y) - line_rest), 2 * np.pi)

    def c_at(self, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bone c turned by φ (Rx sense) in the plane: its (y, z)."""
        return (np.cos(phi) * self.c[1] - np.sin(phi) * self.c[2], np.sin(phi) * self.c[1] + np.cos(phi) * self.c[2])


def _max_filter(x: np.ndarray, k: int) -> np.ndarray:
    pad = np.pad(x, k, mode="edge")
    return np.max(np.stack([pad[i:i + len(x)] for i in range(2 * k + 1)]), axis=0)


def synthesize(program, rest_joints: np.ndarray, category: str = "", seed: int = 0, fps: float = FPS,
               beta: np.ndarray | None = None, name: str = "") -> SynthResult:
    """Synthesise one clip from a program (Segments, dicts or (name, seconds) pairs) on ``rest_joints``."""
    segs: list[Segment] = normalise(program)
    morph: Morphology = morphology(rest_joints)
    rng = np.random.default_rng(seed)
    rest = morph.rest_joints
    bl, leg_len = morph.body_length, morph.leg_length
    durations = np.array([s.duration for s in segs])
    starts = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
    total = float(durations.sum())
    n_clip = max(2, int(round(total * fps)) + 1)
    pad = int(round(PAD_SECONDS * fps))
    times = (np.arange(n_clip + 2 * pad) - pad) / fps
    seg_index = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, len(segs) - 1)
    n = len(times)

    # 1. pose channels, segment by segment from the previous state; forward travel accumulated.
    ch = np.zeros((n, NUM_CHANNELS))
    state = neutral()
    facts: list[dict] = []
    fwd = np.zeros(n)
    fwd_base = 0.0
    for i, s in enumerate(segs):
        m = seg_index == i
        if s.is_gait:                      # (a behaviour done in a gait, a stalk, keys its own posture)
            keys, f = beh.locomotion_keys(s.duration), {}
        else:
            keys, f = beh.behaviour_keys(s.name, s.duration, rng, morph)
        facts.append(f)
        state = state.copy()
        state[CH["fwd"]] = 0.0
        ch[m] = interpolate_keys(state, keys, times[m] - starts[i])
        fwd[m] = fwd_base + ch[m, CH["fwd"]] * bl
        state = interpolate_keys(state, keys, np.array([s.duration]))[0]
        fwd_base += state[CH["fwd"]] * bl

    # 2. trajectory (the individual's stride rate; its back, head and tail below)
    ind = Individual.draw(seed)
    back = back_kind(category)
    traj = plan(segs, morph, fps, times, seg_index, starts, fwd, freq_scale=ind.stride_rate)
    gw = traj.gait_w
    names = list(GAITS)
    gval = lambda attr: gw @ np.array([getattr(GAITS[k], attr) for k in names], dtype=np.float64)  # noqa: E731
    vmin = np.array([np.sqrt(GAITS[k].froude[0] * 9.81 * leg_len) for k in names]) @ gw.T
    amp = np.where(traj.loco, np.clip(np.abs(traj.speed) / np.maximum(vmin, 1e-6), 0.0, 1.0), 0.0)
    amp = _smooth(amp, fps, 0.2)
    harm = gval("bob_harmonic")
    cyc = 2 * np.pi * traj.phase
    mid_lh = traj.offsets[:, 2] + 0.5 * traj.duty
    bob = -gval("bob") * leg_len * amp * np.cos(harm * (cyc - 2 * np.pi * mid_lh))
    asym = gw @ np.array([k in ASYMMETRICAL for k in names], dtype=np.float64)
    lateral = gw[:, names.index("walk")] + gw[:, names.index("pace")]
    # the spine's flexion and side bending, the head nod and the tail swing, driven by the stride (the one formula
    # the run-time layer tops generated motion up to, kirin_core.motion.body_rhythm); nod and tail are added after
    # the lagging springs in compose
    rr = stride_rhythm(cyc - 2 * np.pi * mid_lh, cyc - 2 * np.pi * traj.offsets[:, 2], amp, harm, gval("spine_flex"),
                       gval("tail_swing"), asym, lateral, back, ind)
    ch[:, CH["spine_pitch"]] += rr["spine_pitch"]
    ch[:, CH["pitch"]] += rr["pitch"]
    ch[:, CH["roll"]] += rr["roll"]
    ch[:, CH["spine_yaw"]] += rr["spine_yaw"]
    # ears: laid back with speed in a run, and a flick now and then (each ear on its own, a few per 10 s)
    ears = np.zeros((n, 2))
    ears += (0.5 * asym * amp)[:, None]
    ear_rng = np.random.default_rng([int(seed) & 0x7FFFFFFF, 0xEA5])
    for side in range(2):
        for t0 in ear_rng.uniform(times[0], times[-1], size=ear_rng.poisson(0.35 * (times[-1] - times[0]))):
            ears[:, side] += 0.45 * np.exp(-0.5 * ((times - t0) / 0.06) ** 2)
    rhythm = {"neck_pitch": rr["neck_pitch"], "tail_pitch": rr["tail_pitch"], "tail_yaw": rr["tail_yaw"],
              "ears": ears}
    ch[:, CH["spine_yaw"]] += np.clip(0.12 * traj.yaw_rate, -0.35, 0.35)
    lean = np.arctan(np.clip(traj.speed * traj.yaw_rate / 9.81, -0.6, 0.6))
    ch[:, CH["roll"]] += 0.5 * lean
    ch[:, CH["head_pitch"]] -= 0.5 * (ch[:, CH["pitch"]] - _smooth(ch[:, CH["pitch"]], fps, 0.5)) * traj.loco

    # 3. root and trunk
    root_t = np.zeros((n, 3))
    root_t[:, :2] = traj.xy
    root_t[:, 2] = ch[:, CH["dz"]] * morph.hip_height + bob
    vert_acc = np.gradient(np.gradient(root_t[:, 2], 1 / fps), 1 / fps)
    rot = beh_rot = None
    from .body import compose, tail_droop
    rot = compose(ch, traj.yaw, times, fps, traj.yaw_rate, vert_acc, rhythm, tail_droop(rest))

    # 4. feet
    stance = gait_stance(traj.phase, traj.offsets, traj.duty)
    wpose = np.stack([np.clip(ch[:, leg_channel(k, "w")], 0.0, 1.0) for k in range(4)])
    step_h = gval("step_height") * leg_len * np.maximum(amp, 0.4)
    targets, planted = plan_feet(morph, traj.xy, traj.yaw, traj.loco, stance, wpose >= 0.5, step_h)
    phi_world = np.stack([ch[:, leg_channel(k, "phi")] for k in range(4)])
    for leg in range(4):
        for a, b in _runs(~planted[leg]):
            u = (np.arange(a, b) - a + 1) / (b - a + 1)
            phi_world[leg, a:b] += SWING_FOLD[leg] * np.sin(np.pi * u) * (1 - wpose[leg, a:b])
    posed = [_leg_posed(ch, k, times) for k in range(4)]

    # 5. lower the root where a planted paw is out of reach; fit swing folds and heel lifts to the leg's reach
    # The IK gives the distal bone c its prescribed pitch φ and solves only a + b (in the leg's plane, after the
    # top joint's roll) for the rest, so what must be in reach is the wrist/hock (the paw target less c), not the
    # paw: on a leg whose c is a long, near-horizontal paw (a racoon's) the paw's own distance to the shoulder would
    # promise a reach the leg does not have, the planted paw would slide off its anchor at touch-down and lift-off,
    # and the footfalls would come out shortened and shifted.
    g_rot, g_pos = forward_kinematics(rot, rest, root_t)
    drop = np.zeros(n)
    for leg in range(4):
        top = g_pos[:, LEG_CHAIN_INDEX[leg, 0]]
        g = _LegPlane(rest[LEG_CHAIN_INDEX[leg]], top, targets[leg], traj.yaw)
        cy_, cz_ = g.c_at(phi_world[leg] + HEEL_FOLLOW * np.maximum(g.swing, 0.0))   # the IK's heel lift
        allowed_z = np.sqrt(np.maximum((0.97 * g.reach) ** 2 - (g.y - cy_) ** 2, 0.0)) - cz_
        allowed = np.sqrt(np.maximum(allowed_z ** 2 + g.x_rest ** 2 - g.lat ** 2, 0.0))
        need = -g.z - allowed
        drop = np.maximum(drop, np.where(planted[leg], need, 0.0))
    # The lowering follows the need closely (±1 frame, 0.1 s): the four legs' stance extremes come one after another,
    # so a wider maximum (±2 frames, 0.15 s) kept every gait at 83–86 % of standing height; a real animal's withers
    # barely drop (its scapula slides; SMAL's fore leg pivots at a fixed shoulder, so some lowering stays).
    drop = np.minimum(_max_filter(np.maximum(drop, 0.0), 1), 0.5 * morph.hip_height)
    drop = np.maximum(_smooth(drop, fps, 0.1), drop)
    root_t[:, 2] -= drop
    # A swing paw folded back so far that its wrist/hock would come closer to the shoulder/hip than the folded
    # a + b can reach would be left short of its arc, below the ground: fold it less there.
    follow = np.full((4, n), HEEL_FOLLOW)
    for leg in range(4):
        swing_f = ~planted[leg]
        top = g_pos[:, LEG_CHAIN_INDEX[leg, 0]] - np.stack([np.zeros(n), np.zeros(n), drop], axis=-1)
        g = _LegPlane(rest[LEG_CHAIN_INDEX[leg]], top, targets[leg], traj.yaw)
        base = ch[:, leg_channel(leg, "phi")]
        fold = phi_world[leg] - base
        best = np.zeros(n)
        for k in np.linspace(0.0, 1.0, 11):                             # the largest fold that stays reachable
            cy_, cz_ = g.c_at(base + k * fold)
            ok = np.hypot(g.y - cy_, g.plane_z - cz_) >= g.fold_min
            best = np.where(ok, k, best)
        phi_world[leg] = np.where(swing_f, base + best * fold, phi_world[leg])
        # A planted paw behind the hip/shoulder lifts its heel (c turns with the leg line) only as far as the leg
        # can still fold: on a near-horizontal paw the turn brings the wrist up toward a lowered shoulder.
        best_f = np.zeros(n)
        for k in np.linspace(0.0, HEEL_FOLLOW, 9):
            cy_, cz_ = g.c_at(phi_world[leg] + k * np.maximum(g.swing, 0.0))
            best_f = np.where(np.hypot(g.y - cy_, g.plane_z - cz_) >= g.fold_min, k, best_f)
        follow[leg] = np.where(traj.loco, best_f, 0.0)   # a heel lifts to push off in a stride, not in a sit
        # Where even the unfolded leg cannot bend that short (a low-slung body over a high step), lower the arc.
        cy_, cz_ = g.c_at(phi_world[leg])
        short = swing_f & (np.hypot(g.y - cy_, g.plane_z - cz_) < g.fold_min)
        if short.any():
            z0 = max(float(morph.foot_rest[leg, 2]), 0.0)
            lift = targets[leg, :, 2] - z0
            best = np.zeros(n)
            for k in np.linspace(0.0, 1.0, 11):
                tk = targets[leg].copy()
                tk[:, 2] = z0 + k * lift
                gk = _LegPlane(rest[LEG_CHAIN_INDEX[leg]], top, tk, traj.yaw)
                best = np.where(np.hypot(gk.y - cy_, gk.plane_z - cz_) >= g.fold_min, k, best)
            targets[leg, :, 2] = np.where(short, z0 + best * lift, targets[leg, :, 2])
    _solve_legs(rot, rest, root_t, targets, planted, phi_world, posed, wpose, follow)

    # 6. ground: raise what is below it, lower a lying body onto it
    _, pos = forward_kinematics(rot, rest, root_t)
    floor = np.zeros(NUM_JOINTS)
    floor[LEG_CHAIN_INDEX[:, 3]] = np.maximum(morph.foot_rest[:, 2], 0.0)
    clearance = np.min(pos[..., 2] - floor, axis=1)                     # (N,) lowest point above its floor
    raise_ = np.maximum(-clearance, 0.0)
    lower = ch[:, CH["ground"]] * np.maximum(clearance - 0.004 * bl, 0.0)
    adj = _max_filter(raise_, 1) - lower
    adj = np.where(adj > 0, np.maximum(_smooth(adj, fps, 0.1), adj), adj)
    root_t[:, 2] += adj
    residual = _solve_legs(rot, rest, root_t, targets, planted, phi_world, posed, wpose, follow)
    _, pos = forward_kinematics(rot, rest, root_t)                      # a last raise for IK that fell short
    lift = np.maximum(-np.min(pos[..., 2] - floor, axis=1), 0.0)
    if np.any(lift > 0):
        root_t[:, 2] += np.maximum(_smooth(_max_filter(lift, 1), fps, 0.1), lift)

    # 7. crop
    sl = slice(pad, pad + n_clip)
    clip = MotionClip.from_matrices(fps, rot[sl], root_t[sl], rest, beta=beta, category=category,
                                    source="procedural", licence="CC0", name=name)
    executed = []
    for i, s in enumerate(segs):
        d = s.to_dict()
        d.update(kind="gait" if s.is_gait else "behaviour", start=float(starts[i]),
                 end=float(starts[i] + s.duration), **({"facts": facts[i]} if facts[i] else {}))
        executed.append(d)
    return SynthResult(clip=clip, segments=executed, planted=planted[:, sl], targets=targets[:, sl],
                       info={"ik_residual": residual[:, sl], "morphology": morph})
