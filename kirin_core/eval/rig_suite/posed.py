"""Rest-pose cases from the animals' own clips: the asset's mesh skinned with its own artist skin at one frame of
its own animation (gallop, grazing, lying or sitting, head turned), the landmarks posed by the same frame; the frames
are chosen by rule (:func:`pose_frames`)."""
from __future__ import annotations

import numpy as np

from ...body.skeleton import JOINT_INDEX as JI
from ...body.skinning import linear_blend_skinning
from .assets import Case, _Asset, _asset, _case


_SOURCES: dict[str, object] = {}


def _source(species: str):
    from ...data.quaternius_clips.asset_source import _AssetSource
    if species not in _SOURCES:
        _SOURCES[species] = _AssetSource(species)
    return _SOURCES[species]


def posed_asset(species: str, clip: str, frame: int) -> tuple[np.ndarray, np.ndarray]:
    """The asset's mesh posed with its own artist skin at frame ``frame`` (20 fps, in place) of its own clip, and our
    35 landmarks posed by the same frame (the clips module's virtual source joints). Skinning matrices are the bones'
    world transforms at that frame times their bind-pose inverses, in Kirin's frame and metres."""
    from ...data.quaternius_clips import FPS, LOOPED, world_transforms
    src = _source(species)
    a = _asset(species)
    g = src.g
    ai = src.clip_names.index(clip)
    period = src.period_of(ai)[0] if clip in LOOPED else None
    skin = g.skins[g.nodes[g.skinned_mesh_node()].skin]
    world = world_transforms(g, ai, np.array([frame / FPS]), period=period)[0]
    _, aff = src.to_kirin(world[skin.joints])
    _, aff0 = src.to_kirin(g.world_matrices()[skin.joints])   # the bind pose as in the file (not the IK-corrected)
    mats = aff @ np.linalg.inv(aff0)
    verts = linear_blend_skinning(a.vertices, a.asset.skin_weights, mats[:, :3, :])
    motion = src.sample(clip, cycles=1, root_motion=False)
    return verts, motion.positions[frame]


def _frames(species: str, clip: str) -> np.ndarray:
    return _source(species).sample(clip, cycles=1, root_motion=False).positions


def pose_frames(species: str) -> dict[str, tuple[str, int]]:
    """The frames the pose cases use, chosen by rule from the species' own clips: {case: (clip, frame)}."""
    src = _source(species)
    names = src.clip_names
    out: dict[str, tuple[str, int]] = {}
    if "Gallop" in names:
        P = _frames(species, "Gallop")
        front = P[:, [JI["LFoot"], JI["RFoot"]], 1].mean(1)
        hind = P[:, [JI["LFootBack"], JI["RFootBack"]], 1].mean(1)
        out["pose_gallop"] = ("Gallop", int(np.argmax(hind - front)))     # legs stretched furthest apart
    if "Eating" in names:
        P = _frames(species, "Eating")
        out["pose_grazing"] = ("Eating", int(np.argmin(P[:, JI["Mouth"], 2])))
    sit = [n for n in names if "sit" in n.lower()]
    if sit:
        out["pose_sitting"] = (sit[0], len(_frames(species, sit[0])) - 1)
    if "Death" in names:
        out["pose_lying"] = ("Death", len(_frames(species, "Death")) - 1)
    best = (0.0, None)
    for clip in names:
        low = clip.lower()
        if any(k in low for k in ("death", "gallop", "walk", "jump")):
            continue
        P = _frames(species, clip)
        fwd = P[:, JI["spine3"]] - P[:, JI["root"]]
        head = P[:, JI["Mouth"]] - P[:, JI["Neck"]]
        fh, hh = fwd[:, :2], head[:, :2]
        ok = np.linalg.norm(hh, axis=1) > 0.5 * np.linalg.norm(head, axis=1)      # the head not pointing down
        ang = np.abs(np.arctan2(fh[:, 0] * hh[:, 1] - fh[:, 1] * hh[:, 0], (fh * hh).sum(1)))
        ang = np.where(ok, ang, 0.0)
        k = int(np.argmax(ang))
        if ang[k] > best[0]:
            best = (float(ang[k]), (clip, k))
    if best[1] is not None:
        out["pose_head_turned"] = best[1]
    return out


def _pose_case(a: _Asset, key: str) -> list[Case]:
    frames = pose_frames(a.species)
    if key not in frames:
        return []
    clip, k = frames[key]
    v, lm = posed_asset(a.species, clip, k)
    return [_case(a, key, v, a.faces, np.arange(len(v)), note=f"{clip} frame {k}", landmarks=lm)]


def case_pose_gallop(a: _Asset) -> list[Case]:
    """Rest pose mid-gallop (the most extended frame of the Gallop clip)."""
    return _pose_case(a, "pose_gallop")


def case_pose_grazing(a: _Asset) -> list[Case]:
    """Rest pose grazing (the Eating frame with the mouth lowest)."""
    return _pose_case(a, "pose_grazing")


def case_pose_lying(a: _Asset) -> list[Case]:
    """Rest pose lying on its side (the last frame of Death), or sitting where a sit clip exists."""
    return _pose_case(a, "pose_sitting") + _pose_case(a, "pose_lying")


def case_pose_head_turned(a: _Asset) -> list[Case]:
    """Rest pose with the head turned farthest sideways in the species' standing clips."""
    return _pose_case(a, "pose_head_turned")
