"""The template's skeleton: body parts, symmetric joints, bone tails and the canonical skeleton of the species.

Step 1 of the build (:mod:`kirin_core.data.template`): the seven CC0 species give our 35 rest joints through the one
bone map; they are normalised to unit body length, averaged and made exactly left/right symmetric, with per-bone
radii measured on the species meshes. :func:`skeleton_warp` moves vertices with their bones (the registration's
first guess and the proportion modes).
"""
from __future__ import annotations

import numpy as np

from ...body.model import body_length
from ...body.skeleton import JOINT_INDEX, JOINT_NAMES, MIRROR_PAIRS, NUM_JOINTS, PARENTS, bone_child
from .. import quaternius as qz

JI = JOINT_INDEX
TORSO = ("root", "pelvis0", "spine", "spine0", "spine1", "spine2", "spine3")
TAIL = tuple(f"Tail{k}" for k in range(1, 8))
LEGS = {f"{s}{p}": tuple(f"{s}{n}" for n in names) for s in "LR"
        for p, names in (("F", ("Leg1", "Leg2", "Leg3", "Foot")), ("H", ("LegBack1", "LegBack2", "LegBack3", "FootBack")))}
# Body parts: name → the joints whose primitives form it, and the joints its vertices may be weighted to.
PARTS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "torso": (TORSO, TORSO + ("Neck", "Tail1", "LLeg1", "RLeg1", "LLegBack1", "RLegBack1")),
    "head": (("Neck", "Head", "Mouth"), ("spine3", "Neck", "Head", "Mouth", "LEar", "REar")),
    "tail": (TAIL, ("root", "pelvis0") + TAIL),
    **{f"ear{s}": ((f"{s}Ear",), ("Head", f"{s}Ear")) for s in "LR"},
    **{f"leg{k}": (v, (("spine2", "spine3") if k[1] == "F" else ("root", "pelvis0")) + v) for k, v in LEGS.items()},
}


def part_of_joint() -> dict[str, str]:
    """Joint name → the body part whose primitives it forms (see :data:`PARTS`)."""
    return {j: p for p, (js, _) in PARTS.items() for j in js}


def mirror_joints(J: np.ndarray) -> np.ndarray:
    """Exactly symmetric joints: left = mean(left, mirrored right), right = mirrored left, centre on x = 0."""
    J = J.copy()
    M = np.array([-1.0, 1.0, 1.0])
    paired = set()
    for a, b in MIRROR_PAIRS:
        ia, ib = JI[a], JI[b]
        left = 0.5 * (J[ia] + J[ib] * M)
        J[ia], J[ib] = left, left * M
        paired |= {ia, ib}
    for j in range(NUM_JOINTS):
        if j not in paired:
            J[j, 0] = 0.0
    return J


def leaf_tails(J: np.ndarray, scale: float, offsets: dict[int, np.ndarray]) -> np.ndarray:
    """Bone tails (35, 3): the child joint, or for leaves head + a canonical offset × scale."""
    T = np.zeros_like(J)
    for j in range(NUM_JOINTS):
        c = bone_child(j)
        T[j] = J[c] if c is not None else J[j] + scale * offsets[j]
    return T


def segment_param(P: np.ndarray, A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For points (N, 3) and segments (K, 3)-(K, 3): parameters u (N, K) in [0, 1] and distances (N, K)."""
    d = B - A
    L2 = np.maximum(np.sum(d * d, axis=1), 1e-18)
    u = np.clip(np.einsum("nkc,kc->nk", P[:, None, :] - A[None], d) / L2, 0, 1)
    closest = A[None] + u[..., None] * d[None]
    return u, np.linalg.norm(P[:, None, :] - closest, axis=2)


def skeleton_warp(V: np.ndarray, W: np.ndarray, J0: np.ndarray, T0: np.ndarray, J1: np.ndarray, T1: np.ndarray,
                  radial: np.ndarray | float = 1.0) -> np.ndarray:
    """Move vertices with their bones: v' = Σ_j w_j [p'_j(u) + s_j (v − p_j(u))] for bones J→T (0) → (1)."""
    radial = np.broadcast_to(np.asarray(radial, np.float64), (NUM_JOINTS,))
    active = np.flatnonzero(W.sum(0) > 0)
    u, _ = segment_param(V, J0[active], T0[active])
    p0 = J0[active][None] + u[..., None] * (T0 - J0)[active][None]
    p1 = J1[active][None] + u[..., None] * (T1 - J1)[active][None]
    moved = p1 + radial[active][None, :, None] * (V[:, None, :] - p0)
    return np.einsum("nk,nkc->nc", W[:, active], moved)


def canonical_skeleton(assets: list[qz.QuaterniusAsset]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Canonical normalised joints (35, 3), leaf offsets (35, 3) and per-bone radii (35,) (unit body length)."""
    Js, offs, radii = [], [], []
    for a in assets:
        bl = float(body_length(a.joints))
        J = a.joints.copy()
        J[:, 1] -= a.joints[JI["root"], 1]
        J /= bl
        V = a.vertices.copy()
        V[:, 1] -= a.joints[JI["root"], 1]
        V /= bl
        jw = a.joint_weights()
        dom = np.argmax(jw, axis=1)
        off = np.zeros((NUM_JOINTS, 3))
        for j in range(NUM_JOINTS):
            if bone_child(j) is None:
                idx = np.flatnonzero(dom == j)
                name = JOINT_NAMES[j]
                if name.endswith("Ear") and len(idx) and any(b.startswith("Ear") for b in a.bone_names):
                    far = idx[np.argmax(np.linalg.norm(V[idx] - J[j], axis=1))]
                    off[j] = 0.85 * (V[far] - J[j])
                elif name.endswith("Ear"):
                    off[j] = np.nan
                elif name == "Tail7":
                    off[j] = J[j] - J[JI["Tail6"]]
                elif name == "Mouth":
                    off[j] = np.array([0.0, -0.02, 0.0])
                else:  # feet: a short forward toe
                    off[j] = np.array([0.0, -0.04, 0.0])
        T = leaf_tails(J, 1.0, {j: np.nan_to_num(off[j]) for j in range(NUM_JOINTS)})
        u, dist = segment_param(V, J, T)
        r = np.full(NUM_JOINTS, np.nan)
        for j in range(NUM_JOINTS):
            idx = np.flatnonzero((dom == j) & (jw[np.arange(len(V)), dom] > 0.6))
            if len(idx) >= 4:
                r[j] = np.median(dist[idx, j])
        Js.append(J)
        offs.append(off)
        radii.append(r)
    Jc = mirror_joints(np.mean(Js, axis=0))
    off = np.nanmean(np.stack(offs), axis=0)
    r = np.nanmean(np.stack(radii), axis=0)
    for a, b in MIRROR_PAIRS:
        off[JI[b]] = off[JI[a]] * np.array([-1, 1, 1])
        r[JI[a]] = r[JI[b]] = np.nanmean([r[JI[a]], r[JI[b]]])
    for j in range(NUM_JOINTS):  # fill bones without skinned vertices from their parent
        if not np.isfinite(r[j]):
            r[j] = r[PARENTS[j]] if PARENTS[j] >= 0 else 0.12
    r[[JI[n] for n in TORSO]] = np.maximum(r[[JI[n] for n in TORSO]], 0.09)
    for n in ("root", "pelvis0", "spine"):  # the rump is as deep as the chest
        r[JI[n]] = max(r[JI[n]], 0.9 * r[JI["spine2"]])
    return Jc, off, r
