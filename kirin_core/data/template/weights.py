"""Step 3 of the build: LBS weights on the base mesh, procedural and then following the artists' segmentation.

Procedural: inverse distance (power 6) to the bone segments, restricted per body part (a leg can only take its own
chain and the spine joint it hangs from, torso vertices only the leg of their side), Laplacian-smoothed, pruned below
1e-3, and only the dominant leg chain kept per vertex (no cross-leg bleeding). Then re-divided among the joint groups
the artists' rigs resolve (:data:`kirin_core.rig.skin_groups.SHARED_GROUPS`) from the registered species.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ...body.skeleton import MIRROR_PAIRS, NUM_JOINTS, mirror_permutation
from ...rig.skin_groups import SHARED_GROUPS, group_weights, resolved_groups, vertex_areas
from .. import quaternius as qz
from .geometry import uniform_laplacian
from .skeleton import JI, LEGS, PARTS, part_of_joint, segment_param


def allowed_joints(label: np.ndarray) -> np.ndarray:
    """(V, 35) which joints each vertex may be weighted to: the joints of its body part (see PARTS)."""
    allowed = np.zeros((len(label), NUM_JOINTS), bool)
    for p, (_, js) in PARTS.items():
        allowed[np.ix_(label == p, [JI[n] for n in js])] = True
    return allowed


def procedural_weights(V: np.ndarray, F: np.ndarray, label: np.ndarray, J: np.ndarray, T: np.ndarray,
                       mirror: np.ndarray) -> np.ndarray:
    """(V, 35) inverse-distance weights to the bones, gated by side and body part, smoothed and cleaned."""
    _, dist = segment_param(V, J, T)
    W = (dist + 0.01) ** -6.0
    # Side gating: left joints only on the left half (smoothly), right joints on the right.
    xs = 0.5 * np.abs(J[JI["LLeg1"], 0])
    for a, b in MIRROR_PAIRS:
        W[:, JI[a]] *= np.clip(V[:, 0] / xs, 0, 1) ** 2
        W[:, JI[b]] *= np.clip(-V[:, 0] / xs, 0, 1) ** 2
    allowed = allowed_joints(label)
    W = np.where(allowed, W, 0.0)
    W /= W.sum(1, keepdims=True)
    Lp = uniform_laplacian(len(V), F)
    for _ in range(8):
        W = W - 0.5 * (Lp @ W)
        W = np.where(allowed, np.maximum(W, 0), 0.0)
        W /= W.sum(1, keepdims=True)
    return clean_weights(W, mirror, len(V))


def clean_weights(W: np.ndarray, mirror: np.ndarray, n: int) -> np.ndarray:
    """Only the dominant leg chain per vertex, tiny weights pruned, exact left/right symmetry, no legs on the midline."""
    chains = [[JI[n] for n in v] for v in LEGS.values()]
    tot = np.stack([W[:, c].sum(1) for c in chains], axis=1)
    keep = np.argmax(tot, axis=1)
    for k, c in enumerate(chains):
        W[np.ix_(keep != k, c)] = 0.0
    W[W < 1e-3] = 0.0
    W /= W.sum(1, keepdims=True)
    W = 0.5 * (W + W[mirror][:, mirror_permutation()])  # exact symmetry of the weights
    # Symmetrising can pair a chain with its mirror on midline vertices: keep the dominant chain again (a mirror
    # pair of vertices picks mirrored chains), and midline vertices take no leg at all.
    tot = np.stack([W[:, c].sum(1) for c in chains], axis=1)
    keep = np.argmax(tot, axis=1)
    for k, c in enumerate(chains):
        W[np.ix_(keep != k, c)] = 0.0
    W[np.ix_(mirror == np.arange(n), sum(chains, []))] = 0.0
    return W / W.sum(1, keepdims=True)


def artist_votes(registered: list[np.ndarray], assets: list[qz.QuaterniusAsset]) -> tuple[np.ndarray, np.ndarray]:
    """Each artist's skin weights carried onto the template: ``votes`` (S, V, G), species s's artist weights (mapped
    to our joints by the bone map, summed over :data:`~kirin_core.rig.skin_groups.SHARED_GROUPS`) at the template
    vertices of its in-place registration ``registered[s]`` (inverse squared distance over the 4 nearest skinned
    asset vertices), and ``resolved`` (S, G), which groups each artist rig resolves
    (:func:`~kirin_core.rig.skin_groups.resolved_groups`, by the asset's vertex areas: the cow has no ear bones, the
    wolf's ear bones own no skin)."""
    votes, resolved = [], []
    for X, a in zip(registered, assets):
        jw = a.joint_weights()
        covered = jw.sum(1) > 0.5
        gw = group_weights(jw[covered])
        d, i = cKDTree(a.vertices[covered]).query(X, k=4)
        alpha = 1.0 / (d * d + 1e-10)
        alpha /= alpha.sum(1, keepdims=True)
        votes.append(np.einsum("vk,vkg->vg", alpha, gw[i]))
        resolved.append(resolved_groups(jw[covered], vertex_areas(a.vertices, a.faces)[covered]))
    return np.stack(votes), np.stack(resolved)


def vote_consensus(votes: np.ndarray, resolved: np.ndarray) -> np.ndarray:
    """(V, G) the artists' mean group weights from :func:`artist_votes`, where a rig that lacks a group's bones has no
    say on the vertices the fully resolved rigs (all of them if none is) give to that group."""
    full = resolved.all(1)
    reference = votes[full].mean(0) if full.any() else votes.mean(0)
    say = resolved[:, np.argmax(reference, axis=1)]                          # (S, V): species s resolves v's group
    count = say.sum(0)
    return np.where(count[:, None] > 0, (votes * say[..., None]).sum(0) / np.maximum(count, 1)[:, None], reference)


def artist_informed_weights(W: np.ndarray, F: np.ndarray, label: np.ndarray, mirror: np.ndarray,
                            registered: list[np.ndarray], assets: list[qz.QuaterniusAsset],
                            consensus: np.ndarray | None = None) -> np.ndarray:
    """Re-divide the procedural weights among the joint groups the artists' rigs resolve (the auto-rig evaluation's
    :data:`~kirin_core.rig.skin_groups.SHARED_GROUPS`), following where the seven artists put their skin boundaries.

    Each registered species lends its artist weights (mapped to our joints by the bone map) to the template vertices
    it is in correspondence with (inverse-distance over 4 nearest asset vertices); the group weights are averaged over
    species and Laplacian-smoothed, and within a group the procedural weights decide how it splits among our joints
    (so spine, spine1 and the tail joints the artists lack still bend). Two corrections to a plain average:

    * a rig that lacks a group's bones (the cow has no ear bones) has no say where that group lies: it does not vote
      on the vertices that the rigs which have those bones give to that group;
    * where the artists agree a vertex belongs to a group outside its procedural body part (the thigh and upper-arm
      segments reach higher up the flank than the primitives' legs: 2.1 % of the template's area, weighted to the hip
      instead of the stifle), the vertex may take the joints of that group's body part too.

    Body-part, side and leg-chain constraints and symmetry are enforced again afterwards. ``consensus`` (V, G), when
    given, stands in for :func:`vote_consensus` of the registered species (experiments with other votes)."""
    n = len(W)
    members = [[JI[m] for m in grp] for grp in SHARED_GROUPS]
    G = vote_consensus(*artist_votes(registered, assets)) if consensus is None else np.array(consensus, np.float64)
    Lp = uniform_laplacian(n, F)
    for _ in range(4):
        G = np.maximum(G - 0.5 * (Lp @ G), 0.0)
    G /= np.maximum(G.sum(1, keepdims=True), 1e-12)
    allowed = allowed_joints(label)
    part = part_of_joint()
    part_allowed = {p: np.isin(np.arange(NUM_JOINTS), [JI[m] for m in js]) for p, (_, js) in PARTS.items()}
    group_part = [part[SHARED_GROUPS[g][0]] for g in range(len(SHARED_GROUPS))]
    dom = np.argmax(G, axis=1)
    for g, p in enumerate(group_part):
        allowed[dom == g] |= part_allowed[p]
    out = np.zeros_like(W)
    for g, idx in enumerate(members):
        share = W[:, idx] * allowed[:, idx]
        tot = share.sum(1, keepdims=True)
        fallback = allowed[:, idx] / np.maximum(allowed[:, idx].sum(1, keepdims=True), 1)
        split = np.where(tot > 1e-9, share / np.maximum(tot, 1e-12), fallback)
        out[:, idx] = G[:, g:g + 1] * split
    out = np.where(allowed, out, 0.0)
    bad = out.sum(1) < 1e-6
    out[bad] = W[bad]
    out /= out.sum(1, keepdims=True)
    return clean_weights(out, mirror, n)
