"""Forward kinematics and skinning transforms on the 35-joint tree, vectorised over leading (frame) axes.

Joint frames follow SMAL: in the rest pose every joint frame is axis-aligned with the world, so a local rotation
``R_j`` is expressed in world axes and the global transform of joint j is ``G_j = G_parent(j) · [R_j | J_j − J_parent]``
(root: ``[R_0 | J_0 + root_translation]``).
"""
from __future__ import annotations

import numpy as np

from .skeleton import PARENTS

_EYE = np.eye(3)


def forward_kinematics(rotmats: np.ndarray, rest_joints: np.ndarray, root_translation: np.ndarray | None = None,
                       parents: tuple[int, ...] | np.ndarray = PARENTS) -> tuple[np.ndarray, np.ndarray]:
    """Global joint rotations and positions.

    rotmats: (..., J, 3, 3) local rotations; rest_joints: (J, 3) or (..., J, 3); root_translation: (..., 3) or None.
    Returns (global_rot (..., J, 3, 3), global_pos (..., J, 3)).
    """
    rotmats = np.asarray(rotmats, dtype=np.float64)
    rest = np.asarray(rest_joints, dtype=np.float64)
    lead = rotmats.shape[:-3]
    rest = np.broadcast_to(rest, lead + rest.shape[-2:])
    n = rotmats.shape[-3]
    g_rot = np.empty_like(rotmats)
    g_pos = np.empty(lead + (n, 3))
    for j in range(n):
        p = int(parents[j])
        if p < 0:
            g_rot[..., j, :, :] = rotmats[..., j, :, :]
            g_pos[..., j, :] = rest[..., j, :] if root_translation is None else rest[..., j, :] + root_translation
        else:
            g_rot[..., j, :, :] = g_rot[..., p, :, :] @ rotmats[..., j, :, :]
            offset = rest[..., j, :] - rest[..., p, :]
            # g_p + G_p·o, written as J_j + (g_p − J_p) + (G_p − I)·o so that the rest pose gives back exactly J_j
            # (a + (b − a) is not b in floating point; the must-show "zero pose gives v_template exactly" needs it).
            g_pos[..., j, :] = (rest[..., j, :] + (g_pos[..., p, :] - rest[..., p, :])
                                + np.einsum("...ab,...b->...a", g_rot[..., p, :, :] - _EYE, offset))
    return g_rot, g_pos


def skinning_transforms(global_rot: np.ndarray, global_pos: np.ndarray, bind_pos: np.ndarray,
                        bind_rot: np.ndarray | None = None) -> np.ndarray:
    """Per-joint (..., J, 3, 4) matrices ``G_j · B_j⁻¹`` that map bind-pose points to posed points.

    ``B_j = [bind_rot_j | bind_pos_j]`` is joint j's global transform in the pose the mesh was bound in (the rest pose:
    identity rotations at the rest joints, when ``bind_rot`` is None).
    """
    global_rot = np.asarray(global_rot, dtype=np.float64)
    bind_pos = np.asarray(bind_pos, dtype=np.float64)
    if bind_rot is None:
        rot = global_rot
    else:
        rot = global_rot @ np.swapaxes(np.asarray(bind_rot, dtype=np.float64), -1, -2)
    trans = np.asarray(global_pos, dtype=np.float64) - np.einsum("...jab,...jb->...ja", rot, bind_pos)
    return np.concatenate([rot, trans[..., None]], axis=-1)


def bone_lengths(joint_positions: np.ndarray, parents: tuple[int, ...] | np.ndarray = PARENTS) -> np.ndarray:
    """(..., J-1) distances from each non-root joint to its parent."""
    par = np.asarray(parents)
    idx = np.nonzero(par >= 0)[0]
    return np.linalg.norm(joint_positions[..., idx, :] - joint_positions[..., par[idx], :], axis=-1)
