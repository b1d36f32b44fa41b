"""A Quaternius asset as a source of Kirin's 35 joints (steps 2–4 of :mod:`kirin_core.data.quaternius_clips`): the
artist bone that carries each joint (:func:`carrier_bones`), the loaded GLB with the frame conversion and the
alpaca's IK rest made consistent (``_AssetSource``), one animation sampled at 20 fps as :class:`SourceMotion`
(looped clips extended, travelling clips moved forward at the stance feet's speed)."""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...body.skeleton import JOINT_INDEX, JOINT_NAMES
from ...errors import KirinError
from ...gltf import load_gltf, y_up_to_z_up, Y_UP_TO_Z_UP
from ...motion.retarget import hip_to_paw_length
from ..quaternius import FILES, QuaterniusAsset, data_dir, load_asset, tail_bones
from .gltf_sampling import _orthonormal, world_transforms

FPS = 20.0
LOOPED = ("Walk", "Gallop", "Idle", "Idle_2", "Idle_Headlow", "Idle_2_HeadLow", "Eating")
TRAVELLING = ("Walk", "Gallop", "Gallop_Jump")
# Seconds of motion a looped clip is extended to (at least two cycles, at most what fits ~10 s when cycles are short).
LOOP_TARGET_S = 6.0
LOOP_MAX_S = 10.0
# Reference points of the check: our joint ↔ the artist bone whose world head it must follow.
CHECK_POINTS = {"LLeg3": "IKFrontLeg.L", "RLeg3": "IKFrontLeg.R", "LFootBack": "IKBackLeg.L",
                "RFootBack": "IKBackLeg.R", "Head": "Head"}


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
    return hip_to_paw_length(joints)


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
