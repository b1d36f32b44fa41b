"""The two types of the bone mapper — :class:`RigSkeleton` (any rig's bones in Kirin's frame, checked on
construction) and :class:`BoneMap` (Kirin joint → bone, with its JSON form) — Kirin's joint groups they name, and the
two ways to get a rig without Blender (:func:`rig_from_gltf`, :func:`kirin_rig`). Every other bone-map module builds
on these, so they sit at the bottom of the package."""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from ...body.skeleton import JOINT_NAMES, PARENTS
from ...errors import KirinError

FORMAT_NAME = "kirin-bone-map"
FORMAT_VERSION = 1

# Kirin's leg joints per leg, top to paw, and their template heights as a fraction of the attachment's height.
LEG_JOINTS: dict[str, tuple[str, str, str, str]] = {
    "LF": ("LLeg1", "LLeg2", "LLeg3", "LFoot"), "RF": ("RLeg1", "RLeg2", "RLeg3", "RFoot"),
    "LB": ("LLegBack1", "LLegBack2", "LLegBack3", "LFootBack"),
    "RB": ("RLegBack1", "RLegBack2", "RLegBack3", "RFootBack"),
}
FRONT_FRACTIONS = np.array([0.86, 0.44, 0.155, 0.007])
HIND_FRACTIONS = np.array([1.0, 0.76, 0.446, 0.143])
SPINE_JOINTS = ("root", "pelvis0", "spine", "spine0", "spine1", "spine2", "spine3")
TAIL_JOINTS = tuple(f"Tail{k}" for k in range(1, 8))


@dataclass
class RigSkeleton:
    """A rig's bones in Kirin's frame: names (B,), parent indices (B,) (−1: none), world rest heads/tails (B, 3)."""

    names: list[str]
    parents: np.ndarray
    heads: np.ndarray
    tails: np.ndarray
    deform: np.ndarray | None = None
    where: str = "the rig"

    def __post_init__(self) -> None:
        self.names = [str(n) for n in self.names]
        self.parents = np.asarray(self.parents, dtype=np.int64).reshape(-1)
        self.heads = np.asarray(self.heads, dtype=np.float64)
        self.tails = np.asarray(self.tails, dtype=np.float64)
        n = len(self.names)
        if n == 0:
            raise KirinError(f"{self.where} has no bones, so it is not a rigged quadruped.")
        if self.parents.shape != (n,) or self.heads.shape != (n, 3) or self.tails.shape != (n, 3):
            raise KirinError(f"{self.where} needs one parent, head and tail per bone ({n} bones).")
        if not (np.isfinite(self.heads).all() and np.isfinite(self.tails).all()):
            raise KirinError(f"{self.where} has NaN or infinite bone positions.")
        if len(set(self.names)) != n:
            raise KirinError(f"{self.where} names two bones alike; bone names must be unique.")
        if np.any((self.parents < -1) | (self.parents >= n)):
            raise KirinError(f"{self.where} has a bone whose parent index is out of range.")
        if self.deform is not None:
            self.deform = np.asarray(self.deform, dtype=bool).reshape(-1)
            if self.deform.shape != (n,):
                raise KirinError(f"{self.where} needs one deform flag per bone.")
        self.order = topological_order(self.parents, self.where)

    @property
    def index(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.names)}


def topological_order(parents: np.ndarray, where: str = "the rig") -> np.ndarray:
    """Bone indices ordered so that every parent precedes its children (a cycle is refused)."""
    n = len(parents)
    depth = np.full(n, -1)
    for i in range(n):
        chain, k = [], i
        while k >= 0 and depth[k] < 0:
            if k in chain:
                raise KirinError(f"{where} has a cycle in its bone hierarchy.")
            chain.append(k)
            k = int(parents[k])
        base = -1 if k < 0 else depth[k]
        for d, c in enumerate(reversed(chain)):
            depth[c] = base + 1 + d
    return np.argsort(depth, kind="stable")


@dataclass
class BoneMap:
    """Kirin joint → the rig's bone name (None where the rig has no counterpart), with what was found."""

    joints: dict[str, str | None]
    chains: dict[str, list[str]] = field(default_factory=dict)   # legs LF RF LB RB, spine, neck, tail, ears
    forward: np.ndarray = field(default_factory=lambda: np.array([0.0, -1.0, 0.0]))
    source: str = "auto"

    def bone(self, joint: str) -> str | None:
        return self.joints.get(joint)

    def mapped(self) -> list[str]:
        """Kirin joints that have a bone."""
        return [j for j in JOINT_NAMES if self.joints.get(j)]

    def to_json(self) -> dict:
        return {"format": FORMAT_NAME, "version": FORMAT_VERSION, "source": self.source,
                "forward": [round(float(v), 6) for v in self.forward],
                "joints": {j: self.joints.get(j) for j in JOINT_NAMES},
                "chains": self.chains}


def rig_from_gltf(path: str | os.PathLike) -> RigSkeleton:
    """The skin of a GLB/glTF as a RigSkeleton without Blender (Kirin's frame: glTF's Y up becomes Z up). Tails are
    placed as Blender's importer places them: along the bone's +Y axis, as long as the distance to its first child's
    head (a leaf: its parent's length)."""
    from ...gltf import load_gltf, y_up_to_z_up
    g = load_gltf(path)
    node = g.skinned_mesh_node()
    joints = list(g.skins[g.nodes[node].skin].joints)
    world = g.world_matrices()
    pos = {j: k for k, j in enumerate(joints)}
    parents = []
    for j in joints:
        p = g.nodes[j].parent
        while p >= 0 and p not in pos:
            p = g.nodes[p].parent
        parents.append(pos[p] if p >= 0 else -1)
    parents = np.array(parents)
    heads = np.array([world[j][:3, 3] for j in joints])
    kids = [np.nonzero(parents == k)[0] for k in range(len(joints))]
    length = np.zeros(len(joints))
    tails = np.zeros_like(heads)
    for k in topological_order(parents):
        y = world[joints[k]][:3, 1]
        y = y / max(np.linalg.norm(y), 1e-12)
        if len(kids[k]):
            length[k] = np.linalg.norm(heads[kids[k][0]] - heads[k])
        else:
            length[k] = length[parents[k]] if parents[k] >= 0 else 0.1
        length[k] = max(length[k], 1e-3)
        tails[k] = heads[k] + y * length[k]
    return RigSkeleton([g.nodes[j].name for j in joints], parents, y_up_to_z_up(heads), y_up_to_z_up(tails),
                       where=str(path))


def kirin_rig(rest_joints: np.ndarray) -> RigSkeleton:
    """Kirin's own 35-joint skeleton as a :class:`RigSkeleton` (bone tails as the add-on builds them)."""
    from ...body.bone_frames import bone_rest_frames
    _, heads, tails = bone_rest_frames(rest_joints)
    return RigSkeleton(list(JOINT_NAMES), np.asarray(PARENTS), heads, tails, where="Kirin's skeleton")
