"""Kirin's skeleton on a mapped rig, and who turns each bone — the two things the retargeter needs from a bone
map: :func:`rest_joints_from_rig` (Kirin's 35 rest joints placed on the rig), :func:`bone_drivers` (the Kirin joint
that turns every bone) and :func:`bone_aims` (the bone each bone points at while posed)."""
from __future__ import annotations

import numpy as np

from ...body.skeleton import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS
from ...errors import KirinError
from .skeleton_types import (FRONT_FRACTIONS, HIND_FRACTIONS, LEG_JOINTS, SPINE_JOINTS, TAIL_JOINTS, BoneMap,
                             RigSkeleton, topological_order)
from .tree import _arc_fractions, _Tree

# ---- Kirin's skeleton on the rig, and who turns each bone -------------------------------------------------------
def rest_joints_from_rig(rig: RigSkeleton, bmap: BoneMap) -> np.ndarray:
    """(35, 3) Kirin rest joints placed on the rig: a mapped joint at its bone's head (``root`` between the hind
    hips, where Kirin's pelvis pivots), an unmapped one on the rig's chain between its mapped neighbours (a paw at
    the end of its leg, the muzzle at the head bone's far end, missing tail joints along the tail or behind the
    root)."""
    idx = rig.index
    heads, tails = rig.heads, rig.tails
    pos = np.full((NUM_JOINTS, 3), np.nan)
    for j, name in enumerate(JOINT_NAMES):
        b = bmap.joints.get(name)
        if b:
            pos[j] = heads[idx[b]]
    lb, rb = bmap.joints.get("LLegBack1"), bmap.joints.get("RLegBack1")
    if lb and rb:
        mid = 0.5 * (heads[idx[lb]] + heads[idx[rb]])
        pos[0] = mid
    # legs: a missing joint between mapped ones, a missing paw at the end of the chain
    for key, js in LEG_JOINTS.items():
        chain = [idx[b] for b in bmap.chains.get(key, [])]
        end = tails[chain[-1]] if chain else pos[JOINT_INDEX[js[0]]]
        fr = FRONT_FRACTIONS if key.endswith("F") else HIND_FRACTIONS
        ids = [JOINT_INDEX[x] for x in js]
        if np.isnan(pos[ids[-1]]).any():
            pos[ids[-1]] = end
        for k in range(1, 3):
            if np.isnan(pos[ids[k]]).any():
                a = pos[ids[k - 1]]
                nxt = next(i for i in range(k + 1, 4) if not np.isnan(pos[ids[i]]).any())
                b = pos[ids[nxt]]
                w = (fr[k - 1] - fr[k]) / max(fr[k - 1] - fr[nxt], 1e-9)
                pos[ids[k]] = a + w * (b - a)
    fwd = bmap.forward
    # spine: interpolate along root → spine3
    _fill_chain(pos, [JOINT_INDEX[n] for n in SPINE_JOINTS], fallback=lambda k: pos[0] + fwd * 0.05 * k)
    if np.isnan(pos[JOINT_INDEX["Head"]]).any():
        pos[JOINT_INDEX["Head"]] = pos[JOINT_INDEX["spine3"]] + fwd * 0.1 * _scale(pos)
    if np.isnan(pos[JOINT_INDEX["Neck"]]).any():
        pos[JOINT_INDEX["Neck"]] = 0.5 * (pos[JOINT_INDEX["spine3"]] + pos[JOINT_INDEX["Head"]])
    if np.isnan(pos[JOINT_INDEX["Mouth"]]).any():
        h = bmap.joints.get("Head")
        if h:
            sub = [k for k in _descendants(rig, idx[h])] + [idx[h]]
            pts = np.concatenate([heads[sub], tails[sub]])
            pos[JOINT_INDEX["Mouth"]] = pts[np.argmax(pts @ fwd)]
        else:
            pos[JOINT_INDEX["Mouth"]] = pos[JOINT_INDEX["Head"]] + fwd * 0.05 * _scale(pos)
    for e in ("LEar", "REar"):
        if np.isnan(pos[JOINT_INDEX[e]]).any():
            pos[JOINT_INDEX[e]] = pos[JOINT_INDEX["Head"]]
    tail_ids = [JOINT_INDEX[n] for n in TAIL_JOINTS]
    chain = [idx[b] for b in bmap.chains.get("tail", [])]
    if chain:
        poly = np.concatenate([heads[chain], tails[chain[-1:]]])
        fr = _arc_fractions(poly)
        for k, j in enumerate(tail_ids):
            if np.isnan(pos[j]).any():
                # between the mapped neighbours along the polyline
                pos[j] = _along(poly, fr, k / 7.0)
    else:
        for k, j in enumerate(tail_ids):
            pos[j] = pos[0] - fwd * 0.02 * (k + 1) * _scale(pos)
    if np.isnan(pos).any():
        missing = JOINT_NAMES[int(np.argmax(np.isnan(pos).any(1)))]
        raise KirinError(f"Kirin's joint {missing!r} could not be placed on {rig.where}.")
    return pos


def _scale(pos: np.ndarray) -> float:
    p = pos[~np.isnan(pos).any(1)]
    return float(np.linalg.norm(p.max(0) - p.min(0))) if len(p) else 1.0


def _along(poly: np.ndarray, fr: np.ndarray, f: float) -> np.ndarray:
    return np.array([np.interp(f, fr, poly[:, c]) for c in range(3)])


def _fill_chain(pos: np.ndarray, ids: list[int], fallback) -> None:
    known = [i for i, j in enumerate(ids) if not np.isnan(pos[j]).any()]
    for i, j in enumerate(ids):
        if not np.isnan(pos[j]).any():
            continue
        lo = max([k for k in known if k < i], default=None)
        hi = min([k for k in known if k > i], default=None)
        if lo is not None and hi is not None:
            w = (i - lo) / (hi - lo)
            pos[j] = (1 - w) * pos[ids[lo]] + w * pos[ids[hi]]
        elif lo is not None:
            pos[j] = pos[ids[lo]] + (fallback(i) - fallback(lo))
        else:
            pos[j] = fallback(i)


def _descendants(rig: RigSkeleton, b: int) -> list[int]:
    kids: list[list[int]] = [[] for _ in rig.names]
    for i, p in enumerate(rig.parents):
        if p >= 0:
            kids[p].append(i)
    out, stack = [], list(kids[b])
    while stack:
        k = stack.pop()
        out.append(k)
        stack.extend(kids[k])
    return out


def bone_drivers(rig: RigSkeleton, bmap: BoneMap) -> np.ndarray:
    """(B,) the Kirin joint that turns each bone: its own joint when mapped, else its nearest mapped ancestor's in the
    effective tree (an IK foot control follows the leg it ends), else ``root``."""
    t = _Tree(rig)
    idx = rig.index
    own = np.full(len(rig.names), -1)
    for j, name in enumerate(JOINT_NAMES):
        b = bmap.joints.get(name)
        if b:
            own[idx[b]] = j if own[idx[b]] < 0 else own[idx[b]]
    out = np.zeros(len(rig.names), dtype=np.int64)
    order = topological_order(t.parent)
    for i in order:
        if own[i] >= 0:
            out[i] = own[i]
        else:
            p = t.parent[i]
            if p < 0 and rig.parents[i] >= 0:
                p = rig.parents[i]
            out[i] = out[p] if p >= 0 else 0
    return out


def bone_aims(rig: RigSkeleton, bmap: BoneMap, drivers: np.ndarray) -> np.ndarray:
    """(B,) for each bone the bone whose head it points at while posed (−1: none, it turns rigidly with its driver):
    the next bone down its mapped chain (legs, spine, neck, tail; an IK control counts as the next bone of its leg),
    or its only effective child."""
    t = _Tree(rig)
    idx = rig.index
    aim = np.full(len(rig.names), -1, dtype=np.int64)
    for key, chain in bmap.chains.items():
        if key == "ears":
            continue
        ids = [idx[b] for b in chain if b in idx]
        for a, b in zip(ids, ids[1:]):
            if t.parent[b] == a:
                aim[a] = b
    for i in range(len(rig.names)):
        if aim[i] < 0 and len(t.kids[i]) == 1 and t.use[i]:
            aim[i] = t.kids[i][0]
    # a bone whose aim carries the same driver turns rigidly anyway; keep the aim only where it adds something
    return np.where((aim >= 0) & (drivers[np.maximum(aim, 0)] != drivers), aim, -1)
