"""A small procedural quadruped body model on SMAL's 35 joints, for tests (not a test file).

``make_toy_model()`` builds, without any data file, a :class:`kirin_core.body.model.BodyModel` in Kirin's frame
(Z up, facing −Y, its left +X, metres, feet on z = 0): one tube of vertex rings per bone around anatomically plausible
joint positions (a dog-sized animal, about 1 m from jaw tip to tail base), smooth LBS weights by distance to the bones,
a joint regressor whose row j averages the ring of vertices centred on joint j (so it reproduces the rest joints
exactly and joints move with shape), a few smooth shape directions, presets and keypoints.

It is deterministic for a given ``seed``, small (≈1.4 k vertices) and fast (a few milliseconds), so tests of other
modules (motion, Blender parity, rigging) can rely on it before — and independently of — the shipped template.
"""
from __future__ import annotations

import numpy as np

from kirin_core.body.model import BodyModel
from kirin_core.body.skeleton import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS, PARENTS, bone_child

# Rest joint positions (x: animal's left, y: backwards, z: up).
TOY_JOINTS: dict[str, tuple[float, float, float]] = {
    "root": (0.0, 0.30, 0.60), "pelvis0": (0.0, 0.22, 0.62), "spine": (0.0, 0.12, 0.63),
    "spine0": (0.0, 0.02, 0.64), "spine1": (0.0, -0.08, 0.65), "spine2": (0.0, -0.18, 0.66),
    "spine3": (0.0, -0.28, 0.66),
    "LLeg1": (0.10, -0.28, 0.56), "LLeg2": (0.10, -0.27, 0.36), "LLeg3": (0.10, -0.29, 0.15),
    "LFoot": (0.10, -0.30, 0.04),
    "RLeg1": (-0.10, -0.28, 0.56), "RLeg2": (-0.10, -0.27, 0.36), "RLeg3": (-0.10, -0.29, 0.15),
    "RFoot": (-0.10, -0.30, 0.04),
    "Neck": (0.0, -0.38, 0.74), "Head": (0.0, -0.47, 0.86),
    "LLegBack1": (0.10, 0.32, 0.55), "LLegBack2": (0.10, 0.35, 0.35), "LLegBack3": (0.10, 0.40, 0.16),
    "LFootBack": (0.10, 0.37, 0.04),
    "RLegBack1": (-0.10, 0.32, 0.55), "RLegBack2": (-0.10, 0.35, 0.35), "RLegBack3": (-0.10, 0.40, 0.16),
    "RFootBack": (-0.10, 0.37, 0.04),
    "Tail1": (0.0, 0.38, 0.63), "Tail2": (0.0, 0.44, 0.61), "Tail3": (0.0, 0.50, 0.58),
    "Tail4": (0.0, 0.56, 0.54), "Tail5": (0.0, 0.61, 0.49), "Tail6": (0.0, 0.65, 0.43), "Tail7": (0.0, 0.68, 0.37),
    "Mouth": (0.0, -0.64, 0.80), "LEar": (0.05, -0.45, 0.95), "REar": (-0.05, -0.45, 0.95),
}

_RADIUS: dict[str, float] = {"root": 0.11, "pelvis0": 0.11, "spine": 0.12, "spine0": 0.12, "spine1": 0.12,
                             "spine2": 0.12, "spine3": 0.11, "Neck": 0.07, "Head": 0.065, "Mouth": 0.03,
                             "LEar": 0.015, "REar": 0.015}

N_RINGS = 4        # rings per bone tube
N_AROUND = 10      # vertices per ring


def toy_rest_joints() -> np.ndarray:
    """(35, 3) rest joints of the toy model in SMAL's joint order."""
    return np.array([TOY_JOINTS[n] for n in JOINT_NAMES], dtype=np.float64)


def _radius(name: str) -> float:
    if name in _RADIUS:
        return _RADIUS[name]
    if name.startswith("Tail"):
        return 0.03 - 0.0025 * int(name[4:])
    if "Foot" in name:
        return 0.03
    return 0.04  # leg segments


def _bone_segments(joints: np.ndarray) -> np.ndarray:
    """(35, 2, 3) start/end of each joint's bone; leaves continue their parent's direction (paws point forward)."""
    seg = np.zeros((NUM_JOINTS, 2, 3))
    for j in range(NUM_JOINTS):
        c = bone_child(j)
        if c is not None:
            end = joints[c]
        elif "Foot" in JOINT_NAMES[j]:
            end = joints[j] + np.array([0.0, -0.06, -0.02])
        else:
            p = PARENTS[j]
            end = joints[j] + 0.5 * (joints[j] - joints[p])
        seg[j] = joints[j], end
    return seg


def _perpendicular_basis(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = d / np.linalg.norm(d)
    ref = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    a = np.cross(d, ref)
    a /= np.linalg.norm(a)
    return a, np.cross(d, a)


def _point_segment_distances(points: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """(V, J) distances from points to segments."""
    a, b = seg[:, 0], seg[:, 1]
    ab = b - a
    t = np.einsum("vjc,jc->vj", points[:, None, :] - a[None], ab) / np.maximum(np.sum(ab * ab, -1), 1e-12)
    t = np.clip(t, 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - closest, axis=-1)


def make_toy_model(n_shapes: int = 4, seed: int = 0) -> BodyModel:
    """A procedural quadruped BodyModel with ``n_shapes`` (≥ 1) shape directions; deterministic for ``seed``.

    Shape directions: 0 overall size (about the ground point), 1 body length, 2 girth, 3 leg length, further ones
    smooth random fields (seeded).
    """
    if n_shapes < 1:
        raise ValueError("n_shapes must be at least 1")
    rng = np.random.default_rng(seed)
    joints = toy_rest_joints()
    seg = _bone_segments(joints)

    verts, faces, ring0 = [], [], []
    ang = 2.0 * np.pi * np.arange(N_AROUND) / N_AROUND
    for j in range(NUM_JOINTS):
        a, b = seg[j]
        u, w = _perpendicular_basis(b - a)
        r = _radius(JOINT_NAMES[j])
        base = sum(len(x) for x in verts)
        ring_pts = []
        for k in range(N_RINGS):
            t = k / (N_RINGS - 1)
            centre = a + t * (b - a)
            rk = r * (1.0 - 0.25 * t)
            ring_pts.append(centre + rk * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * w))
        verts.append(np.concatenate(ring_pts))
        ring0.append(base + np.arange(N_AROUND))
        for k in range(N_RINGS - 1):
            for i in range(N_AROUND):
                i2 = (i + 1) % N_AROUND
                p0, p1 = base + k * N_AROUND + i, base + k * N_AROUND + i2
                q0, q1 = p0 + N_AROUND, p1 + N_AROUND
                faces.append((p0, p1, q1))
                faces.append((p0, q1, q0))
    v = np.concatenate(verts)
    f = np.asarray(faces, dtype=np.int64)
    n = len(v)

    # Smooth LBS weights: a soft-min over distances to the bones, tiny entries dropped.
    d = _point_segment_distances(v, seg)
    logits = -(d - d.min(axis=1, keepdims=True)) / 0.02
    wts = np.exp(logits)
    wts[wts < 1e-3] = 0.0
    wts /= wts.sum(axis=1, keepdims=True)

    # Joint regressor: the mean of the ring centred on each joint (exact at rest, moves with shape).
    jreg = np.zeros((NUM_JOINTS, n))
    for j in range(NUM_JOINTS):
        jreg[j, ring0[j]] = 1.0 / N_AROUND

    # Shape space.
    torso = wts[:, [JOINT_INDEX[x] for x in ("root", "pelvis0", "spine", "spine0", "spine1", "spine2",
                                             "spine3")]].sum(1)
    dirs = []
    dirs.append(0.15 * v)                                                             # size about (0, 0, 0)
    dirs.append(np.stack([np.zeros(n), 0.15 * v[:, 1], np.zeros(n)], 1))              # body length
    centre_z = 0.64
    dirs.append(0.25 * torso[:, None] * np.stack([v[:, 0], np.zeros(n), v[:, 2] - centre_z], 1))  # girth
    dirs.append(np.stack([np.zeros(n), np.zeros(n), 0.15 * np.minimum(v[:, 2], 0.6)], 1))     # leg length (feet stay)
    while len(dirs) < n_shapes:
        k = rng.normal(size=(3, 3)) * 4.0
        phase = rng.uniform(0, 2 * np.pi, size=3)
        dirs.append(0.01 * np.sin(v @ k.T + phase))
    shapedirs = np.stack(dirs[:n_shapes], axis=-1)
    names = ["size", "body_length", "girth", "leg_length"][:n_shapes]
    names += [f"mode{i}" for i in range(len(names), n_shapes)]

    def preset(**kw: float) -> np.ndarray:
        b = np.zeros(n_shapes)
        for k, val in kw.items():
            if k in names:
                b[names.index(k)] = val
        return b

    presets = {"dog": preset(), "horse": preset(size=1.5, leg_length=1.0, girth=0.3),
               "cat": preset(size=-1.5, body_length=0.5), "hippo": preset(girth=1.5, leg_length=-1.5)}

    def near(point: np.ndarray, k: int = 5) -> np.ndarray:
        return np.sort(np.argsort(np.linalg.norm(v - point, axis=1))[:k]).astype(np.int64)

    kp_at = {
        "nose": seg[JOINT_INDEX["Mouth"], 1], "left_ear_tip": seg[JOINT_INDEX["LEar"], 1],
        "right_ear_tip": seg[JOINT_INDEX["REar"], 1], "withers": joints[JOINT_INDEX["spine3"]] + [0, 0, 0.11],
        "tail_base": joints[JOINT_INDEX["Tail1"]], "tail_tip": seg[JOINT_INDEX["Tail7"], 1],
        "left_front_paw": seg[JOINT_INDEX["LFoot"], 1], "right_front_paw": seg[JOINT_INDEX["RFoot"], 1],
        "left_back_paw": seg[JOINT_INDEX["LFootBack"], 1], "right_back_paw": seg[JOINT_INDEX["RFootBack"], 1],
    }
    keypoints = {name: near(np.asarray(p)) for name, p in kp_at.items()}
    return BodyModel(v_template=v, faces=f, weights=wts, J_regressor=jreg, shapedirs=shapedirs, shape_names=names,
                     presets=presets, keypoints=keypoints, name="toy quadruped", source="tests/toy_model.py",
                     licence="CC0")
