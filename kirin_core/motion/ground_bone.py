"""A ground bone for engines' root motion (issue 19): a bone on the floor under the pelvis, parent of ``root``, that
carries the travel — so Unity's and Unreal's root motion, which read the topmost bone, get the path on the ground
and not the pelvis's bob and hip rotation.

bpy-free: pose keys in Blender's convention — a bone's pose basis is ``T(location) · R(quaternion)`` in its own rest
frame, and rest matrices are armature-space 4×4 (``Bone.matrix_local``). With ``ground`` the new parent of ``root``,
the root's keys are re-expressed so that every joint stays exactly where it was (root motion), or so that the animal
stays over its first position (in place: the ground does not move, the root's travel across the floor is removed,
its height, sway and turning kept).
"""
from __future__ import annotations

import numpy as np

from ..body.rotations import matrix_to_quat, quat_to_matrix
from ..errors import KirinError

VARIANTS = ("root_motion", "in_place")
FORWARD = np.array([0.0, -1.0, 0.0])        # the animal faces −Y (DESIGN.md)


def _basis(loc: np.ndarray, quat: np.ndarray) -> np.ndarray:
    m = np.zeros(loc.shape[:-1] + (4, 4))
    m[..., :3, :3] = quat_to_matrix(quat)
    m[..., :3, 3] = loc
    m[..., 3, 3] = 1.0
    return m


def _yaw(angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    m = np.zeros(angle.shape + (4, 4))
    m[..., 0, 0], m[..., 0, 1], m[..., 1, 0], m[..., 1, 1] = c, -s, s, c
    m[..., 2, 2] = m[..., 3, 3] = 1.0
    return m


def ground_rest(root_rest: np.ndarray, length: float) -> tuple[np.ndarray, np.ndarray]:
    """(head, tail) of the ground bone: on the floor (z = 0) under the root's rest head, pointing forward."""
    head = np.array([root_rest[0, 3], root_rest[1, 3], 0.0])
    return head, head + length * FORWARD


def ground_keys(root_rest: np.ndarray, ground_rest_matrix: np.ndarray, root_loc: np.ndarray, root_quat: np.ndarray,
                variant: str = "root_motion") -> dict[str, np.ndarray]:
    """Keys for ``ground`` and the re-parented ``root`` from the root's old keys (T, 3) / (T, 4) (w, x, y, z).

    ``root_motion``: the ground follows the root's point on the floor and its heading (yaw about Z), the root keeps
    the rest; every joint's armature-space pose is unchanged. ``in_place``: the ground stays at rest and the root's
    travel across the floor (relative to its first frame) is removed. Returns ``ground_loc``, ``ground_quat``,
    ``root_loc``, ``root_quat``."""
    if variant not in VARIANTS:
        raise KirinError(f"Unknown ground-bone variant {variant!r}; choose one of {', '.join(VARIANTS)}.")
    root_loc = np.asarray(root_loc, dtype=np.float64)
    root_quat = np.asarray(root_quat, dtype=np.float64)
    r0, g0 = np.asarray(root_rest, dtype=np.float64), np.asarray(ground_rest_matrix, dtype=np.float64)
    world = r0 @ _basis(root_loc, root_quat)                   # (T, 4, 4) the root in armature space
    pos = world[:, :3, 3]
    fwd = np.einsum("tab,bc,c->ta", world[:, :3, :3], r0[:3, :3].T, FORWARD)   # the animal's forward, posed
    heading = np.unwrap(np.arctan2(fwd[:, 1], fwd[:, 0]) - np.arctan2(FORWARD[1], FORWARD[0]))
    n = len(root_loc)
    if variant == "root_motion":
        ground = _yaw(heading) @ g0                            # g0 yawed about its own head, then moved
        ground[:, 0, 3], ground[:, 1, 3] = pos[:, 0], pos[:, 1]
        ground[:, 2, 3] = g0[2, 3]
        target = world
    else:
        ground = np.repeat(g0[None], n, 0)
        target = world.copy()
        target[:, :2, 3] -= pos[:, :2] - pos[:1, :2]
    ground_basis = np.linalg.solve(g0, ground)                 # G0⁻¹ · G(t)
    root_in_ground = np.linalg.solve(g0, r0)                   # the root's rest relative to its new parent
    root_basis = np.linalg.solve(root_in_ground, np.linalg.solve(ground, target))
    return {"ground_loc": ground_basis[:, :3, 3], "ground_quat": matrix_to_quat(ground_basis[:, :3, :3]),
            "root_loc": root_basis[:, :3, 3], "root_quat": matrix_to_quat(root_basis[:, :3, :3])}


def posed_root(root_rest: np.ndarray, ground_rest_matrix: np.ndarray, keys: dict[str, np.ndarray]) -> np.ndarray:
    """(T, 4, 4) the root's armature-space pose under the ground bone (the check of :func:`ground_keys`)."""
    g0, r0 = np.asarray(ground_rest_matrix, dtype=np.float64), np.asarray(root_rest, dtype=np.float64)
    ground = g0 @ _basis(keys["ground_loc"], keys["ground_quat"])
    return ground @ np.linalg.solve(g0, r0) @ _basis(keys["root_loc"], keys["root_quat"])


__all__ = ["VARIANTS", "ground_keys", "ground_rest", "posed_root"]
