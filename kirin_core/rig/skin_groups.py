"""The joint groups that Kirin's rig and the artists' rigs both resolve, and which of them an artist rig resolves.

The template builder (:mod:`kirin_core.data.template.weights`) follows the artists' segmentation on these groups and
the auto-rig evaluations (:mod:`kirin_core.eval.rig_benchmarks`, :mod:`kirin_core.eval.rig_suite`) measure
dominant-joint agreement on them; both import them from here.
"""
from __future__ import annotations

import numpy as np

from ..body.skeleton import JOINT_INDEX, PARENTS

# The finest partition of our joints that the artist rigs resolve too (their 4 spine bones, one neck/head chain,
# no jaw, ears as one bone each); dominant-joint agreement is measured on these groups.
SHARED_GROUPS: tuple[tuple[str, ...], ...] = (
    ("root",), ("pelvis0", "spine"), ("spine0", "spine1"), ("spine2",), ("spine3",), ("Neck",), ("Head", "Mouth"),
    ("LEar",), ("REar",),
    ("LLeg1",), ("LLeg2",), ("LLeg3", "LFoot"), ("RLeg1",), ("RLeg2",), ("RLeg3", "RFoot"),
    ("LLegBack1",), ("LLegBack2",), ("LLegBack3", "LFootBack"), ("RLegBack1",), ("RLegBack2",), ("RLegBack3", "RFootBack"),
    ("Tail1", "Tail2", "Tail3"), ("Tail4", "Tail5", "Tail6", "Tail7"),
)
MIN_RESOLVED_SHARE = 0.005   # a group an artist rig makes dominant on less of the surface than this is not resolved


def group_weights(weights: np.ndarray) -> np.ndarray:
    """(V, 35) → (V, G) weights summed over :data:`SHARED_GROUPS`."""
    out = np.zeros((len(weights), len(SHARED_GROUPS)))
    for g, names in enumerate(SHARED_GROUPS):
        out[:, g] = weights[:, [JOINT_INDEX[n] for n in names]].sum(1)
    return out


def resolved_groups(artist_weights: np.ndarray, areas: np.ndarray | None = None,
                    min_share: float = MIN_RESOLVED_SHARE) -> np.ndarray:
    """(G,) bool: the groups of :data:`SHARED_GROUPS` an artist rig resolves — those its weights (V, 35) make dominant
    on at least ``min_share`` of the surface (``areas`` per vertex; vertex counts without)."""
    gw = group_weights(artist_weights)
    a = np.ones(len(gw)) if areas is None else np.asarray(areas, dtype=np.float64)
    share = np.bincount(np.argmax(gw, axis=1), weights=a, minlength=len(SHARED_GROUPS)) / max(float(a.sum()), 1e-30)
    return share >= min_share


def resolved_group_map(artist_weights: np.ndarray, areas: np.ndarray | None = None,
                       min_share: float = MIN_RESOLVED_SHARE) -> np.ndarray:
    """(G,) for each of :data:`SHARED_GROUPS` the group it is compared as on an artist rig: itself when the rig
    resolves it, else the nearest group up the joint tree that it resolves.

    A rig resolves a group when its weights make that group the dominant one on at least ``min_share`` of the surface
    (:func:`resolved_groups`). A bone that owns no skin is not a segmentation the artist drew:
    the cow's rig has no ear bones, and the wolf's has ear bones that dominate 0.06 % of its area (2.7–5.2 % on the
    five other rigs with ears, ``scripts/artist_consensus.py``) — both put the ears on the head, so there our ear
    groups are compared as the head."""
    has = resolved_groups(artist_weights, areas, min_share)
    group_of = {JOINT_INDEX[n]: g for g, names in enumerate(SHARED_GROUPS) for n in names}
    out = np.arange(len(SHARED_GROUPS))
    for g, names in enumerate(SHARED_GROUPS):
        j = JOINT_INDEX[names[0]]
        while not has[group_of[j]] and PARENTS[j] >= 0:
            j = PARENTS[j]
        out[g] = group_of[j]
    return out


def vertex_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Surface area attributed to each vertex (a third of each adjacent triangle)."""
    tri = vertices[faces]
    a = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    out = np.zeros(len(vertices))
    for k in range(3):
        np.add.at(out, faces[:, k], a / 3.0)
    return out
