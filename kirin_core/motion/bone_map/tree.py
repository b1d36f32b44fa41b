"""The effective tree of a rig (step 1 of the method in :mod:`kirin_core.motion.bone_map`): helper bones left out,
deforming bones re-hung under their helper chain's twin, a second root (an IK control) joined to the leg it ends —
with the undirected walks the mapper needs, and the small geometric helpers (bone length, point-to-segment distance,
arc-length fractions) shared by mapping and placement."""
from __future__ import annotations

import numpy as np

from .skeleton_types import RigSkeleton, topological_order

ATTACH = 0.05                # a second root joins the bone whose line passes within this fraction of H …
ATTACH_LEAF = 0.20           # … or this, for a leaf (an IK control can rest off its leg's end: the alpaca's do)


# ---- tree helpers -------------------------------------------------------------------------------------------
class _Tree:
    """The effective tree (step 1 of the package docstring) with undirected neighbours."""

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


def _arc_fractions(points: np.ndarray) -> np.ndarray:
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    return cum / max(cum[-1], 1e-12)
