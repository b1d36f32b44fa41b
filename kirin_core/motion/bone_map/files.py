"""A bone map checked and on disk: :func:`check_covers_legs` (a map must give every leg bones),
:func:`bone_map_from_json` (the JSON form, or a plain ``{joint: bone}`` object, checked against the rig), and
:func:`read_bone_map` / :func:`write_bone_map` (the file, one sentence for a bad one, written atomically)."""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ...body.skeleton import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS
from ...errors import KirinError
from .auto_map import auto_bone_map
from .skeleton_types import FORMAT_NAME, FORMAT_VERSION, LEG_JOINTS, BoneMap, RigSkeleton
from .tree import _Tree

# ---- checks and files --------------------------------------------------------------------------------------------
def check_covers_legs(bmap: BoneMap, where: str = "the bone map") -> None:
    """Refuse a map that leaves a leg without bones (one sentence)."""
    for key, js in LEG_JOINTS.items():
        if not bmap.joints.get(js[0]) or not (bmap.joints.get(js[1]) or bmap.joints.get(js[2])):
            raise KirinError(f"{where} does not cover the legs: {js[0]} and {js[1]}/{js[2]} need bones, and the "
                             f"{'front' if key.endswith('F') else 'hind'} {'left' if key[0] == 'L' else 'right'} "
                             f"leg has none.")
    if not bmap.joints.get("root"):
        raise KirinError(f"{where} must map Kirin's 'root' joint to the rig's hip or root bone.")


def bone_map_from_json(data: dict, rig: RigSkeleton | None = None, where: str = "The bone map") -> BoneMap:
    """A map from its JSON form (what :meth:`BoneMap.to_json` writes, or a plain ``{joint: bone}`` object), checked
    against the rig's bone names."""
    if not isinstance(data, dict):
        raise KirinError(f"{where} must be a JSON object.")
    if "format" in data:
        if data.get("format") != FORMAT_NAME:
            raise KirinError(f"{where} is not a Kirin bone map (its 'format' is {data.get('format')!r}).")
        if data.get("version") != FORMAT_VERSION:
            raise KirinError(f"{where} is bone-map version {data.get('version')}; this Kirin reads version "
                             f"{FORMAT_VERSION}.")
        joints = data.get("joints")
    elif data.get("skeleton") == "SMAL-35" and isinstance(data.get("bones"), dict):
        joints = data["bones"]             # the naming map an export writes beside a renamed Kirin rig (export.py)
    else:
        joints = data
    if not isinstance(joints, dict):
        raise KirinError(f"{where} has no 'joints' object.")
    bad = [k for k in joints if k not in JOINT_INDEX]
    if bad:
        raise KirinError(f"{where} names {bad[0]!r}, which is not one of Kirin's {NUM_JOINTS} joints.")
    if any(v is not None and not isinstance(v, str) for v in joints.values()):
        raise KirinError(f"{where} must give a bone name or null for each joint.")
    if rig is not None:
        missing = [v for v in joints.values() if v and v not in rig.index]
        if missing:
            raise KirinError(f"{where} names the bone {missing[0]!r}, which {rig.where} does not have.")
    chains = data.get("chains", {}) if "format" in data else {}
    forward = np.asarray(data.get("forward", [0.0, -1.0, 0.0]), dtype=np.float64) if "format" in data else None
    out = BoneMap(joints={j: joints.get(j) or None for j in JOINT_NAMES}, source="file")
    if rig is not None:
        auto = None
        if not chains or forward is None:
            try:
                auto = auto_bone_map(rig)
            except KirinError:
                auto = None
        out.chains = {k: list(v) for k, v in chains.items()} if chains else (auto.chains if auto else {})
        out.forward = forward if forward is not None else (auto.forward if auto else out.forward)
        out.chains = _chains_for(out, rig)
    return out


def _chains_for(bmap: BoneMap, rig: RigSkeleton) -> dict[str, list[str]]:
    """Chains consistent with the (possibly edited) joint map: each leg chain runs from its top joint's bone to the
    deepest of its mapped bones (through the effective tree); other chains are kept where their bones exist."""
    t = _Tree(rig)
    idx = rig.index
    out = {k: [b for b in v if b in idx] for k, v in bmap.chains.items()}
    for key, js in LEG_JOINTS.items():
        ids = [idx[bmap.joints[j]] for j in js if bmap.joints.get(j)]
        if len(ids) >= 2:
            deepest = max(ids, key=lambda k: t.depth[k])
            old = [idx[b] for b in out.get(key, [])]
            top = old[0] if old and ids[0] in t.subtree(old[0]) else ids[0]
            end = old[-1] if old and old[-1] in t.subtree(deepest) else deepest
            if top in t.ancestors(end):
                out[key] = [rig.names[k] for k in t.path(top, end)]
    return out


def read_bone_map(path: str | os.PathLike, rig: RigSkeleton | None = None) -> BoneMap:
    """Read a bone-map JSON file (one sentence for an unreadable or wrong one)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise KirinError(f"The bone map {path} does not exist.") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise KirinError(f"The bone map {path} is not readable JSON ({exc.__class__.__name__}).") from None
    return bone_map_from_json(data, rig, where=f"The bone map {path}")


def write_bone_map(bmap: BoneMap, path: str | os.PathLike, overwrite: bool = False) -> Path:
    """Write a bone map as JSON, atomically."""
    from ...fileio import atomic_path
    with atomic_path(path, overwrite) as tmp:
        Path(tmp).write_text(json.dumps(bmap.to_json(), indent=2) + "\n", encoding="utf-8")
    return Path(path)
