"""The shared CC0 Quaternius quadrupeds (``../shared/data/quaternius/*.glb``) in Kirin's frame, and THE bone map.

:func:`load_asset` reads one GLB with :mod:`kirin_core.gltf`, converts glTF's Y-up frame to Kirin's (Z up, facing −Y,
left +X), scales the asset to metres (the files are in arbitrary units; :data:`WITHERS_HEIGHT_M` gives each species a
plausible real withers height), centres it on x = 0 and stands it on z = 0. It returns the welded mesh (the GLB is split
at material seams), per-vertex skin weights over the artist bones, the artist bones' world rest heads and our 35 rest
joints derived through the one bone map below. Later issues reuse :data:`BONE_MAP` and :func:`rest_joints` for
auto-rig evaluation and for retargeting the Quaternius clips.

Bone map (artist bone → our joint; ``.L`` bones map to the ``L…`` joints, ``.R`` to ``R…``): the *weights* and the
*rotations* of an artist bone go to that joint. The artist rig has four spine bones where SMAL has seven joints, no jaw,
and IK helper bones that do carry the feet's weights.

Rest positions of our joints (:data:`JOINT_SOURCES`, all heads are bone head world positions at rest):

- ``root``: midway between the hip heads (``BackLeg.L``/``BackLeg.R``), on x = 0;
- ``pelvis0 … spine2``: the spine polyline root → ``Torso`` → ``Torso2`` → ``Torso3`` resampled at equal arc length
  (fractions 1/6 … 5/6); ``spine3``: the ``Torso3`` head (withers / shoulders);
- front leg: ``LLeg1`` = ``FrontUpperLeg.L`` head (shoulder), ``LLeg2`` = ``FrontLowerLeg.L`` head (elbow on the canids,
  carpus on the ungulates — the low-poly rig has one joint there), ``LLeg3`` = ``IKFrontLeg.L`` head (wrist/fetlock),
  ``LFoot`` = the paw: the centroid of the lowest 30 % of the vertices weighted to ``FF.L`` (toe bone);
- hind leg: ``LLegBack1`` = ``BackLeg.L`` head (hip), ``LLegBack2`` = ``BackUpperLeg.L`` head (stifle),
  ``LLegBack3`` = ``BackLowerLeg.L`` head (hock), ``LFootBack`` = ``IKBackLeg.L`` head (hind fetlock/paw joint);
- ``Neck`` = ``Neck1`` head (neck base), ``Head`` = ``Head`` head;
- ``Mouth`` (jaw/nose tip) = the centroid of the head-weighted vertices within 8 % of the head's length of its
  front-most vertex (y minimum), put on x = 0;
- ``LEar``/``REar`` = ``Ear1.L``/``Ear1.R`` heads (ear bases); the cow has no ear bones: there the ear base is half
  way from the ``Head`` head to the centroid of the 8 % outermost (largest |x|) head-weighted vertices of that side;
- ``Tail1 … Tail7``: the artist tail has 3 to 8 bones; the polyline ``Tail1`` head → … → last tail head → tail tip (the
  head-most-distant vertex weighted to the last tail bone) is resampled at arc fractions 0, 1/7, …, 6/7, and artist
  tail bone k of n maps to our ``Tail{1 + floor(7 (k − 1) / n)}``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..body.skeleton import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS
from ..errors import KirinError
from ..gltf import load_gltf, y_up_to_z_up

SPECIES: tuple[str, ...] = ("alpaca", "cow", "deer", "horse", "husky", "shiba_inu", "wolf")
FILES: dict[str, str] = {"alpaca": "Alpaca.glb", "cow": "Cow.glb", "deer": "Deer.glb", "horse": "Horse.glb",
                         "husky": "Husky.glb", "shiba_inu": "ShibaInu.glb", "wolf": "Wolf.glb"}
# Plausible real withers heights (metres) used to scale the unit-less assets.
WITHERS_HEIGHT_M: dict[str, float] = {"alpaca": 0.92, "cow": 1.40, "deer": 1.00, "horse": 1.60, "husky": 0.55,
                                      "shiba_inu": 0.39, "wolf": 0.80}

_SIDED = {
    "FrontUpperLeg": "Leg1", "FrontLowerLeg": "Leg2", "IKFrontLeg": "Leg3", "FF": "Foot",
    "BackLeg": "LegBack1", "BackUpperLeg": "LegBack2", "BackLowerLeg": "LegBack3", "IKBackLeg": "FootBack",
    "FFB": "FootBack", "Ear1": "Ear", "Ear2": "Ear", "Ear3": "Ear", "Ear4": "Ear",
}
# Artist bone → our joint (weights and rotations). Bones not listed (PoleTarget*, helpers) carry nothing. The tail bones
# are not listed: their count varies (3 to 8), see :func:`bone_to_joint`.
BONE_MAP: dict[str, str] = {
    "Body": "root", "Back": "pelvis0", "Torso": "spine0", "Torso2": "spine2", "Torso3": "spine3",
    "FrontShoulder.L": "spine3", "FrontShoulder.R": "spine3", "BackShoulder.L": "root", "BackShoulder.R": "root",
    "Neck1": "Neck", "Neck2": "Neck", "Neck3": "Neck", "Head": "Head",
    **{f"{a}.{s}": (("L" if s == "L" else "R") + b) for a, b in _SIDED.items() for s in ("L", "R")},
}
JOINT_SOURCES: dict[str, str] = {
    "root": "midpoint of BackLeg.L/.R heads", "spine3": "Torso3 head",
    **{n: "spine polyline root→Torso→Torso2→Torso3 at equal arc length"
       for n in ("pelvis0", "spine", "spine0", "spine1", "spine2")},
    "Neck": "Neck1 head", "Head": "Head head", "Mouth": "front-most head-weighted vertices (centroid), x = 0",
    **{f"{s}Ear": f"Ear1.{s} head" for s in "LR"},
    **{f"{s}Leg1": f"FrontUpperLeg.{s} head" for s in "LR"}, **{f"{s}Leg2": f"FrontLowerLeg.{s} head" for s in "LR"},
    **{f"{s}Leg3": f"IKFrontLeg.{s} head" for s in "LR"},
    **{f"{s}Foot": f"lowest 30 % of FF.{s}-weighted vertices (centroid)" for s in "LR"},
    **{f"{s}LegBack1": f"BackLeg.{s} head" for s in "LR"}, **{f"{s}LegBack2": f"BackUpperLeg.{s} head" for s in "LR"},
    **{f"{s}LegBack3": f"BackLowerLeg.{s} head" for s in "LR"}, **{f"{s}FootBack": f"IKBackLeg.{s} head" for s in "LR"},
    **{f"Tail{k}": "artist tail polyline (Tail1 head … last tail head, tip vertex) at equal arc length, k/7"
       for k in range(1, 8)},
}
assert set(JOINT_SOURCES) == set(JOINT_NAMES)


def data_dir() -> Path:
    """``$KIRIN_QUATERNIUS`` or ``../shared/data/quaternius`` beside the repository."""
    env = os.environ.get("KIRIN_QUATERNIUS")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[3] / "shared" / "data" / "quaternius"


@dataclass
class QuaterniusAsset:
    species: str
    vertices: np.ndarray          # (V, 3) welded, metres, Kirin frame
    faces: np.ndarray             # (F, 3)
    bone_names: list[str]         # the skin's joints (artist bones)
    bone_heads: np.ndarray        # (B, 3) world rest heads, metres, Kirin frame
    bone_parents: list[int]       # index into bone_names, −1 when the parent is not a skin joint
    skin_weights: np.ndarray      # (V, B) dense, rows sum to 1
    joints: np.ndarray            # (35, 3) our rest joints through the bone map
    scale: float                  # metres per file unit

    def bone_head(self, name: str) -> np.ndarray:
        try:
            return self.bone_heads[self.bone_names.index(name)]
        except ValueError:
            raise KirinError(f"The {self.species} asset has no bone {name!r}.") from None

    def joint_weights(self) -> np.ndarray:
        """(V, 35) the artist skin weights summed onto our joints through :data:`BONE_MAP`."""
        out = np.zeros((len(self.vertices), NUM_JOINTS))
        for b, name in enumerate(self.bone_names):
            j = bone_to_joint(name, self.bone_names)
            if j is not None:
                out[:, JOINT_INDEX[j]] += self.skin_weights[:, b]
        s = out.sum(1, keepdims=True)
        return np.where(s > 0, out / np.maximum(s, 1e-12), 0.0)


def tail_bones(bone_names: list[str]) -> list[str]:
    """The artist tail chain Tail1 … Tailn present in a rig."""
    out = []
    while f"Tail{len(out) + 1}" in bone_names:
        out.append(f"Tail{len(out) + 1}")
    if not out:
        raise KirinError("The asset has no tail bones (Tail1 …), so it is not a Quaternius quadruped rig.")
    return out


def bone_to_joint(name: str, bone_names: list[str]) -> str | None:
    """Our joint for an artist bone of a rig (None for helpers that carry nothing)."""
    if name in BONE_MAP:
        return BONE_MAP[name]
    if name.startswith("Tail") and name[4:].isdigit():
        n = len(tail_bones(bone_names))
        k = int(name[4:])
        return f"Tail{1 + (7 * (k - 1)) // n}" if 1 <= k <= n else None
    return None


def _arc_points(poly: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    t = fractions * cum[-1]
    return np.stack([np.interp(t, cum, poly[:, c]) for c in range(3)], axis=1)


def rest_joints(asset: QuaterniusAsset) -> np.ndarray:
    """Our 35 rest joints (35, 3) for a loaded asset, by :data:`JOINT_SOURCES`."""
    h = asset.bone_head
    v, w = asset.vertices, asset.skin_weights
    J = np.zeros((NUM_JOINTS, 3))
    root = 0.5 * (h("BackLeg.L") + h("BackLeg.R"))
    root[0] = 0.0
    J[JOINT_INDEX["root"]] = root
    poly = np.stack([root, h("Torso"), h("Torso2"), h("Torso3")])
    for k, n in enumerate(("pelvis0", "spine", "spine0", "spine1", "spine2")):
        J[JOINT_INDEX[n]] = _arc_points(poly, np.array([(k + 1) / 6.0]))[0]
    J[JOINT_INDEX["spine3"]] = h("Torso3")
    J[JOINT_INDEX["Neck"]] = h("Neck1")
    J[JOINT_INDEX["Head"]] = h("Head")
    for s in "LR":
        if f"Ear1.{s}" in asset.bone_names:
            J[JOINT_INDEX[f"{s}Ear"]] = h(f"Ear1.{s}")
        else:
            hw = w[:, asset.bone_names.index("Head")] > 0.5
            side = np.flatnonzero(hw & ((v[:, 0] > 0) if s == "L" else (v[:, 0] < 0)))
            out = side[np.argsort(-np.abs(v[side, 0]))[:max(1, int(0.08 * side.size))]]
            J[JOINT_INDEX[f"{s}Ear"]] = 0.5 * (h("Head") + v[out].mean(0))
        J[JOINT_INDEX[f"{s}Leg1"]] = h(f"FrontUpperLeg.{s}")
        J[JOINT_INDEX[f"{s}Leg2"]] = h(f"FrontLowerLeg.{s}")
        J[JOINT_INDEX[f"{s}Leg3"]] = h(f"IKFrontLeg.{s}")
        J[JOINT_INDEX[f"{s}LegBack1"]] = h(f"BackLeg.{s}")
        J[JOINT_INDEX[f"{s}LegBack2"]] = h(f"BackUpperLeg.{s}")
        J[JOINT_INDEX[f"{s}LegBack3"]] = h(f"BackLowerLeg.{s}")
        J[JOINT_INDEX[f"{s}FootBack"]] = h(f"IKBackLeg.{s}")
        wf = w[:, asset.bone_names.index(f"FF.{s}")]
        idx = np.flatnonzero(wf > 0.5)
        if idx.size == 0:
            raise KirinError(f"The {asset.species} asset has no vertices weighted to FF.{s}.")
        low = idx[np.argsort(v[idx, 2])[:max(1, int(np.ceil(0.3 * idx.size)))]]
        J[JOINT_INDEX[f"{s}Foot"]] = v[low].mean(0)
    tails = tail_bones(asset.bone_names)
    last = w[:, asset.bone_names.index(tails[-1])] > 0.5
    tip = v[last][np.argmax(np.linalg.norm(v[last] - h(tails[0]), axis=1))] if last.any() else h(tails[-1])
    poly = np.stack([h(t) for t in tails] + [tip])
    pts = _arc_points(poly, np.arange(7) / 7.0)
    for k in range(7):
        J[JOINT_INDEX[f"Tail{k + 1}"]] = pts[k]
    head_w = w[:, asset.bone_names.index("Head")]
    hv = v[head_w > 0.5]
    length = np.ptp(hv[:, 1])
    front = hv[hv[:, 1] < hv[:, 1].min() + 0.08 * length]
    mouth = front.mean(0)
    mouth[0] = 0.0
    J[JOINT_INDEX["Mouth"]] = mouth
    return J


def load_asset(species: str, folder: str | os.PathLike | None = None) -> QuaterniusAsset:
    """Load one shared Quaternius species (see :data:`SPECIES`) in Kirin's frame, in metres."""
    key = species.strip().lower().replace(" ", "_").replace("-", "_")
    key = {"shiba": "shiba_inu", "shibainu": "shiba_inu", "dog": "husky"}.get(key, key)
    if key not in FILES:
        raise KirinError(f"Unknown Quaternius species {species!r}; known: {', '.join(SPECIES)}.")
    path = Path(folder or data_dir()) / FILES[key]
    g = load_gltf(path)
    node = g.skinned_mesh_node()
    n = g.nodes[node]
    world = g.world_matrices()
    mesh = g.mesh(n.mesh, weld=True)
    skin = g.skins[n.skin]
    # Skinned vertices live in the mesh node's frame at bind time; bring them to world (usually identity).
    pos = mesh.positions @ world[node][:3, :3].T + world[node][:3, 3]
    verts = y_up_to_z_up(pos)
    names = [g.nodes[j].name for j in skin.joints]
    heads = y_up_to_z_up(world[skin.joints][:, :3, 3])
    jset = {j: i for i, j in enumerate(skin.joints)}
    parents = [jset.get(g.nodes[j].parent, -1) for j in skin.joints]
    W = np.zeros((len(verts), len(names)))
    np.add.at(W, (np.repeat(np.arange(len(verts)), mesh.joints.shape[1]), mesh.joints.ravel()), mesh.weights.ravel())
    W /= np.maximum(W.sum(1, keepdims=True), 1e-12)
    # Centre on x = 0, stand on z = 0, scale to metres by the withers height (top of the torso over the shoulders).
    torso = [names.index(b) for b in ("Torso2", "Torso3") if b in names]
    dominant = np.argmax(W, axis=1)
    top = verts[np.isin(dominant, torso), 2].max()
    shift = np.array([0.5 * (verts[:, 0].min() + verts[:, 0].max()), 0.0, verts[:, 2].min()])
    scale = WITHERS_HEIGHT_M[key] / (top - shift[2])
    verts = (verts - shift) * scale
    heads = (heads - shift) * scale
    asset = QuaterniusAsset(species=key, vertices=verts, faces=mesh.faces, bone_names=names, bone_heads=heads,
                            bone_parents=parents, skin_weights=W, joints=np.zeros((NUM_JOINTS, 3)), scale=scale)
    asset.joints = rest_joints(asset)
    return asset
