"""The automatic bone map (:func:`auto_bone_map`, steps 2–7 of the method in :mod:`kirin_core.motion.bone_map`):
feet, body axis and sides, leg joints by height, spine, neck, head, jaw, ears and tail, found from the effective tree
and the rest geometry, with the thresholds that tune it. Names only break ties."""
from __future__ import annotations

import itertools
import re

import numpy as np

from ...body.skeleton import JOINT_NAMES
from ...errors import KirinError
from .skeleton_types import FRONT_FRACTIONS, HIND_FRACTIONS, LEG_JOINTS, SPINE_JOINTS, TAIL_JOINTS, BoneMap, RigSkeleton
from .tree import _arc_fractions, _length, _Tree

UNMAPPED_COST = 0.5          # per leg joint left without a bone (in units of the height fraction)
UNMAPPED_PAW_COST = 0.25    # … or per paw left without a bone (it then sits at the tip of the leg's last bone)
STRAIGHT_COST = 0.15         # … and per leg joint put where the chain runs straight on (within 1°: a split bone)
MIDLINE = 0.04              # a jaw lies within this fraction of H of the midline
LOW_FEET = 0.15              # paw candidates: leaf ends within this fraction of H above the lowest point
SAME_FOOT = 0.30             # two paw candidates share a foot when their common ancestor is below this fraction of H


def _side_hint(name: str) -> int:
    """+1 for a left-looking name, −1 for a right-looking one, 0 when the name says nothing (the weak tie-breaker)."""
    low = name.lower()
    if re.search(r"(\.|_|-|\b)(l|left)(\.\d+)?$|^(l|left)[_.\-]|left", low):
        return 1
    if re.search(r"(\.|_|-|\b)(r|right)(\.\d+)?$|^(r|right)[_.\-]|right", low):
        return -1
    return 0


def _spread(points_frac: np.ndarray, targets: np.ndarray) -> list[int | None]:
    """Monotone matching of target fractions (n,) to point fractions (m,): for each target the index of its point or
    None, every point used at most once, first and last targets pinned to the first and last points when m ≥ 2,
    the summed |Δfraction| minimal (a small dynamic programme)."""
    m, n = len(points_frac), len(targets)
    if m == 0:
        return [None] * n
    if m == 1:
        return [0] + [None] * (n - 1)
    out: list[int | None] = [None] * n
    out[0], out[-1] = 0, m - 1
    inner_p = list(range(1, m - 1))
    inner_t = list(range(1, n - 1))
    if not inner_p or not inner_t:
        return out
    # DP over inner targets and inner points: cost of pairing, skipping either side is free (fewer pairs than the
    # shorter side is never better, so pairs = min(len) is enforced by a large skip cost of the shorter side).
    short_t = len(inner_t) <= len(inner_p)
    big = 1e6
    a, b = len(inner_t), len(inner_p)
    cost = np.full((a + 1, b + 1), np.inf)
    cost[0, :] = 0.0 if short_t else np.arange(b + 1) * big
    cost[:, 0] = np.arange(a + 1) * big if short_t else 0.0
    cost[0, 0] = 0.0
    choice = np.zeros((a + 1, b + 1), int)
    for i in range(1, a + 1):
        for j in range(1, b + 1):
            pair = cost[i - 1, j - 1] + abs(targets[inner_t[i - 1]] - points_frac[inner_p[j - 1]])
            skip_t = cost[i - 1, j] + (big if short_t else 0.0)
            skip_p = cost[i, j - 1] + (0.0 if short_t else big)
            k = int(np.argmin([pair, skip_t, skip_p]))
            cost[i, j] = (pair, skip_t, skip_p)[k]
            choice[i, j] = k
    i, j = a, b
    while i > 0 and j > 0:
        k = choice[i, j]
        if k == 0:
            out[inner_t[i - 1]] = inner_p[j - 1]
            i, j = i - 1, j - 1
        elif k == 1:
            i -= 1
        else:
            j -= 1
    return out



# ---- the map ------------------------------------------------------------------------------------------------
def auto_bone_map(rig: RigSkeleton) -> BoneMap:
    """Map a rig's bones onto Kirin's 35 joints (method in the package docstring); one KirinError sentence for a rig
    that is not a quadruped or whose legs cannot be found."""
    t = _Tree(rig)
    where = rig.where
    heads, tails = rig.heads, rig.tails
    names = rig.names
    n = len(names)
    if t.in_main.sum() < 8:
        raise KirinError(f"{where} has only {int(t.in_main.sum())} connected bones; a quadruped rig needs legs, a "
                         f"spine and a head.")
    H = t.height
    leaves = [i for i in range(n) if t.use[i] and t.in_main[i] and not t.kids[i] and i != t.main]
    low = [i for i in leaves if tails[i, 2] < t.ground + LOW_FEET * H]
    # 2. paws: clusters of low leaves sharing a low ancestor
    clusters: list[list[int]] = []
    for i in sorted(low, key=lambda k: tails[k, 2]):
        for c in clusters:
            if heads[t.lca(c[0], i), 2] < t.ground + SAME_FOOT * H:
                c.append(i)
                break
        else:
            clusters.append([i])
    legs = []
    for c in clusters:
        foot = c[0]
        for other in c[1:]:
            foot = t.lca(foot, other)
        others = {k for o in clusters if o is not c for k in o}
        top = foot
        while t.parent[top] >= 0 and not (set(t.subtree(int(t.parent[top]))) & others):
            top = int(t.parent[top])
        attach = int(t.parent[top])
        chain = t.path(top, foot)
        if attach < 0 or len(chain) < 1:
            continue
        legs.append(dict(chain=chain, attach=attach, paw=c, top=top,
                         drop=float(heads[top, 2] - tails[c[0], 2])))
    if len(legs) == 2:
        raise KirinError(f"{where} has two legs reaching the ground, not four: it looks like a biped, and Kirin's "
                         f"motion needs a quadruped.")
    if len(legs) < 4:
        raise KirinError(f"{where}'s four legs cannot be found: {len(legs)} bone chain(s) end near the ground "
                         f"(a quadruped rig standing in its rest pose has four).")
    if len(legs) > 4:                                   # a tail or ornament that reaches the floor: keep the longest
        legs = sorted(legs, key=lambda g: -g["drop"])[:4]
    # 3. body axis and sides from the legs' tops
    tops = np.array([heads[g["chain"][0], :2] for g in legs])
    centre = tops.mean(0)
    u, s, vt = np.linalg.svd(tops - centre)
    axis = vt[0] / np.linalg.norm(vt[0])
    if s[0] < 1e-9 or s[1] > 0.95 * s[0]:              # a square stance: take Kirin's convention
        axis = np.array([0.0, -1.0])
    if axis @ np.array([0.0, -1.0]) < 0:
        axis = -axis
    proj = (tops - centre) @ axis
    order = np.argsort(-proj)
    front, hind = [legs[k] for k in order[:2]], [legs[k] for k in order[2:]]

    def attachment(pair):
        a, b = pair[0]["attach"], pair[1]["attach"]
        return a if a == b else t.lca(a, b)

    a_front, a_hind = attachment(front), attachment(hind)
    # is the head on the other side? compare how high each end's branches reach (the head is carried high)
    blocked_legs = {k for g in legs for k in g["chain"]} | {k for g in legs for k in t.subtree(g["chain"][-1])}
    spine_path = t.path(a_hind, a_front) if a_hind != a_front else [a_front]
    fwd3 = np.array([axis[0], axis[1], 0.0])

    def end_cues(start: int, sign: float) -> tuple[float, bool]:
        """How high the branches beyond one attachment reach, and whether they hold a mirrored pair (ears)."""
        blocked = blocked_legs | set(spine_path) - {start}
        p = t.farthest_path(start, blocked, lambda m, _: sign * float(max(heads[m] @ fwd3, tails[m] @ fwd3)))
        if not p:
            return -np.inf, False
        region = {k for q in p for k in t.subtree(q) if t.depth[q] > t.depth[start]} | set(p)
        pts = np.concatenate([heads[list(region)], tails[list(region)]])
        side = np.cross([0.0, 0.0, 1.0], fwd3)
        return float(pts[:, 2].max()), _find_ears(t, p, region, side, float(np.r_[centre, 0.0] @ side)) is not None

    if a_hind != a_front:
        # the −Y convention placed the front; the head's cues (carried higher, ears) must both say otherwise to flip
        up_f, ears_f = end_cues(a_front, 1.0)
        up_h, ears_h = end_cues(a_hind, -1.0)
        keep = 1 + (up_f >= up_h) + (ears_f and not ears_h)
        flip = (up_h > up_f + 0.05 * H) + (ears_h and not ears_f)
        if flip > keep:
            axis, fwd3 = -axis, -fwd3
            front, hind = hind, front
            a_front, a_hind = a_hind, a_front
            spine_path = spine_path[::-1]
    left = np.cross([0.0, 0.0, 1.0], fwd3)
    joints: dict[str, str | None] = {j: None for j in JOINT_NAMES}
    chains: dict[str, list[str]] = {}

    def side_of(g) -> float:
        v = float((heads[g["chain"][0]] - np.r_[centre, 0.0]) @ left)
        return v if abs(v) > 1e-3 * H else float(_side_hint(names[g["chain"][0]]))

    for pair, tag, fr in ((front, "F", FRONT_FRACTIONS), (hind, "B", HIND_FRACTIONS)):
        pair = sorted(pair, key=side_of, reverse=True)   # left first
        att = a_front if tag == "F" else a_hind
        picks = _pair_leg_joints([g["chain"] for g in pair], heads, tails, float(heads[att, 2]), fr)
        for g, s_tag, picked in zip(pair, "LR", picks):
            key = f"{s_tag}{tag}"
            chains[key] = [names[k] for k in g["chain"]]
            for jn, b in zip(LEG_JOINTS[key], picked):
                joints[jn] = None if b is None else names[b]
    # 5. spine
    joints["root"] = names[a_hind]
    if a_front != a_hind:
        joints["spine3"] = names[a_front]
        pts = heads[spine_path]
        picks = _spread(_arc_fractions(pts), np.linspace(0.0, 1.0, len(SPINE_JOINTS)))
        for jn, k in zip(SPINE_JOINTS[1:-1], picks[1:-1]):
            joints[jn] = None if k is None else names[spine_path[k]]
    chains["spine"] = [names[k] for k in spine_path]
    # 6. neck and head: the path from the front attachment to the front-most point
    blocked = blocked_legs | set(spine_path) - {a_front}
    if a_front == a_hind:
        blocked = blocked_legs
    neck = t.farthest_path(a_front, blocked, lambda m, _: float(max(heads[m] @ fwd3, tails[m] @ fwd3)))
    neck = [k for k in neck if t.parent[k] >= 0]
    region = set()
    for k in neck:
        region.update(t.subtree(k))
    mid = float(np.r_[centre, 0.0] @ left)
    ears = _find_ears(t, neck, region, left, mid)
    head_bone = None
    if neck:
        if ears is not None:
            ear_parent = int(t.parent[ears[0]])
            if ear_parent not in neck and neck[-1] in t.ancestors(ear_parent):   # the path stopped short of it
                neck = neck + t.path(neck[-1], ear_parent)[1:]
            upto = neck.index(ear_parent) if ear_parent in neck else len(neck) - 1
            head_bone = neck[upto]
            # ears hung from the neck's last bone (the canid Quaternius rigs): the skull bone that starts behind
            # the ear bases is the head (not past a hub: a head with jaw, eyes, … keeps them)
            ear_base = float(np.mean([heads[e] @ fwd3 for e in ears]))
            while (upto + 1 < len(neck) and len(t.kids[neck[upto]]) <= 3 and t.parent[neck[upto + 1]] == neck[upto]
                   and heads[neck[upto + 1]] @ fwd3 <= ear_base
                   and heads[neck[upto + 1], 2] >= heads[neck[upto], 2] - 0.02 * H):     # (not down into a jaw)
                upto += 1
                head_bone = neck[upto]
            p = int(t.parent[head_bone])
            # a short face hub (many small children) under the skull bone: the skull bone is the head
            if (upto > 0 and p == neck[upto - 1] and len(t.kids[head_bone]) >= 4
                    and _length(rig, head_bone) < _length(rig, p)):
                head_bone = p
        else:
            hub = next((i for i, k in enumerate(neck) if len(t.kids[k]) >= 3), len(neck) - 1)
            head_bone = neck[hub]
        joints["Head"] = names[head_bone]
        hi = neck.index(head_bone)
        if hi > 0:
            joints["Neck"] = names[neck[0]]
        chains["neck"] = [names[k] for k in neck[:hi + 1]]
        jaw = _find_jaw(t, head_bone, set(ears or []), neck[:hi + 1], fwd3, left, mid)
        if jaw is not None:
            joints["Mouth"] = names[jaw]
    if ears is not None:
        joints["LEar"], joints["REar"] = names[ears[0]], names[ears[1]]
        chains["ears"] = [names[ears[0]], names[ears[1]]]
    # 7. tail: the path from the hind attachment to the back-most point, its downward bones spread over Tail1..7
    blocked = blocked_legs | set(spine_path) - {a_hind} | region
    behind = float(-(heads[a_hind] @ fwd3)) + 0.05 * H

    def tail_score(m: int, length: float) -> float:         # the longest chain that ends behind the hips (a curled
        back = float(-min(heads[m] @ fwd3, tails[m] @ fwd3))  # tail's tip need not be its back-most point)
        return length if back > behind else -np.inf

    tail = t.farthest_path(a_hind, blocked, tail_score)
    down = [k for i, k in enumerate(tail) if t.parent[k] == (tail[i - 1] if i else a_hind)]   # bones run root→tip
    start_back = float(-(heads[a_hind] @ fwd3))
    if down and float(-(tails[down[-1]] @ fwd3)) > start_back + 0.05 * H:
        picks = _spread(_arc_fractions(heads[down]) if len(down) > 1 else np.zeros(1), np.linspace(0.0, 1.0, 7))
        for jn, k in zip(TAIL_JOINTS, picks):
            joints[jn] = None if k is None else names[down[k]]
        chains["tail"] = [names[k] for k in down]
    return BoneMap(joints=joints, chains=chains, forward=fwd3, source="auto")


def _leg_costs(chain: list[int], heads: np.ndarray, tails: np.ndarray, attach_z: float,
               fractions: np.ndarray) -> tuple[list[int], dict[tuple[int, ...], float]]:
    """Step 4 of the package docstring for one leg chain: its candidate bones (top bones that do not descend left
    out) and the cost of every ordered choice of bones (−1: none) for Kirin's four leg joints."""
    start = 0
    while start < len(chain) - 1:
        d = tails[chain[start]] - heads[chain[start]]
        if d[2] < -0.5 * np.linalg.norm(d):           # it descends: the leg proper starts here
            break
        start += 1
    cand = chain[start:]
    ground = min(float(heads[chain, 2].min()), float(tails[chain[-1], 2]))   # this leg's own lowest point
    z = heads[cand, 2] - ground
    # a joint where the chain runs straight on (a twist bone split in two) is a poor place for a Kirin joint
    straight = np.zeros(len(cand))
    for i in range(1, len(cand)):
        a, b = tails[cand[i - 1]] - heads[cand[i - 1]], tails[cand[i]] - heads[cand[i]]
        cos = a @ b / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-12)
        straight[i] = STRAIGHT_COST if cos > np.cos(np.deg2rad(1.0)) else 0.0
    rel = fractions / fractions[0]                     # Kirin's leg joints' heights as fractions of its top's
    costs: dict[tuple[int, ...], float] = {}
    for combo in itertools.product(range(-1, len(cand)), repeat=4):
        used = [c for c in combo if c >= 0]
        if combo[0] < 0 or any(q <= p for p, q in zip(used, used[1:])):   # the top joint always has a bone
            continue
        top = max(float(z[combo[0]]), 1e-9)
        cost = 2.0 * abs(top / max(attach_z - ground, 1e-9) - fractions[0])   # the top's height under the spine
        cost += sum(abs(z[c] / top - f) + straight[c] if c >= 0 else UNMAPPED_COST
                    for c, f in zip(combo[1:3], rel[1:3]))
        # a paw without a bone of its own sits at the end of the leg's last bone: a cheaper gap than a missing joint
        cost += abs(z[combo[3]] / top - rel[3]) + straight[combo[3]] if combo[3] >= 0 else UNMAPPED_PAW_COST
        costs[combo] = cost
    return cand, costs


def _pair_leg_joints(chains: list[list[int]], heads: np.ndarray, tails: np.ndarray, attach_z: float,
                     fractions: np.ndarray) -> list[list[int | None]]:
    """Kirin's leg joints → bones for a left/right pair: the same choice on both sides when their chains match."""
    found = [_leg_costs(c, heads, tails, attach_z, fractions) for c in chains]
    if len(found) == 2 and len(found[0][0]) == len(found[1][0]):
        both = {k: found[0][1][k] + found[1][1][k] for k in found[0][1]}
        best = min(both, key=both.get)
        return [[cand[c] if c >= 0 else None for c in best] for cand, _ in found]
    return [[cand[c] if c >= 0 else None for c in min(costs, key=costs.get)] for cand, costs in found]


def _find_ears(t: _Tree, neck: list[int], region: set[int], left: np.ndarray,
               mid: float = 0.0) -> tuple[int, int] | None:
    """(left, right) first bones of the mirrored sibling chains of the head region that reach highest, or None
    (``mid``: the midline's coordinate along ``left``)."""
    heads, tails = t.rig.heads - mid * left, t.rig.tails - mid * left
    H = t.height
    best, best_z = None, -np.inf
    on_neck = set(neck)
    for p in region:
        kids = [k for k in t.kids[p] if k not in on_neck]
        for a, b in itertools.combinations(kids, 2):
            xa, xb = heads[a] @ left, heads[b] @ left
            if abs(xa) < 0.01 * H or xa * xb >= 0:
                continue
            mirror = heads[b] - 2 * (heads[b] @ left) * left
            if np.linalg.norm(mirror - heads[a]) > 0.15 * H:
                continue
            # both chains must reach high (a pair is as high as its lower member), the better mirror first
            z = min(float(np.max(np.r_[heads[t.subtree(a), 2], tails[t.subtree(a), 2]])),
                    float(np.max(np.r_[heads[t.subtree(b), 2], tails[t.subtree(b), 2]])))
            z -= 0.1 * float(np.linalg.norm(mirror - heads[a]))
            if z > best_z:
                best, best_z = ((a, b) if xa > 0 else (b, a)), z
    return best


def _find_jaw(t: _Tree, head: int, ears: set[int], neck: list[int], fwd3: np.ndarray,
              left: np.ndarray, mid: float = 0.0) -> int | None:
    """A forward-pointing midline chain of the head below its pivot (the jaw), or None."""
    heads, tails = t.rig.heads - mid * left, t.rig.tails - mid * left
    H = t.height
    best, best_len = None, 0.0
    for k in t.subtree(head):
        if k == head or k in ears or k in neck:
            continue
        d = tails[k] - heads[k]
        length = float(np.linalg.norm(d))
        if length < 1e-9 or abs(heads[k] @ left) > MIDLINE * H or abs(tails[k] @ left) > MIDLINE * H:
            continue
        if heads[k, 2] >= heads[head, 2] or (heads[k] - heads[head]) @ fwd3 <= 0:   # below and before the pivot
            continue
        if len(t.kids[k]) >= 3:                              # a face hub, not a jaw
            continue
        chain_len, c = length, k
        while len(t.kids[c]) == 1:                           # the jaw's own chain (jaw, chin, …)
            c = t.kids[c][0]
            chain_len += _length(t.rig, c)
        if chain_len > best_len:
            best, best_len = k, chain_len
    return best
