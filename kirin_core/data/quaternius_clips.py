"""Every animation of the seven shared Quaternius GLBs, retargeted onto Kirin's 35 joints as MotionClips (DESIGN.md §5.1).

Method (nothing is re-derived here: glTF reading is :mod:`kirin_core.gltf`, the asset frame, metres and THE bone map are
:mod:`kirin_core.data.quaternius`, the retargeter is :func:`kirin_core.motion.retarget.retarget_global_motion`, FK is
:mod:`kirin_core.body.kinematics`):

1. The glTF channels are sampled (the reader's linear/slerp/step interpolation between the keyframe times, 24 fps in
   the files) directly at our 20 fps frame times, and the node hierarchy gives every bone's world transform per frame,
   brought into Kirin's frame and metres with the same conversion :func:`~kirin_core.data.quaternius.load_asset` uses.
2. Each of our 35 rest joints (``quaternius.rest_joints``: bone heads, spine/tail polylines, paw and muzzle vertex
   centroids) is carried by one artist bone (:func:`carrier_bones`: the bone the bone map sends to that joint, or for the
   resampled spine/tail joints the artist bone whose segment holds the point, or the bone that deforms the paw or
   muzzle), so its animated position is that bone's world motion applied to its rest position. These 35 "virtual source
   joints" share our rest pose exactly, so onto the asset's own skeleton the shortest-arc alignment of the retargeter is
   the identity and the result reproduces the source's joint paths up to what our coarser tree cannot express (the
   shoulders and hips ride on the spine, the rig's shoulder bones are gone). Onto the template skeleton of the species'
   preset the same source goes through the rest-direction alignment and the leg-length scale.
   The alpaca's bind pose has its IK target bones (and the hoof pieces on their toe bones) off the ends of its leg
   chains, unlike the animations and the six other assets; :meth:`_AssetSource._consistent_ik_rest` moves them to
   their animated place first (its feet error was ~8 % of the leg length even standing, now < 0.5 % in Idle/Walk).
3. The clips are in place in the files (a treadmill). For the travelling clips (Walk, Gallop, Gallop_Jump) the body is
   moved forward at the speed of the stance feet's backward slide (median over the low, ground-touching frames), so the
   stance feet are planted on the ground in the result and the clip's root path says "forward".
4. Looped clips (Walk, Gallop, Idle, Idle_2, Idle_Headlow / Idle_2_HeadLow, Eating) are extended to a few cycles
   (:func:`loop_cycles`); when the file's last key is not the first pose again (the gallops end one key before the loop
   closes), the loop period is one key interval longer and the last key interpolates back to the first, so the joins
   are seamless. One-shot clips (Death, Jump_toIdle, Gallop_Jump, Attack*, HitReact*) are kept once.
5. Captions: six per clip, one per style of the paper's caption prompts, from a small table in this module keyed by
   clip name, with the species word (there was no shared caption module when this was written).

:func:`check_retarget` measures the agreement of foot and head paths (artist bone world positions vs our FK) per
species and clip; ``kirin data check-quaternius [--json]`` prints the table.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from ..body.skeleton import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS
from ..errors import KirinError
from ..gltf import GLTF, Channel, load_gltf, quat_xyzw_to_matrix, sample_channel, y_up_to_z_up, Y_UP_TO_Z_UP
from ..motion.clip import MotionClip
from ..motion.retarget import LEGS, retarget_global_motion
from .quaternius import FILES, SPECIES, QuaterniusAsset, data_dir, load_asset, tail_bones

FPS = 20.0
LOOPED = ("Walk", "Gallop", "Idle", "Idle_2", "Idle_Headlow", "Idle_2_HeadLow", "Eating")
TRAVELLING = ("Walk", "Gallop", "Gallop_Jump")
SKELETONS = ("asset", "template")
# Seconds of motion a looped clip is extended to (at least two cycles, at most what fits ~10 s when cycles are short).
LOOP_TARGET_S = 6.0
LOOP_MAX_S = 10.0
LICENCE = "CC0-1.0 (Quaternius Ultimate Animated Animal Pack)"
# The category word used in the dataset (the paper's 23 categories where one fits).
CATEGORY = {"alpaca": "alpaca", "cow": "cow", "deer": "deer", "horse": "horse", "husky": "dog", "shiba_inu": "dog",
            "wolf": "wolf"}
# Reference points of the check: our joint ↔ the artist bone whose world head it must follow.
CHECK_POINTS = {"LLeg3": "IKFrontLeg.L", "RLeg3": "IKFrontLeg.R", "LFootBack": "IKBackLeg.L",
                "RFootBack": "IKBackLeg.R", "Head": "Head"}


# ---- sampling the glTF animation ------------------------------------------------------------------------------
def _loop_channel(ch: Channel, period: float) -> Channel:
    """The channel with its first key repeated at ``period`` (closes a loop whose last key precedes the first pose)."""
    if ch.interpolation == "CUBICSPLINE" or period <= ch.times[-1] + 1e-9:
        return ch
    return Channel(node=ch.node, path=ch.path, times=np.append(ch.times, period),
                   values=np.concatenate([ch.values, ch.values[:1]]), interpolation=ch.interpolation)


def world_transforms(g: GLTF, anim_index: int, times: np.ndarray, period: float | None = None) -> np.ndarray:
    """(T, N, 4, 4) world matrices of every node of ``g`` (glTF frame) at ``times`` for one animation; with ``period``
    the times wrap around it (a looped clip) and the loop is closed by :func:`_loop_channel`."""
    t = np.asarray(times, dtype=np.float64)
    anim = g.animations[anim_index]
    chans = anim.channels if period is None else [_loop_channel(c, period) for c in anim.channels]
    if period is not None:
        t = np.mod(t, period)
    n_t = len(t)
    trs = {n.index: [np.broadcast_to(n.translation, (n_t, 3)), np.broadcast_to(n.rotation, (n_t, 4)),
                     np.broadcast_to(n.scale, (n_t, 3))] for n in g.nodes}
    slot = {"translation": 0, "rotation": 1, "scale": 2}
    for c in chans:
        if c.path in slot:
            trs[c.node][slot[c.path]] = sample_channel(c, t)
    world: list[np.ndarray | None] = [None] * len(g.nodes)

    def solve(i: int) -> np.ndarray:
        if world[i] is None:
            n = g.nodes[i]
            if n.matrix is not None and not any(c.node == i for c in chans):
                local = np.broadcast_to(n.matrix, (n_t, 4, 4))
            else:
                tr, rot, sc = trs[i]
                local = np.zeros((n_t, 4, 4))
                local[:, :3, :3] = quat_xyzw_to_matrix(rot) * sc[:, None, :]
                local[:, :3, 3] = tr
                local[:, 3, 3] = 1.0
            world[i] = local if n.parent < 0 else solve(n.parent) @ local
        return world[i]

    return np.stack([solve(i) for i in range(len(g.nodes))], axis=1)


def _orthonormal(m: np.ndarray) -> np.ndarray:
    """Rotation part (polar decomposition) of (..., 3, 3) matrices that may carry scale."""
    u, _, vt = np.linalg.svd(m)
    det = np.linalg.det(u @ vt)
    u[..., :, -1] *= np.where(det < 0, -1.0, 1.0)[..., None]
    return u @ vt


# ---- the asset as a 35-joint source -------------------------------------------------------------------------
def carrier_bones(asset: QuaterniusAsset) -> list[str]:
    """For each of our 35 joints, the artist bone that carries its rest position and gives its rotation."""
    names = asset.bone_names
    h = asset.bone_head
    carrier: dict[str, str] = {"root": "Back", "spine3": "Torso3", "Neck": "Neck1", "Head": "Head", "Mouth": "Head"}
    # Spine joints: the artist bone whose segment of the polyline root → Torso → Torso2 → Torso3 holds the point.
    root = asset.joints[JOINT_INDEX["root"]]
    seg_end = [h("Torso"), h("Torso2"), h("Torso3")]
    seg_bone = ["Back", "Torso", "Torso2"]          # Back runs from the tail base to Torso
    cum = np.cumsum([np.linalg.norm(seg_end[0] - root), np.linalg.norm(seg_end[1] - seg_end[0]),
                     np.linalg.norm(seg_end[2] - seg_end[1])])
    for k, n in enumerate(("pelvis0", "spine", "spine0", "spine1", "spine2")):
        s = (k + 1) / 6.0 * cum[-1]
        carrier[n] = seg_bone[int(np.searchsorted(cum, s - 1e-9))]
    tails = tail_bones(names)
    tpoly = [h(t) for t in tails]
    tip = tpoly[-1] + (tpoly[-1] - tpoly[-2] if len(tpoly) > 1 else np.array([0.0, 0.1, 0.0]))
    ends = tpoly[1:] + [tip]
    for k in range(7):
        p = asset.joints[JOINT_INDEX[f"Tail{k + 1}"]]
        dist = []
        for a, b in zip(tpoly, ends):           # the tail bone whose segment is nearest to the point
            d = b - a
            u = np.clip(np.dot(p - a, d) / max(float(np.dot(d, d)), 1e-12), 0.0, 1.0)
            dist.append(np.linalg.norm(a + u * d - p) - 1e-9 * len(dist))
        carrier[f"Tail{k + 1}"] = tails[int(np.argmin(dist))]
    for s in "LR":
        carrier[f"{s}Leg1"] = f"FrontUpperLeg.{s}"
        carrier[f"{s}Leg2"] = f"FrontLowerLeg.{s}"
        carrier[f"{s}Leg3"] = f"IKFrontLeg.{s}"
        carrier[f"{s}Foot"] = f"FF.{s}"
        carrier[f"{s}LegBack1"] = f"BackLeg.{s}"
        carrier[f"{s}LegBack2"] = f"BackUpperLeg.{s}"
        carrier[f"{s}LegBack3"] = f"BackLowerLeg.{s}"
        carrier[f"{s}FootBack"] = f"IKBackLeg.{s}"
        carrier[f"{s}Ear"] = f"Ear1.{s}" if f"Ear1.{s}" in names else "Head"
    missing = [b for b in carrier.values() if b not in names]
    if missing:
        raise KirinError(f"The {asset.species} rig has no bone {missing[0]!r}; it is not a Quaternius quadruped rig.")
    return [carrier[n] for n in JOINT_NAMES]


@dataclass
class SourceMotion:
    """One glTF animation of an asset as 35 virtual source joints (Kirin frame, metres) plus reference bone heads."""

    species: str
    clip: str
    fps: float
    rotations: np.ndarray       # (T, 35, 3, 3) carrier bones' world rotations
    positions: np.ndarray       # (T, 35, 3) virtual joints' world positions
    rest_rotations: np.ndarray  # (35, 3, 3)
    rest_positions: np.ndarray  # (35, 3) = the asset's rest joints (IK targets made consistent, _AssetSource.joints)
    bone_heads: dict[str, np.ndarray]   # reference artist bones' world heads (T, 3)
    looped: bool
    cycles: int
    period: float
    speed: float                # forward speed added for travelling clips (m/s)


class _AssetSource:
    """A loaded GLB with the frame conversion of :func:`load_asset` and the carriers of :func:`carrier_bones`."""

    def __init__(self, species: str, folder: str | os.PathLike | None = None):
        self.asset = load_asset(species, folder)
        self.species = self.asset.species
        self.path = Path(folder or data_dir()) / FILES[self.species]
        self.g = load_gltf(self.path)
        skin = self.g.skins[self.g.nodes[self.g.skinned_mesh_node()].skin]
        self.bone_node = {self.g.nodes[j].name: j for j in skin.joints}
        rest_world = self.g.world_matrices()
        raw = y_up_to_z_up(rest_world[skin.joints][:, :3, 3])
        self.shift = np.mean(raw - self.asset.bone_heads / self.asset.scale, axis=0)
        self.carriers = carrier_bones(self.asset)
        self.carrier_nodes = np.array([self.bone_node[b] for b in self.carriers])
        self.rest_world = rest_world
        self.clip_names = [a.name for a in self.g.animations]
        self.joints = self.asset.joints.copy()
        self.ik_corrections = self._consistent_ik_rest()

    def _consistent_ik_rest(self) -> dict[str, float]:
        """Move IK target bones whose rest head is off the end of their leg chain to where every animation has them.

        In the files the IK targets (``IKFrontLeg``/``IKBackLeg``, parents of the toe bones ``FF``/``FFB``) hang off the
        armature, and the animations bake the IK solution: in every frame of every clip the target's head sits on the
        lower leg bone's axis at its tail (the lower bone's local +Y). Six species have it there at rest too. The
        alpaca's bind pose does not: its IK targets, with the hoof pieces weighted to the toe bones, rest well inside the
        body outline (fore 14 cm behind and 10 cm above the leg's end, hind 28 cm in front and 17 cm above), so our
        rest joints derived from them (:func:`~kirin_core.data.quaternius.rest_joints`) made a wrist/hock → fetlock
        bone that points the wrong way, and FK could not follow the animated fetlocks (8 % of the leg length, even
        standing still). Here the IK bone's rest head (and its toe child's) is moved to the median animated position
        in the lower leg's frame; the virtual joints they carry keep their animated paths exactly (only the rest they
        are measured from changes), the asset skeleton of the retargeted clips gets legs that end at the hooves.
        Returns the shift per corrected IK bone in % of the leg length (empty for a consistent asset)."""
        leg = body_scale(self.asset.joints)
        out: dict[str, float] = {}
        if not self.g.animations:
            return out
        world = np.concatenate([world_transforms(self.g, ai, np.linspace(0.0, anim.duration, 5))
                                for ai, anim in enumerate(self.g.animations)])
        ref_ai = self.clip_names.index("Idle") if "Idle" in self.clip_names else 0
        ref = world_transforms(self.g, ref_ai, np.array([0.0]))[0]         # a standing pose: the rest to use
        parent = {c: i for i, n in enumerate(self.g.nodes) for c in (n.children or [])}
        for s in "LR":
            for low, ik in ((f"FrontLowerLeg.{s}", f"IKFrontLeg.{s}"), (f"BackLowerLeg.{s}", f"IKBackLeg.{s}")):
                if low not in self.bone_node or ik not in self.bone_node:
                    continue
                jl, ji = self.bone_node[low], self.bone_node[ik]
                rel = np.einsum("tab,tb->ta", np.linalg.inv(world[:, jl]), world[:, ji, :, 3])[:, :3]
                rest_rel = (np.linalg.inv(self.rest_world[jl]) @ self.rest_world[ji][:, 3])[:3]
                off = self.asset.scale * np.linalg.norm(self.rest_world[jl][:3, :3] @ (np.median(rel, 0) - rest_rel))
                if off < 0.02 * leg:
                    continue
                # The IK bone's rest becomes its standing-pose transform relative to the lower leg, its toe bone(s)
                # follow rigidly; a joint a moved bone carries moves with it.
                new_ik = self.rest_world[jl] @ np.linalg.inv(ref[jl]) @ ref[ji]
                move = new_ik @ np.linalg.inv(self.rest_world[ji])
                moved = [ji] + [j for j in self.bone_node.values() if parent.get(j) == ji]
                _, move_k = self.to_kirin(move)
                for k, c in enumerate(self.carrier_nodes):
                    if c in moved:
                        self.joints[k] = move_k[:3, :3] @ self.joints[k] + move_k[:3, 3]
                for j in moved:
                    self.rest_world[j] = move @ self.rest_world[j]
                out[ik] = round(100 * off / leg, 2)
        return out
        samples = []
        for ai, anim in enumerate(self.g.animations):
            samples.append(world_transforms(self.g, ai, np.linspace(0.0, anim.duration, 5)))
        world = np.concatenate(samples)
        names = list(self.bone_node)
        parent = {c: i for i, n in enumerate(self.g.nodes) for c in (n.children or [])}
        for s in "LR":
            for low, ik, joint in ((f"FrontLowerLeg.{s}", f"IKFrontLeg.{s}", f"{s}Leg3"),
                                   (f"BackLowerLeg.{s}", f"IKBackLeg.{s}", f"{s}FootBack")):
                if low not in self.bone_node or ik not in self.bone_node:
                    continue
                jl, ji = self.bone_node[low], self.bone_node[ik]
                rel = np.einsum("tab,tb->ta", np.linalg.inv(world[:, jl]), world[:, ji, :, 3])[:, :3]
                target = np.median(rel, axis=0)
                new_head = (self.rest_world[jl] @ np.append(target, 1.0))[:3]
                shift_gl = new_head - self.rest_world[ji][:3, 3]
                shift = self.asset.scale * (Y_UP_TO_Z_UP @ shift_gl)
                if np.linalg.norm(shift) < 0.02 * leg:
                    continue
                moved = [ji] + [j for j in (self.bone_node[n] for n in names) if parent.get(j) == ji]
                for j in moved:                                         # the IK bone and its toe bone(s)
                    self.rest_world[j] = self.rest_world[j].copy()
                    self.rest_world[j][:3, 3] += shift_gl
                for k, c in enumerate(self.carrier_nodes):              # the joints they carry (fetlock, paw)
                    if c in moved:
                        self.joints[k] = self.joints[k] + shift
                out[ik] = round(100 * float(np.linalg.norm(shift)) / leg, 2)
        return out

    def to_kirin(self, world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(..., 4, 4) glTF world matrices → rotations (..., 3, 3) and affine (..., 4, 4) in Kirin's frame, metres."""
        c = Y_UP_TO_Z_UP
        k = np.eye(4)
        k[:3, :3] = self.asset.scale * c
        k[:3, 3] = -self.asset.scale * self.shift
        kinv = np.linalg.inv(k)
        aff = k @ world @ kinv
        return _orthonormal(c @ world[..., :3, :3] @ c.T), aff

    def head_to_kirin(self, points: np.ndarray) -> np.ndarray:
        """glTF world points (..., 3) → Kirin's frame and metres (the conversion of :func:`load_asset`)."""
        return self.asset.scale * (y_up_to_z_up(points) - self.shift)

    def period_of(self, anim_index: int) -> tuple[float, bool]:
        """Loop period of an animation and whether its last key already equals the first pose."""
        anim = self.g.animations[anim_index]
        dur = anim.duration
        w = self.to_kirin(world_transforms(self.g, anim_index, np.array([0.0, dur])))[1]
        heads = w[:, self.carrier_nodes][..., :3, 3]
        gap = float(np.max(np.linalg.norm(heads[0] - heads[1], axis=-1)))
        closed = gap < 0.005 * body_scale(self.joints)
        if closed:
            return dur, True
        dts = np.concatenate([np.diff(c.times) for c in anim.channels if len(c.times) > 1])
        return dur + float(np.median(dts)), False

    def sample(self, clip: str, cycles: int | None = None, fps: float = FPS,
               root_motion: bool = True) -> SourceMotion:
        try:
            ai = self.clip_names.index(clip)
        except ValueError:
            raise KirinError(f"The {self.species} asset has no clip {clip!r}; it has {', '.join(self.clip_names)}.") \
                from None
        anim = self.g.animations[ai]
        looped = clip in LOOPED
        if looped:
            period, _ = self.period_of(ai)
            n_cyc = loop_cycles(period) if cycles is None else int(cycles)
            n_f = max(2, int(round(n_cyc * period * fps)))
            times = np.arange(n_f) / fps
            world = world_transforms(self.g, ai, times, period=period)
        else:
            period, n_cyc = anim.duration, 1
            n_f = int(np.floor(anim.duration * fps + 1e-6)) + 1
            times = np.arange(n_f) / fps
            world = world_transforms(self.g, ai, times)
        rot_all, aff_all = self.to_kirin(world)
        _, rest_aff = self.to_kirin(self.rest_world)
        rest_rot = self.to_kirin(self.rest_world)[0][self.carrier_nodes]
        delta = aff_all[:, self.carrier_nodes] @ np.linalg.inv(rest_aff[self.carrier_nodes])
        p_rest = self.joints
        pos = np.einsum("tjab,jb->tja", delta[..., :3, :3], p_rest) + delta[..., :3, 3]
        rots = rot_all[:, self.carrier_nodes]
        heads = {b: self.head_to_kirin(world[:, self.bone_node[b], :3, 3]) for b in CHECK_POINTS.values()}
        speed = 0.0
        if root_motion and clip in TRAVELLING:
            speed = stance_speed(pos, fps)
            shift = np.zeros((n_f, 3))
            shift[:, 1] = -speed * times
            pos = pos + shift[:, None]
            heads = {b: v + shift for b, v in heads.items()}
        return SourceMotion(species=self.species, clip=clip, fps=fps, rotations=rots, positions=pos,
                            rest_rotations=rest_rot, rest_positions=p_rest, bone_heads=heads, looped=looped,
                            cycles=n_cyc, period=period, speed=speed)


def body_scale(joints: np.ndarray) -> float:
    """Mean hip-to-foot leg length of a 35-joint rest skeleton (the scale of the check's tolerances)."""
    return float(np.mean([np.linalg.norm(joints[JOINT_INDEX[h]] - joints[JOINT_INDEX[f]]) for h, f in LEGS]))


def loop_cycles(period: float) -> int:
    """How many cycles a looped clip of this period is extended to: ≥ 2, about :data:`LOOP_TARGET_S` seconds, and no
    more than fits :data:`LOOP_MAX_S`."""
    n = int(np.ceil(LOOP_TARGET_S / period))
    n = min(n, int(np.floor(LOOP_MAX_S / period)))
    return max(2, n)


FEET = ("LFoot", "RFoot", "LFootBack", "RFootBack")


def stance_speed(positions: np.ndarray, fps: float) -> float:
    """Backward slide speed (m/s, +Y) of the feet while they touch the ground in an in-place clip: the median of the
    feet's +Y velocity over frames where the foot is within 3 % of the leg length of its lowest height."""
    leg = body_scale(positions[0])
    samples = []
    for f in FEET:
        p = positions[:, JOINT_INDEX[f]]
        v = np.gradient(p[:, 1]) * fps
        low = p[:, 2] < p[:, 2].min() + 0.03 * leg
        samples.append(v[low])
    s = np.concatenate(samples)
    return float(max(np.median(s), 0.0)) if s.size else 0.0


# ---- retargeting ---------------------------------------------------------------------------------------------
def _template_joints(species: str):
    from ..body.model import load_default_model
    model = load_default_model()
    beta = model.preset(species)
    return model.rest_joints(beta), beta


LEG_CHAINS = tuple(f"{s}{b}" for s in "LR" for b in ("Leg1", "Leg2", "Leg3", "LegBack1", "LegBack2", "LegBack3"))


def retarget(src: SourceMotion, rest_joints: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                                 float]:
    """Local rotations (T, 35, 3, 3), root translation (T, 3), rest joints and scale of a source on a skeleton
    (None: the asset's own rest joints). The root path is the source's relative to its rest root, times the scale;
    on another skeleton the clip is shifted vertically so its lowest foot reaches as low as the source's (scaled)."""
    theirs = np.arange(NUM_JOINTS)
    local, _, rest, s = retarget_global_motion(src.rotations, src.positions, src.rest_rotations, src.rest_positions,
                                               theirs, rest_joints, where=f"the {src.species} {src.clip} clip",
                                               track_positions=LEG_CHAINS if rest_joints is None else ())
    root_t = s * (src.positions[:, 0] - src.rest_positions[0])
    if rest_joints is not None:
        from ..body.kinematics import forward_kinematics
        _, pos = forward_kinematics(local, rest, root_t)
        feet = [JOINT_INDEX[f] for f in FEET]
        dz = s * src.positions[:, feet, 2].min() - pos[:, feet, 2].min()
        root_t = root_t + np.array([0.0, 0.0, dz])
    return local, root_t, rest, s


def clip_from_source(src: SourceMotion, skeleton: str = "asset") -> MotionClip:
    """The MotionClip of a sampled source on the asset's own skeleton or the species preset's template skeleton."""
    if skeleton not in SKELETONS:
        raise KirinError(f"Unknown skeleton {skeleton!r}; use 'asset' or 'template'.")
    beta = None
    rest = None
    if skeleton == "template":
        rest, beta = _template_joints(src.species)
    local, root_t, rest, _ = retarget(src, rest)
    return MotionClip.from_matrices(
        src.fps, local, root_t, rest, beta=beta, captions=captions_for(src.species, src.clip),
        category=CATEGORY[src.species], source=f"quaternius:{FILES[src.species]}#{src.clip}", licence=LICENCE,
        name=clip_id(src.species, src.clip, skeleton))


def clip_id(species: str, clip: str, skeleton: str = "asset") -> str:
    return f"quaternius_{species}_{clip.lower()}" + ("" if skeleton == "asset" else f"_{skeleton}")


def clip_names(species: str, folder: str | os.PathLike | None = None) -> list[str]:
    """The animation names of one species' GLB, in file order."""
    return _AssetSource(species, folder).clip_names


def quaternius_clips(species: str | list[str] | tuple[str, ...] | None = None, skeleton: str = "asset",
                     clips: list[str] | tuple[str, ...] | None = None, folder: str | os.PathLike | None = None,
                     cycles: int | None = None) -> Iterator[MotionClip]:
    """Yield every Quaternius clip (or those named) of the given species (default all seven) as 20 fps MotionClips
    with six captions each. ``skeleton``: ``"asset"`` (the asset's own rest joints) or ``"template"`` (the shipped
    template under the species preset, β stored in the clip). This is the entry the dataset builder calls."""
    if skeleton not in SKELETONS:
        raise KirinError(f"Unknown skeleton {skeleton!r}; use 'asset' or 'template'.")
    names = SPECIES if species is None else ([species] if isinstance(species, str) else list(species))
    for sp in names:
        src_asset = _AssetSource(sp, folder)
        for name in src_asset.clip_names:
            if clips is not None and name not in clips:
                continue
            yield clip_from_source(src_asset.sample(name, cycles=cycles), skeleton)


# ---- the check -----------------------------------------------------------------------------------------------
def check_source(src: SourceMotion) -> dict:
    """Path agreement of one sampled clip: artist bone world heads vs our FK, on both skeletons.

    ``asset``: our FK on the asset's own rest joints vs the artist heads (same units), error in % of the leg length.
    ``template``: both paths taken relative to their rest root and divided by their own leg length (scale
    normalisation); ``tmpl_*_path`` compares the paths' shapes (each point's time mean removed: how it moves), and
    ``tmpl_offset`` the raw normalised distance (includes the asset/preset proportion difference: where it is).
    Also the stance-foot skating (median horizontal speed of feet on the ground, % leg length per s) of the source and
    of the result: a retarget that adds no skating has ``skate_out`` ≈ ``skate_src``."""
    from ..body.kinematics import forward_kinematics
    out: dict = {"species": src.species, "clip": src.clip, "frames": int(src.positions.shape[0]),
                 "looped": src.looped, "cycles": src.cycles, "speed_m_s": round(src.speed, 4)}
    ref = np.stack([src.bone_heads[b] for b in CHECK_POINTS.values()], axis=1)       # (T, 5, 3)
    idx = [JOINT_INDEX[j] for j in CHECK_POINTS]
    leg_src = body_scale(src.rest_positions)
    pct = lambda e: round(100 * float(e), 3)                                          # noqa: E731
    local, root_t, rj, _ = retarget(src, None)
    _, pos = forward_kinematics(local, rj, root_t)
    err = np.linalg.norm(pos[:, idx] - ref, axis=-1) / leg_src
    out.update(asset_feet_mean_pct=pct(err[:, :4].mean()), asset_feet_max_pct=pct(err[:, :4].max()),
               asset_head_mean_pct=pct(err[:, 4].mean()), asset_head_max_pct=pct(err[:, 4].max()),
               skate_src_pct_s=pct(_skating(src.positions, src.fps) / leg_src),
               skate_out_pct_s=pct(_skating(pos, src.fps) / leg_src))
    rest_tmpl, _ = _template_joints(src.species)
    local, root_t, rj, _ = retarget(src, rest_tmpl)
    _, pos = forward_kinematics(local, rj, root_t)
    a = (ref - src.rest_positions[0]) / leg_src
    b = (pos[:, idx] - rj[0]) / body_scale(rj)
    raw = np.linalg.norm(a - b, axis=-1)
    path = np.linalg.norm((a - a.mean(0)) - (b - b.mean(0)), axis=-1)
    out.update(tmpl_feet_path_mean_pct=pct(path[:, :4].mean()), tmpl_feet_path_max_pct=pct(path[:, :4].max()),
               tmpl_head_path_mean_pct=pct(path[:, 4].mean()), tmpl_offset_mean_pct=pct(raw.mean()))
    return out


def _skating(pos: np.ndarray, fps: float) -> float:
    """Median horizontal speed of feet within 3 % of the leg length of their lowest height (m/s)."""
    leg = body_scale(pos[0])
    sp = []
    for f in FEET:
        p = pos[:, JOINT_INDEX[f]]
        v = np.linalg.norm(np.diff(p[:, :2], axis=0), axis=-1) * fps
        low = (p[1:, 2] < p[:, 2].min() + 0.03 * leg) & (p[:-1, 2] < p[:, 2].min() + 0.03 * leg)
        sp.append(v[low])
    s = np.concatenate(sp)
    return float(np.median(s)) if s.size else 0.0


def check_retarget(species: str | list[str] | None = None, clips: list[str] | None = None,
                   folder: str | os.PathLike | None = None) -> list[dict]:
    """One row per species × clip of :func:`check_source`."""
    names = SPECIES if species is None else ([species] if isinstance(species, str) else list(species))
    rows = []
    for sp in names:
        a = _AssetSource(sp, folder)
        for name in a.clip_names:
            if clips is None or name in clips:
                rows.append(check_source(a.sample(name)))
    return rows


def format_table(rows: list[dict]) -> str:
    """Markdown table of :func:`check_retarget` rows (errors in % of the leg length, hip to foot)."""
    cols = [("species", "species"), ("clip", "clip"), ("frames", "T"), ("cycles", "cyc"),
            ("asset_feet_mean_pct", "feet mean"), ("asset_feet_max_pct", "feet max"),
            ("asset_head_mean_pct", "head mean"), ("asset_head_max_pct", "head max"),
            ("tmpl_feet_path_mean_pct", "tmpl feet path"), ("tmpl_head_path_mean_pct", "tmpl head path"),
            ("tmpl_offset_mean_pct", "tmpl offset"), ("skate_src_pct_s", "skate src/s"),
            ("skate_out_pct_s", "skate out/s")]
    lines = ["| " + " | ".join(c[1] for c in cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(str(r[c[0]]) for c in cols) + " |")
    if rows:
        m = lambda k: float(np.mean([r[k] for r in rows]))                          # noqa: E731
        lines.append(f"\n{len(rows)} clips. Errors in % of the leg length (hip to foot). Asset skeleton: feet mean "
                     f"{m('asset_feet_mean_pct'):.2f} %, worst {max(r['asset_feet_max_pct'] for r in rows):.2f} %; "
                     f"head mean {m('asset_head_mean_pct'):.2f} %. Template skeleton, path shape after scale "
                     f"normalisation: feet {m('tmpl_feet_path_mean_pct'):.2f} %, head "
                     f"{m('tmpl_head_path_mean_pct'):.2f} %.")
    return "\n".join(lines)


def cli_check(args) -> int:
    rows = check_retarget(getattr(args, "species", None) or None)
    if getattr(args, "json", False):
        print(json.dumps(rows, indent=1))
    else:
        print(format_table(rows))
    return 0


# ---- captions ------------------------------------------------------------------------------------------------
SPECIES_WORDS = {"alpaca": ("alpaca", "llama-like animal"), "cow": ("cow", "cattle"), "deer": ("deer", "stag"),
                 "horse": ("horse", "pony"), "husky": ("husky", "dog"), "shiba_inu": ("shiba inu", "dog"),
                 "wolf": ("wolf", "canine")}

# Six styles per clip kind (paper's prompt styles: short; one sentence; simple sentences with global movement;
# speed/style/sequence; detailed; motion type and path). {a} = "a husky", {the} = "the husky", {x} = species word.
_CAPTIONS: dict[str, tuple[str, str, str, str, str, str]] = {
    "walk": ("{a} walks forward",
             "{the} walks steadily forward at a relaxed pace.",
             "{the} walks. It moves straight ahead. Its legs step one after another.",
             "{a} walks forward slowly and evenly, with a calm, regular rhythm.",
             "{the} walks straight ahead on all four legs, lifting each foot in turn while its head nods gently "
             "and its tail sways.",
             "walking; straight line forward"),
    "gallop": ("{a} gallops forward",
               "{the} runs forward at a fast gallop.",
               "{the} gallops. It runs straight ahead. Its body stretches and gathers with every stride.",
               "{a} gallops forward fast, with long bounding strides and a steady rhythm.",
               "{the} gallops straight ahead at full speed, reaching far with its front legs and pushing off hard "
               "with its hind legs, its back flexing with each stride.",
               "galloping; fast run straight forward"),
    "gallop_jump": ("{a} gallops and leaps",
                    "{the} gallops forward and jumps high in the middle of its run.",
                    "{the} runs forward. It jumps into the air. It lands and keeps galloping.",
                    "{a} gallops fast, then springs into a big leap and lands running.",
                    "{the} is galloping forward when it gathers its hind legs, launches itself over an imaginary "
                    "obstacle with its front legs tucked, and lands back in its stride.",
                    "gallop then jump; forward in a straight line"),
    "idle": ("{a} stands idle",
             "{the} stands still in place, breathing calmly.",
             "{the} stands on the spot. It does not move forward. It breathes and shifts slightly.",
             "{a} stands quietly and slowly, only its chest and head moving a little.",
             "{the} stands with all four feet on the ground, relaxed, its body rising and falling gently as it "
             "breathes and its head moving a little.",
             "idle standing; stays in place"),
    "idle_2": ("{a} stands and looks around",
               "{the} stands in place and moves its head as it looks around.",
               "{the} stands still. It turns its head. It looks around calmly.",
               "{a} stands idle and slowly looks about, at a calm, unhurried pace.",
               "{the} stands on the spot with its feet planted, raising and turning its head to look around, then "
               "settles again, its tail moving a little.",
               "idle with head movement; stays in place"),
    "idle_headlow": ("{a} stands with its head low",
                     "{the} stands still with its head lowered towards the ground.",
                     "{the} stands in place. It keeps its head down low. It breathes slowly.",
                     "{a} stands calmly, slowly, with its head held low near the ground.",
                     "{the} stands with all four feet planted and its neck stretched down so that its head hangs "
                     "low near the ground, its body breathing gently.",
                     "idle with lowered head; stays in place"),
    "eating": ("{a} eats grass",
               "{the} lowers its head and eats grass.",
               "{the} stands in place. It lowers its head to the ground. It grazes.",
               "{a} bends its neck down slowly and grazes, nibbling the grass at a calm pace.",
               "{the} stands still with its feet planted, lowers its head all the way to the ground and chews on "
               "the grass, moving its head a little as it eats.",
               "grazing; stays in place"),
    "death": ("{a} collapses and dies",
              "{the} staggers, falls over onto its side and lies still.",
              "{the} stands. It loses its strength. It falls to the ground and stops moving.",
              "{a} suddenly weakens, sinks down and falls over, then lies motionless.",
              "{the} buckles at the legs, its body tipping over as it collapses to the ground, and ends lying on "
              "its side without moving.",
              "falling down dead; stays in place"),
    "jump_toidle": ("{a} jumps and lands",
                    "{the} leaps forward into the air, lands and comes to a standstill.",
                    "{the} jumps. It flies through the air. It lands and stands still.",
                    "{a} springs up in one quick jump, then lands and settles to a stop.",
                    "{the} pushes off with its hind legs and jumps, stretching its body in the air, lands on its "
                    "front legs and then stands idle.",
                    "jump then stand; one leap, then stays in place"),
    "attack_headbutt": ("{a} headbutts",
                        "{the} lowers its head and butts forward.",
                        "{the} stands. It drops its head. It thrusts its head forward to strike.",
                        "{a} quickly ducks its head and rams forward in one forceful headbutt.",
                        "{the} braces its legs, lowers its head and neck and lunges its head forward in a strong "
                        "butt, then pulls back to standing.",
                        "headbutt attack; in place"),
    "attack_kick": ("{a} kicks backwards",
                    "{the} kicks out hard with its hind legs.",
                    "{the} shifts its weight forward. It lifts its hind legs. It kicks back.",
                    "{a} quickly puts its weight on its front legs and kicks backwards with force.",
                    "{the} lowers its head, leans onto its front legs and lashes out behind it with both hind legs, "
                    "then sets them down again.",
                    "hind-leg kick; in place"),
    "attack": ("{a} attacks",
               "{the} lunges forward and snaps with its jaws.",
               "{the} crouches. It lunges forward. It bites and pulls back.",
               "{a} makes a quick, aggressive lunge and bite, then recovers.",
               "{the} lowers its front, springs forward with its head stretched out to bite, and then steps back "
               "into its stance.",
               "bite attack; short lunge forward"),
    "idle_hitreact1": ("{a} flinches",
                       "{the} flinches as if it has been hit.",
                       "{the} stands. Something hits it. It recoils and recovers.",
                       "{a} jerks suddenly as if struck, then quickly recovers.",
                       "{the} is standing when it suddenly recoils, its body jolting and its head jerking as if it "
                       "was hit, before it steadies itself again.",
                       "hit reaction; in place"),
    "idle_hitreact2": ("{a} recoils from a hit",
                       "{the} is struck and recoils, then steadies itself.",
                       "{the} stands still. It gets hit. It jolts and steadies.",
                       "{a} recoils sharply from a blow and then quickly regains its stance.",
                       "{the} stands with its feet planted, then its body jolts away from an impact, its head and "
                       "neck jerking, and it settles back into standing.",
                       "hit reaction; in place"),
}
_ALIASES = {"idle_2_headlow": "idle_headlow", "jump_toidle": "jump_toidle"}


def _article(word: str) -> str:
    return ("an " if word[0] in "aeiou" else "a ") + word


def captions_for(species: str, clip: str) -> list[str]:
    """Six captions (one per style) of a Quaternius clip; the species word is used in most, a paraphrase word
    ("dog", "pony"…) in one, chosen deterministically from the clip."""
    key = clip.lower()
    key = _ALIASES.get(key, key)
    if key not in _CAPTIONS:
        raise KirinError(f"No captions for the Quaternius clip {clip!r}.")
    word, alt = SPECIES_WORDS[species]
    alt_slot = (sum(map(ord, species + clip)) % 5) + 1          # one of styles 2..6 uses the paraphrase word
    out = []
    for k, tpl in enumerate(_CAPTIONS[key]):
        w = alt if k == alt_slot and not tpl.startswith(("walking", "galloping")) else word
        text = tpl.format(a=_article(w), the="the " + w, x=w)
        text = text[0].upper() + text[1:] if k in (1, 2, 3, 4) else text
        if "{" not in tpl and k == 5:
            text = f"{word}: {text}"
        out.append(text)
    return out


__all__ = ["CATEGORY", "FPS", "LOOPED", "SPECIES", "TRAVELLING", "captions_for", "carrier_bones", "check_retarget",
           "check_source", "clip_from_source", "clip_names", "format_table", "loop_cycles", "quaternius_clips",
           "stance_speed", "world_transforms"]
