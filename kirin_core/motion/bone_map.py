"""Which bone of any quadruped rig plays each of Kirin's 35 joints — found from the hierarchy and the rest geometry.

The one automatic bone mapper (DESIGN.md §12 "Any quadruped rig"; it lives beside the one retargeter,
:mod:`kirin_core.motion.retarget`, which is its only user besides BVH import and the add-on). Input: a
:class:`RigSkeleton` — bone names, parents, world rest heads and tails in Kirin's frame (Z up; the animal is expected
to face −Y, but the body axis is measured), optionally which bones deform. Names are never needed: they only break
ties (a ``.L``/``_l``/``Left`` suffix when the geometry cannot tell the sides apart).

Method (every threshold is relative to the rig's height H above its lowest point):

1. **Effective tree.** Non-deforming bones are left out: their children hang from the nearest deforming ancestor,
   or — under a helper chain, like Rigify's generated ``DEF-`` bones under ``ORG-`` ones — from the deforming bone
   that lies on that helper (its twin, within 2 % H). A second root (an IK foot control hanging from the armature,
   as in the Quaternius rigs) joins the leaf whose line (its segment continued to three lengths: a leaf's tail is
   often a guess) passes within 20 % H of its head, else a bone within 5 % H — the leg it ends.
2. **Feet.** Leaves whose end (tail) lies within 15 % H of the lowest bone head are paw candidates; two of them
   belong to one paw when their lowest common ancestor is below 30 % H (the toes of one foot). Each paw's leg climbs
   from the paw to the highest ancestor whose subtree holds no other paw; the bone above is the leg's attachment.
   Four paws are needed (two: a biped; none, one or three: the legs cannot be found).
3. **Body axis, front/back, left/right.** The legs' tops are split into two pairs along their principal horizontal
   axis; the front pair is the one on −Y (Kirin's convention) unless both head cues say the other end — its branches
   reach higher (the head is carried above the tail) and hold a mirrored pair (ears). Left is ``up × forward`` (+X
   for an animal facing −Y).
4. **Leg joints.** Top bones of a leg that do not descend (a clavicle, a pelvis bone) are skipped; the remaining
   bones' heads are matched in order to Kirin's four leg joints by height: the top joint's height as a fraction of
   the attachment's, the others' as fractions of the top's, all above the leg's own lowest point (Kirin's template:
   front 0.86 · 1 / 0.51 / 0.18 / 0.01 — shoulder, carpus or elbow, fetlock or wrist, paw; hind 1.0 · 1 / 0.76 /
   0.45 / 0.14 — hip, stifle, hock, fetlock), minimising the summed difference plus a cost per joint left without a
   bone (less for the paw, which then sits at the leg's tip) and per joint put where the chain runs straight on (a
   split twist bone); the left and right legs get the same choice. So legs of 3, 4, 5 or 6 bones map sensibly.
5. **Spine.** The tree path from the hind legs' attachment (Kirin's ``root``) to the front legs' (``spine3``); the
   path's bones are spread over ``root … spine3`` by arc length (7 Kirin joints over however many bones).
6. **Neck, head, jaw, ears.** From the front attachment, the path to the front-most point. The ears are the mirrored
   pair of sibling chains in that region whose lower member reaches highest; the head is the ears' parent (the next
   bone when the ears hang from the neck's last bone and the skull bone starts behind them; the bone above when the
   ears' parent is a small face hub), or without ears the path's last bone before a hub; ``Neck`` is the path's
   first bone; ``Mouth`` is a forward-pointing midline chain starting below and before the head's pivot (a jaw).
7. **Tail.** From the hind attachment, the longest path (up or down the tree) that ends behind the hips (a curled
   tail's tip need not be its back-most point); its downward bones are spread over ``Tail1 … Tail7`` by arc length.

:func:`auto_bone_map` returns a :class:`BoneMap` (Kirin joint → bone name or None) and refuses a non-quadruped or
legless rig with one sentence. :func:`rest_joints_from_rig` places Kirin's 35 joints on the rig (mapped joints at
their bone's head; the rest on the rig's chains), :func:`bone_drivers` says which Kirin joint turns every bone
(mapped bones: their joint; the others: their nearest mapped ancestor's) — the two things the retargeter needs.
"""
from __future__ import annotations

import itertools
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..body.skeleton import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS, PARENTS
from ..errors import KirinError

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
UNMAPPED_COST = 0.5          # per leg joint left without a bone (in units of the height fraction)
UNMAPPED_PAW_COST = 0.25    # … or per paw left without a bone (it then sits at the tip of the leg's last bone)
STRAIGHT_COST = 0.15         # … and per leg joint put where the chain runs straight on (within 1°: a split bone)
MIDLINE = 0.04              # a jaw lies within this fraction of H of the midline
LOW_FEET = 0.15              # paw candidates: leaf ends within this fraction of H above the lowest point
SAME_FOOT = 0.30             # two paw candidates share a foot when their common ancestor is below this fraction of H
ATTACH = 0.05                # a second root joins the bone whose line passes within this fraction of H …
ATTACH_LEAF = 0.20           # … or this, for a leaf (an IK control can rest off its leg's end: the alpaca's do)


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


# ---- tree helpers -------------------------------------------------------------------------------------------
class _Tree:
    """The effective tree (step 1 of the module docstring) with undirected neighbours."""

    def __init__(self, rig: RigSkeleton):
        n = len(rig.names)
        self.rig = rig
        use = np.ones(n, bool) if rig.deform is None or not rig.deform.any() else rig.deform.copy()
        par = np.full(n, -1)
        for i in range(n):
            p = int(rig.parents[i])
            while p >= 0 and not use[p]:
                p = int(rig.parents[p])
            par[i] = p
        # a deforming bone under a helper chain (Rigify's DEF-thigh under ORG-spine.005): it hangs from the
        # deforming twin of its nearest helper ancestor (the deforming bone lying on that ancestor, within 2 % H)
        scale = max(float(np.ptp(rig.heads[:, 2])), 1e-9)
        for i in range(n):
            if not use[i] or par[i] >= 0 or rig.parents[i] < 0:
                continue
            a = int(rig.parents[i])
            while a >= 0 and par[i] < 0:
                d = (np.linalg.norm(rig.heads - rig.heads[a], axis=1)
                     + np.linalg.norm(rig.tails - rig.tails[a], axis=1))
                d[~use] = np.inf
                d[i] = np.inf
                k = int(np.argmin(d))
                if d[k] < 0.02 * scale and i not in self._up(k, par):             # (no cycle)
                    par[i] = k
                a = int(rig.parents[a])
        self.use = use
        self.ground = float(rig.heads[use, 2].min())    # (a leaf's tail is often a guess, so heads only)
        self.height = max(float(rig.heads[use, 2].max() - self.ground), 1e-9)
        roots = [i for i in range(n) if use[i] and par[i] < 0]
        size = {r: 0 for r in roots}
        for i in range(n):
            if use[i]:
                size[self._root_of(i, par)] += 1
        main = max(roots, key=lambda r: (size[r], -r)) if roots else -1
        self.main = main
        for r in roots:
            if r == main:
                continue
            inside = self._subtree(r, par)
            cand = [b for b in range(n) if use[b] and b not in inside]
            if not cand:
                continue
            # the IK control sits at the end of the leg's last bone, or further along its line (a leaf's tail is
            # often a guess, e.g. its parent's length): the bone's line up to 3 lengths, leaves first
            far = rig.heads[cand] + 3.0 * (rig.tails[cand] - rig.heads[cand])
            d = _segment_distance(rig.heads[r], rig.heads[cand], far)
            has_kids = np.isin(cand, par[use])
            near = np.where(has_kids, d / ATTACH, d / ATTACH_LEAF) / self.height    # < 1: close enough
            k = int(np.argmin(near + 2.0 * has_kids))            # the leaf it ends first, else a bone near
            if near[k] < 1:
                par[r] = cand[k]
        self.parent = par
        self.kids: list[list[int]] = [[] for _ in range(n)]
        for i in range(n):
            if use[i] and par[i] >= 0:
                self.kids[par[i]].append(i)
        self.in_main = np.zeros(n, bool)
        stack = [main] if main >= 0 else []
        while stack:
            k = stack.pop()
            self.in_main[k] = True
            stack.extend(self.kids[k])
        self.depth = np.zeros(n, int)
        for i in topological_order(par):
            self.depth[i] = 0 if par[i] < 0 else self.depth[par[i]] + 1

    @staticmethod
    def _up(i: int, par: np.ndarray) -> set[int]:
        out = {i}
        while par[i] >= 0 and par[i] not in out:
            i = int(par[i])
            out.add(i)
        return out

    @staticmethod
    def _root_of(i: int, par: np.ndarray) -> int:
        while par[i] >= 0:
            i = int(par[i])
        return i

    @staticmethod
    def _subtree(r: int, par: np.ndarray) -> set[int]:
        return {i for i in range(len(par)) if r in _Tree._up(i, par)}

    def subtree(self, r: int) -> list[int]:
        out, stack = [], [r]
        while stack:
            k = stack.pop()
            out.append(k)
            stack.extend(self.kids[k])
        return out

    def ancestors(self, i: int) -> list[int]:
        out = [i]
        while self.parent[out[-1]] >= 0:
            out.append(int(self.parent[out[-1]]))
        return out

    def lca(self, a: int, b: int) -> int:
        up = set(self.ancestors(a))
        for k in self.ancestors(b):
            if k in up:
                return k
        return -1

    def path(self, a: int, b: int) -> list[int]:
        """Bones from a to b through their common ancestor (both included)."""
        c = self.lca(a, b)
        up = self.ancestors(a)
        down = self.ancestors(b)
        return up[:up.index(c) + 1] + list(reversed(down[:down.index(c)]))

    def neighbours(self, i: int) -> list[int]:
        out = list(self.kids[i])
        if self.parent[i] >= 0:
            out.append(int(self.parent[i]))
        return out

    def farthest_path(self, start: int, blocked: set[int], score) -> list[int]:
        """The undirected path from ``start`` (excluded) through unblocked bones to the bone with the best
        ``score(bone, path length to its tail)``; [] if there is none."""
        best, best_s = None, -np.inf
        t_depth = self.depth * self.height
        prev = {start: -1}
        acc = {start: 0.0}
        stack = [start]
        while stack:
            k = stack.pop()
            for m in self.neighbours(k):
                if m in prev or m in blocked:
                    continue
                prev[m] = k
                acc[m] = acc[k] + _length(self.rig, m)
                stack.append(m)
                s = score(m, acc[m]) + 1e-9 * t_depth[m]  # ties (a leaf's guessed tail): the deeper bone
                if s > best_s:
                    best, best_s = m, s
        if best is None:
            return []
        out = [best]
        while prev[out[-1]] != start:
            out.append(prev[out[-1]])
        return out[::-1]


def _length(rig: RigSkeleton, b: int) -> float:
    return float(np.linalg.norm(rig.tails[b] - rig.heads[b]))


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (N,) from a point to N segments a→b."""
    d = b - a
    u = np.clip(np.einsum("nk,nk->n", p - a, d) / np.maximum(np.einsum("nk,nk->n", d, d), 1e-18), 0.0, 1.0)
    return np.linalg.norm(a + u[:, None] * d - p, axis=1)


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


def _arc_fractions(points: np.ndarray) -> np.ndarray:
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    return cum / max(cum[-1], 1e-12)


# ---- the map ------------------------------------------------------------------------------------------------
def auto_bone_map(rig: RigSkeleton) -> BoneMap:
    """Map a rig's bones onto Kirin's 35 joints (method in the module docstring); one KirinError sentence for a rig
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
    """Step 4 of the module docstring for one leg chain: its candidate bones (top bones that do not descend left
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
    from ..fileio import atomic_path
    with atomic_path(path, overwrite) as tmp:
        Path(tmp).write_text(json.dumps(bmap.to_json(), indent=2) + "\n", encoding="utf-8")
    return Path(path)


def rig_from_gltf(path: str | os.PathLike) -> RigSkeleton:
    """The skin of a GLB/glTF as a RigSkeleton without Blender (Kirin's frame: glTF's Y up becomes Z up). Tails are
    placed as Blender's importer places them: along the bone's +Y axis, as long as the distance to its first child's
    head (a leaf: its parent's length)."""
    from ..gltf import load_gltf, y_up_to_z_up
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
    from ..body.bone_frames import bone_rest_frames
    _, heads, tails = bone_rest_frames(rest_joints)
    return RigSkeleton(list(JOINT_NAMES), np.asarray(PARENTS), heads, tails, where="Kirin's skeleton")


__all__ = ["BoneMap", "RigSkeleton", "auto_bone_map", "bone_aims", "bone_drivers", "bone_map_from_json",
           "check_covers_legs", "kirin_rig", "read_bone_map", "rest_joints_from_rig", "rig_from_gltf",
           "topological_order",
           "write_bone_map"]
