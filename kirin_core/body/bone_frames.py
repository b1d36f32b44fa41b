"""Rest frames of the Blender bones and the map between core rotations and pose-bone quaternions.

The documented convention (DESIGN.md §7) that the add-on and every exporter rely on:

* Bone j's head is joint j. Its Y axis points at its main child (:func:`skeleton.bone_child`); leaves continue their
  parent's direction, except the paws, which point forward (−Y) like toes.
* Its Z axis is world +Z made orthogonal to Y — or world −Y (forward) for bones closer to vertical than 45° — and
  X = Y × Z. ``frames[j]`` is the 3×3 matrix with columns X, Y, Z: exactly Blender's ``bone.matrix_local`` rotation.
* A core local rotation ``R_j`` (world-axis frame, SMAL convention) equals the pose bone's rotation
  ``q_j = frames[j]ᵀ · R_j · frames[j]``, and the root translation ``t`` is the root's ``location = frames[0]ᵀ · t``.
  With these, Blender's deformation equals :func:`skinning.linear_blend_skinning` (the parity test checks it).
"""
from __future__ import annotations

import numpy as np

from .rotations import matrix_to_quat, quat_to_matrix
from .skeleton import FOOT_JOINTS, JOINT_INDEX, NUM_JOINTS, PARENTS, bone_child

_UP = np.array([0.0, 0.0, 1.0])
_FORWARD = np.array([0.0, -1.0, 0.0])


def bone_rest_frames(rest_joints: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bone frames (35, 3, 3), heads (35, 3) and tails (35, 3) for (35, 3) rest joints."""
    joints = np.asarray(rest_joints, dtype=np.float64)
    scale = float(np.linalg.norm(joints.max(0) - joints.min(0))) or 1.0
    dirs = np.zeros((NUM_JOINTS, 3))
    lengths = np.zeros(NUM_JOINTS)
    feet = {JOINT_INDEX[n] for n in FOOT_JOINTS}
    for j in range(NUM_JOINTS):
        c = bone_child(j)
        d = joints[c] - joints[j] if c is not None else np.zeros(3)
        if c is None or np.linalg.norm(d) < 1e-6 * scale:
            p = PARENTS[j]
            if j in feet:
                d = _FORWARD * 0.4 * lengths[p]
            else:
                d = dirs[p] * 0.5 * lengths[p] if p >= 0 else _FORWARD * 0.1 * scale
        lengths[j] = max(np.linalg.norm(d), 0.02 * scale)
        dirs[j] = d / max(np.linalg.norm(d), 1e-12)
    y = dirs
    ref = np.where(np.abs(y @ _UP)[:, None] > np.sqrt(0.5), _FORWARD, _UP)
    z = ref - np.sum(ref * y, axis=1, keepdims=True) * y
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    x = np.cross(y, z)
    frames = np.stack([x, y, z], axis=-1)
    return frames, joints.copy(), joints + y * lengths[:, None]


def local_to_pose_quaternions(rotmats: np.ndarray, frames: np.ndarray,
                              bind_rotmats: np.ndarray | None = None) -> np.ndarray:
    """(..., 35, 3, 3) core local rotations → (..., 35, 4) pose-bone quaternions (w, x, y, z).

    ``frames`` are the bones' rest frames E (``bone.matrix_local`` rotations; for a zero-pose rig the frames F of
    :func:`bone_rest_frames`). For a rig bound in pose θ_bind (:func:`bind_bone_frames`, rest frames
    ``E_j = G_bind_j F_j``) pass ``bind_rotmats`` = θ_bind: the quaternion is ``E_jᵀ · G_bind_p · R_j · G_bind_jᵀ · E_j``
    (= ``F_jᵀ θ_bind_jᵀ R_j F_j`` when E is exact). Written with E, it stays exact when Blender rounds the stored
    bone rolls: only the bones' actual rest frames enter."""
    rotmats = np.asarray(rotmats, dtype=np.float64)
    if bind_rotmats is None:
        rel = rotmats
    else:
        from .kinematics import forward_kinematics
        g_bind, _ = forward_kinematics(np.asarray(bind_rotmats, dtype=np.float64), np.zeros((NUM_JOINTS, 3)))
        g_parent = np.stack([g_bind[p] if p >= 0 else np.eye(3) for p in PARENTS])
        rel = g_parent @ rotmats @ np.swapaxes(g_bind, -1, -2)
    return matrix_to_quat(np.swapaxes(frames, -1, -2) @ rel @ frames)


def pose_quaternions_to_local(quats: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Inverse of :func:`local_to_pose_quaternions`."""
    return frames @ quat_to_matrix(quats) @ np.swapaxes(frames, -1, -2)


def root_location(root_translation: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """(..., 3) root translation in world axes → the root pose bone's ``location`` (its own rest frame)."""
    return np.einsum("ba,...b->...a", frames[0], root_translation)


def bind_bone_frames(rest_joints: np.ndarray, bind_rotmats: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bone rest matrices for a mesh bound in a non-zero pose θ_bind (auto-rigged assets, DESIGN.md §7).

    The bones sit at the bind-pose joints ``FK(J, θ_bind)`` and their frames are the zero-pose frames carried along by
    the bind rotations, ``E_j = G_bind_j · F_j``. Returns (frames, heads, tails) like :func:`bone_rest_frames`.
    Pose quaternions for such a rig come from :func:`local_to_pose_quaternions` with ``bind_rotmats``.
    """
    from .kinematics import forward_kinematics

    frames, heads, tails = bone_rest_frames(rest_joints)
    g_rot, g_pos = forward_kinematics(bind_rotmats, rest_joints)
    lengths = np.linalg.norm(tails - heads, axis=1)
    bind_frames = g_rot @ frames
    return bind_frames, g_pos, g_pos + bind_frames[:, :, 1] * lengths[:, None]
