"""Skin-weight transfer from a fitted template to an arbitrary mesh (the paper's Sec. 3.3, "Skinning transfer").

The reference mode is exactly the paper's: for each asset vertex v, its k = 10 nearest fitted-template vertices ṽ_i,
``α_i = 1 / (‖v − ṽ_i‖² + ε)`` with ε = 1e-8, normalised, and ``w(v) = Σ α̂_i W[i]``.

Beyond the paper, two optional clean-ups (each measured by ``kirin eval rig``):

* ``max_influences``: keep the n largest weights per vertex (glTF engines take 4) and renormalise.
* ``regions``: stop weights bleeding between body parts that merely lie close in space (left and right legs, legs and
  belly, tail and hind legs). Every template vertex carries a region label (the limb or part its dominant joint
  belongs to). Each asset vertex takes the label voted by its neighbours whose normals face the same way, the labels
  are smoothed over the asset's edge graph, and weights of joints that belong to *another limb* are removed.
  A limb is one piece of surface joined to the trunk (:func:`reattach_limb_pieces`): where the fitted template's legs
  cross the mesh's (a lying animal's stacked legs), the lower half of one mesh leg is voted to the other leg; such a
  piece takes the label of the surface it hangs from and its weights come from that part of the template alone.
"""
from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from ..body.skeleton import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS

PAPER_K = 10
PAPER_EPS = 1e-8
_CHUNK = 131072

# Body parts whose joints must not influence each other's vertices. Joints not listed are "trunk" and shared.
LIMBS: dict[str, tuple[str, ...]] = {
    "front_left": ("LLeg1", "LLeg2", "LLeg3", "LFoot"),
    "front_right": ("RLeg1", "RLeg2", "RLeg3", "RFoot"),
    "hind_left": ("LLegBack1", "LLegBack2", "LLegBack3", "LFootBack"),
    "hind_right": ("RLegBack1", "RLegBack2", "RLegBack3", "RFootBack"),
    "tail": ("Tail2", "Tail3", "Tail4", "Tail5", "Tail6", "Tail7"),
}
REGION_NAMES: tuple[str, ...] = ("trunk",) + tuple(LIMBS)
# Joints that sit on a limb's boundary with the trunk may influence both (the shoulder and hip blend into the body).
_BOUNDARY = {"LLeg1", "RLeg1", "LLegBack1", "RLegBack1"}


def joint_regions() -> np.ndarray:
    """(35,) region index of each joint (0 = trunk)."""
    reg = np.zeros(NUM_JOINTS, dtype=np.int64)
    for r, name in enumerate(REGION_NAMES[1:], start=1):
        for j in LIMBS[name]:
            reg[JOINT_INDEX[j]] = r
    return reg


def nearest_template(points: np.ndarray, template_vertices: np.ndarray, k: int = PAPER_K,
                     workers: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """Distances and indices (N, k) of each point's k nearest template vertices (one tree, chunked queries)."""
    points = np.asarray(points, dtype=np.float64)
    k = int(min(k, len(template_vertices)))
    tree = cKDTree(np.asarray(template_vertices, dtype=np.float64))
    d = np.empty((len(points), k))
    idx = np.empty((len(points), k), dtype=np.int64)
    for s in range(0, len(points), _CHUNK):
        ds, ids = tree.query(points[s:s + _CHUNK], k=k, workers=workers)
        d[s:s + _CHUNK] = ds.reshape(len(ds), k)
        idx[s:s + _CHUNK] = ids.reshape(len(ids), k)
    return d, idx


def knn_weights(points: np.ndarray, template_vertices: np.ndarray, template_weights, k: int = PAPER_K,
                eps: float = PAPER_EPS, workers: int = -1,
                neighbours: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """The paper's kNN inverse-squared-distance transfer. Returns (N, 35) float32 weights, rows summing to 1.
    ``neighbours``: :func:`nearest_template`'s answer for these points when the caller has it (its first k
    columns are used)."""
    points = np.asarray(points, dtype=np.float64)
    tw = template_weights.toarray() if sparse.issparse(template_weights) else np.asarray(template_weights)
    tw = tw.astype(np.float32)
    k = int(min(k, len(template_vertices)))
    dist, nn = neighbours if neighbours is not None else nearest_template(points, template_vertices, k, workers)
    tw = tw.astype(np.float64)
    out = np.zeros((len(points), tw.shape[1]), dtype=np.float32)
    for s in range(0, len(points), _CHUNK):
        d, idx = dist[s:s + _CHUNK, :k], nn[s:s + _CHUNK, :k]
        alpha = 1.0 / (d * d + eps)
        alpha /= alpha.sum(axis=1, keepdims=True)
        # Σ_i α_i W[idx_i] for every point at once: a sparse (points × template) matrix of the α times W
        a = sparse.csr_matrix((alpha.ravel(), idx.ravel(), np.arange(0, alpha.size + 1, k)),
                              shape=(len(alpha), len(tw)))
        out[s:s + _CHUNK] = a @ tw
    out /= np.maximum(out.sum(axis=1, keepdims=True), 1e-12)
    return out


def limit_influences(weights: np.ndarray, max_influences: int = 4) -> np.ndarray:
    """Keep the ``max_influences`` largest weights of each row and renormalise (ties broken by joint order)."""
    w = np.asarray(weights, dtype=np.float32)
    if max_influences >= w.shape[1]:
        return w.copy()
    # the largest, then the next largest, ... (argmax takes the first of equals): 2.5x less than an argpartition
    out = np.zeros_like(w)
    rest = w.copy()
    rows = np.arange(len(w))
    for _ in range(max_influences):
        j = np.argmax(rest, axis=1)
        out[rows, j] = w[rows, j]
        rest[rows, j] = -np.inf
    out /= np.maximum(out.sum(axis=1, keepdims=True), 1e-12)
    return out


def vertex_regions(weights: np.ndarray) -> np.ndarray:
    """Region of each vertex from its dominant joint."""
    return joint_regions()[np.argmax(weights, axis=1)]


def region_labels(points: np.ndarray, normals: np.ndarray | None, faces: np.ndarray | None,
                  template_vertices: np.ndarray, template_normals: np.ndarray | None, template_regions: np.ndarray,
                  k: int = 8, smooth_iterations: int = 4,
                  neighbours: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """A region label per asset vertex: a normal-compatible vote among template neighbours, smoothed over edges.
    ``neighbours``: :func:`nearest_template`'s answer for these points (its first k columns are used)."""
    n_regions = len(REGION_NAMES)
    k = int(min(k, len(template_vertices)))
    d, idx = neighbours if neighbours is not None else nearest_template(points, template_vertices, k)
    d, idx = d[:, :k], idx[:, :k]
    vote = 1.0 / (d * d + 1e-8)
    if normals is not None and template_normals is not None:
        agree = np.einsum("nc,nkc->nk", normals, template_normals[idx])
        vote *= np.clip(agree, 0.05, None)           # opposite-facing neighbours (the other leg) barely count
    cell = (np.arange(len(points))[:, None] * n_regions + np.asarray(template_regions)[idx]).ravel()
    scores = np.bincount(cell, weights=vote.ravel(), minlength=len(points) * n_regions).reshape(-1, n_regions)
    scores /= scores.sum(axis=1, keepdims=True)
    if faces is not None and len(faces) and smooth_iterations:
        f = np.asarray(faces, dtype=np.int64)
        rows = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
        cols = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
        adj = sparse.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(points),) * 2).tocsr()
        adj.data[:] = 1.0
        adj = adj + sparse.identity(len(points), format="csr")
        deg = np.asarray(adj.sum(axis=1)).ravel()
        for _ in range(smooth_iterations):
            scores = (adj @ scores) / deg[:, None]
    return np.argmax(scores, axis=1)


def _edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    f = np.asarray(faces, dtype=np.int64)
    return np.concatenate([f[:, 0], f[:, 1], f[:, 2]]), np.concatenate([f[:, 1], f[:, 2], f[:, 0]])


# A limb-labelled piece that borders mostly the trunk goes to the trunk only when it is this small beside the limb's
# main piece (a stray island on the belly). A larger one is as likely the limb itself, the main piece being the
# stray: on the rig suite's misfitted cow (its forelegs fitted into its lowered head) giving 107 foreleg vertices to
# the trunk sank a planted forefoot 8.6 % of the height under the floor.
TRUNK_PIECE_FRACTION = 0.25


def reattach_limb_pieces(labels: np.ndarray, faces: np.ndarray, rounds: int = 4,
                         keep: np.ndarray | None = None) -> np.ndarray:
    """Labels in which every limb (leg, tail) is one piece of surface: a piece labelled with a limb that is not
    that limb's main piece takes the label it shares the most edges with (the trunk's only when it is small,
    :data:`TRUNK_PIECE_FRACTION`). The main piece is the one with the most edges to the trunk (the largest when none
    touches it). ``keep`` (a vertex mask): only the faces among those
    vertices count, and the others keep their labels — a base or ground patch under the animal is no part of its
    body (one labelled with a foreleg bordered more trunk than the leg did, and took the leg's place).

    Why: the vote in :func:`region_labels` is by distance in space. On the rig suite's lying animals the fitted
    lower legs cross the mesh's (left hock in the right one), and the vote gave the lower half of each mesh leg to
    the other leg: 14–16 % of the vertices bled. On the mesh the two halves of one leg are joined only through their
    own upper leg, which is what this follows."""
    from scipy.sparse.csgraph import connected_components
    lab = np.asarray(labels, dtype=np.int64).copy()
    if faces is None or not len(faces):
        return lab
    faces = np.asarray(faces, dtype=np.int64)
    if keep is not None:
        faces = faces[np.asarray(keep, bool)[faces].all(axis=1)]
        if not len(faces):
            return lab
    a, b = _edges(faces)
    n, n_regions = len(lab), len(REGION_NAMES)
    for _ in range(rounds):
        same = lab[a] == lab[b]
        graph = sparse.coo_matrix((np.ones(int(same.sum())), (a[same], b[same])), shape=(n, n))
        n_pieces, piece = connected_components(graph, directed=False)
        piece_label = np.zeros(n_pieces, dtype=np.int64)
        piece_label[piece] = lab
        size = np.bincount(piece, minlength=n_pieces)
        cross = ~same
        # edges from each piece to each region (both directions of every boundary edge)
        src = np.concatenate([piece[a[cross]], piece[b[cross]]])
        dst = np.concatenate([lab[b[cross]], lab[a[cross]]])
        border = np.bincount(src * n_regions + dst, minlength=n_pieces * n_regions).reshape(n_pieces, n_regions)
        kept = np.bincount(piece, weights=keep.astype(np.float64), minlength=n_pieces) > 0 if keep is not None \
            else np.ones(n_pieces, bool)
        new_label = piece_label.copy()
        for r in range(1, n_regions):
            mine = np.flatnonzero((piece_label == r) & (size > 0))
            if len(mine) < 2:
                continue
            main = mine[np.lexsort((-size[mine], -border[mine, 0]))[0]]
            others = mine[mine != main]
            to = np.argmax(border[others], axis=1)
            move = (border[others].sum(1) > 0) & kept[others]     # else a separate part: nothing to hang from
            move &= (to != 0) | (size[others] <= TRUNK_PIECE_FRACTION * size[main])   # a large one may be the limb
            new_label[others[move]] = to[move]
        if np.array_equal(new_label, piece_label):
            break
        lab = new_label[piece]
    return lab


def region_restricted_weights(points: np.ndarray, new_labels: np.ndarray, template_vertices: np.ndarray,
                              template_weights: np.ndarray, template_regions: np.ndarray) -> np.ndarray:
    """:func:`knn_weights` of each point from the template vertices of its own region only ((N, 35))."""
    out = np.zeros((len(points), template_weights.shape[1]), dtype=np.float32)
    for r in np.unique(new_labels):
        rows, cols = np.flatnonzero(new_labels == r), np.flatnonzero(template_regions == r)
        if not len(cols):
            continue
        out[rows] = knn_weights(points[rows], template_vertices[cols], template_weights[cols])
    return out


def remove_cross_region_bleed(weights: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Zero the weights of joints of a limb other than the vertex's own, then renormalise.

    Trunk vertices keep weights of limb boundary joints (shoulders, hips) but drop deeper limb joints; a row that would
    become empty keeps its original weights."""
    w = np.asarray(weights, dtype=np.float32).copy()
    jreg = joint_regions()
    allowed = (jreg[None, :] == 0) | (jreg[None, :] == labels[:, None])
    boundary = np.array([n in _BOUNDARY for n in JOINT_NAMES])
    allowed |= (labels[:, None] == 0) & boundary[None, :]
    cleaned = np.where(allowed, w, 0.0)
    s = cleaned.sum(axis=1, keepdims=True)
    ok = s[:, 0] > 1e-6
    w[ok] = cleaned[ok] / s[ok]
    return w


_LEGS = ("front_left", "front_right", "hind_left", "hind_right")


def bleed_report(weights: np.ndarray, labels: np.ndarray, threshold: float = 0.01) -> dict[str, float]:
    """Fractions of vertices whose weights bleed across body parts (``labels`` = each vertex's true region).

    * ``leg_leg``: leg vertices carrying more than ``threshold`` weight from another leg;
    * ``leg_belly``: trunk vertices carrying it from a leg below the shoulder/hip (Leg2, Leg3, Foot and the hind
      equivalents; the shoulder and hip joints blend into the body by design);
    * ``tail_hind``: tail vertices carrying it from a hind leg, or hind-leg vertices carrying it from the tail.
    """
    w = np.asarray(weights)
    jreg = joint_regions()
    boundary = np.array([n in _BOUNDARY for n in JOINT_NAMES])
    leg_ids = [REGION_NAMES.index(n) for n in _LEGS]
    tail_id = REGION_NAMES.index("tail")
    hind_ids = [REGION_NAMES.index("hind_left"), REGION_NAMES.index("hind_right")]
    n = max(len(w), 1)
    leg_leg = np.zeros(len(w), bool)
    for r in leg_ids:
        other = np.isin(jreg, [x for x in leg_ids if x != r])
        leg_leg |= (labels == r) & (w[:, other].sum(1) > threshold)
    distal = np.isin(jreg, leg_ids) & ~boundary
    leg_belly = (labels == 0) & (w[:, distal].sum(1) > threshold)
    hind = np.isin(jreg, hind_ids)
    tail = jreg == tail_id
    tail_hind = ((labels == tail_id) & (w[:, hind].sum(1) > threshold)) | \
        (np.isin(labels, hind_ids) & (w[:, tail].sum(1) > threshold))
    return {"leg_leg": float(leg_leg.sum() / n), "leg_belly": float(leg_belly.sum() / n),
            "tail_hind": float(tail_hind.sum() / n)}


def legs_swapped(voted: np.ndarray, labels: np.ndarray) -> bool:
    """Whether reattaching the limb pieces moved surface from one leg to another (the fitted legs cross the mesh's)."""
    legs = [REGION_NAMES.index(n) for n in _LEGS]
    return bool(np.any(np.isin(voted, legs) & np.isin(labels, legs) & (voted != labels)))


def cross_leg_bleed(weights: np.ndarray, labels: np.ndarray, threshold: float = 0.01) -> float:
    """Fraction of vertices of a leg that carry more than ``threshold`` weight from another leg."""
    return bleed_report(weights, labels, threshold)["leg_leg"]


def transfer_weights(points: np.ndarray, template_vertices: np.ndarray, template_weights: np.ndarray, *,
                     faces: np.ndarray | None = None, normals: np.ndarray | None = None,
                     template_normals: np.ndarray | None = None, mode: str = "clean",
                     max_influences: int | None = 4, body: np.ndarray | None = None,
                     labels_out: dict | None = None) -> np.ndarray:
    """Skin weights for an asset from its fitted template.

    ``mode="paper"`` is the exact kNN formula; ``mode="clean"`` adds the region constraint. ``max_influences``
    (None to keep all) limits the influences per vertex afterwards. ``body``: a mask of the vertices that are the
    animal (not a base it stands on), for :func:`reattach_limb_pieces`. ``labels_out`` (a dict, clean mode) gets
    ``"voted"`` and ``"labels"``: each vertex's region before and after the limb pieces were reattached."""
    if mode not in ("paper", "clean"):
        raise ValueError(f"unknown skin-transfer mode {mode!r}")
    near = nearest_template(points, template_vertices, PAPER_K)     # one query serves both (k = 10 ⊇ the vote's 8)
    w = knn_weights(points, template_vertices, template_weights, neighbours=near)
    if mode == "clean":
        tw = template_weights.toarray() if sparse.issparse(template_weights) else np.asarray(template_weights)
        template_regions = vertex_regions(tw)
        voted = region_labels(points, normals, faces, template_vertices, template_normals, template_regions,
                              neighbours=near)
        labels = reattach_limb_pieces(voted, faces, keep=body) if faces is not None else voted
        moved = np.flatnonzero(labels != voted)
        if len(moved):
            w[moved] = region_restricted_weights(np.asarray(points)[moved], labels[moved], template_vertices, tw,
                                                 template_regions)
        w = remove_cross_region_bleed(w, labels)
        if labels_out is not None:
            labels_out.update(voted=voted, labels=labels)
    if max_influences is not None:
        w = limit_influences(w, max_influences)
    return w
