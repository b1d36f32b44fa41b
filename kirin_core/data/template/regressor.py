"""Steps 6 and 7 of the build: the joint regressor and the keypoints.

Each joint is a non-negative weighted mean of vertices that surround it (the nearest one of the allowed body parts in
each of 26 direction cones) that reproduces the template joint (NNLS with a pull towards uniform weights), so joints
move with shape. Keypoints (for the reconstruction losses) are vertex sets.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import nnls

from ...body.skeleton import JOINT_NAMES, NUM_JOINTS, mirror_permutation
from .skeleton import JI, PARTS

KEYPOINTS = ("nose", "left_eye", "right_eye", "left_ear_tip", "right_ear_tip", "withers", "tail_base", "tail_tip",
             "left_front_paw", "right_front_paw", "left_back_paw", "right_back_paw", "left_elbow", "right_elbow",
             "left_knee", "right_knee")


def sphere_directions(n: int) -> np.ndarray:
    """n near-uniform unit vectors (Fibonacci sphere)."""
    i = np.arange(n) + 0.5
    phi = np.arccos(1.0 - 2.0 * i / n)
    th = np.pi * (1.0 + np.sqrt(5.0)) * i
    return np.stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)], axis=1)


def joint_regressor(V: np.ndarray, label: np.ndarray, J: np.ndarray, mirror: np.ndarray, n_dirs: int = 26,
                    cone: float = 0.8) -> np.ndarray:
    """Each joint as a non-negative weighted mean of vertices that *surround* it: the nearest vertex (of the body parts
    that may carry the joint) in each of ``n_dirs`` direction cones around it, so that an interior joint (root, hips,
    shoulders, tail base) lies inside their convex hull and is reproduced. (The nearest vertices alone all lie on the
    closest patch of surface: the root came out 8 % of body length behind and below the hips, the hips 4 % too wide.)
    NNLS with a pull towards uniform weights; then made exactly left/right symmetric (the cones are not)."""
    R = np.zeros((NUM_JOINTS, len(V)))
    dirs = sphere_directions(n_dirs)
    for j, name in enumerate(JOINT_NAMES):
        ok = np.isin(label, [p for p, (_, js) in PARTS.items() if name in js])
        cand = np.flatnonzero(ok)
        off = V[cand] - J[j]
        dist = np.linalg.norm(off, axis=1)
        u = off / np.maximum(dist, 1e-12)[:, None]
        near = set()
        for d in dirs:
            inside = np.flatnonzero(u @ d > cone)
            if len(inside):
                near.add(int(cand[inside[np.argmin(dist[inside])]]))
        near = np.array(sorted(near))
        k = len(near)
        mu = 1e-3
        A = np.vstack([V[near].T, 10.0 * np.ones((1, k)), np.sqrt(mu) * np.eye(k)])
        b = np.concatenate([J[j], [10.0], np.sqrt(mu) * np.full(k, 1.0 / k)])
        a, _ = nnls(A, b)
        R[j, near] = a / a.sum()
    perm = mirror_permutation()
    return 0.5 * (R + R[perm][:, mirror])      # mirror: each vertex's mirror image (an involution)


def keypoints(V: np.ndarray, label: np.ndarray, J: np.ndarray) -> dict[str, np.ndarray]:
    """The :data:`KEYPOINTS` as vertex sets (nose, eyes, ear tips, withers, tail, paws, elbows, knees)."""
    kp = {}
    near = lambda p, k, mask=None: (np.flatnonzero(mask) if mask is not None else np.arange(len(V)))[  # noqa: E731
        np.argsort(np.linalg.norm(V[mask if mask is not None else slice(None)] - p, axis=1))[:k]]
    head = label == "head"
    tip = np.flatnonzero(head)[np.argmin(V[head, 1])]
    kp["nose"] = near(V[tip], 4, head)
    hm = J[JI["Head"]] + 0.45 * (J[JI["Mouth"]] - J[JI["Head"]])
    for s, sign in (("left", 1), ("right", -1)):
        band = head & (np.abs(V[:, 1] - hm[1]) < 0.02 * np.ptp(V[:, 1])) & (V[:, 2] > hm[2]) & (sign * V[:, 0] > 0)
        if not band.any():
            band = head & (sign * V[:, 0] > 0)
        e = np.flatnonzero(band)[np.argmax(sign * V[band, 0])]
        kp[f"{s}_eye"] = near(V[e], 3, head)
        ear = label == ("earL" if s == "left" else "earR")
        base = J[JI["LEar" if s == "left" else "REar"]]
        t = np.flatnonzero(ear)[np.argmax(np.linalg.norm(V[ear] - base, axis=1))]
        kp[f"{s}_ear_tip"] = near(V[t], 3, ear)
    torso = label == "torso"
    band = torso & (np.abs(V[:, 1] - J[JI["spine3"], 1]) < 0.03 * np.ptp(V[:, 1]))
    w = np.flatnonzero(band)[np.argmax(V[band, 2])]
    kp["withers"] = near(V[w], 3, torso)
    kp["tail_base"] = near(J[JI["Tail1"]], 6)
    tail = label == "tail"
    t = np.flatnonzero(tail)[np.argmax(np.linalg.norm(V[tail] - J[JI["Tail1"]], axis=1))]
    kp["tail_tip"] = near(V[t], 3, tail)
    for s, L in (("left", "L"), ("right", "R")):
        for fb, lg in (("front", "F"), ("back", "H")):
            m = label == f"leg{L}{lg}"
            low = np.flatnonzero(m)[np.argsort(V[m, 2])[:5]]
            kp[f"{s}_{fb}_paw"] = low
        kp[f"{s}_elbow"] = near(J[JI[f"{L}Leg2"]], 6, label == f"leg{L}F")
        kp[f"{s}_knee"] = near(J[JI[f"{L}LegBack2"]], 6, label == f"leg{L}H")
    return {k: kp[k] for k in KEYPOINTS}
