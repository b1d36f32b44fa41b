"""FK, LBS and bone frames against naive references, on the procedural toy model."""
from __future__ import annotations

import numpy as np
import pytest

import kirin_core.body.skinning as skinning
from kirin_core.body.bone_frames import bone_rest_frames, local_to_pose_quaternions, pose_quaternions_to_local
from kirin_core.body.kinematics import bone_lengths, forward_kinematics, skinning_transforms
from kirin_core.body.rotations import random_rotations
from kirin_core.body.skeleton import NUM_JOINTS, PARENTS, bone_child, children


def naive_fk(rotmats, rest, trans):
    """Per-joint 4×4 chain for one frame."""
    G = np.zeros((NUM_JOINTS, 4, 4))
    for j in range(NUM_JOINTS):
        local = np.eye(4)
        local[:3, :3] = rotmats[j]
        p = PARENTS[j]
        local[:3, 3] = rest[j] + trans if p < 0 else rest[j] - rest[p]
        G[j] = local if p < 0 else G[p] @ local
    return G


def naive_lbs(verts, weights, rotmats, rest, trans):
    G = naive_fk(rotmats, rest, trans)
    out = np.zeros_like(verts)
    for v in range(len(verts)):
        acc = np.zeros(3)
        for j in np.nonzero(weights[v])[0]:
            acc += weights[v, j] * (G[j, :3, :3] @ (verts[v] - rest[j]) + G[j, :3, 3])
        out[v] = acc
    return out


def test_zero_pose_zero_shape_is_template(toy_model):
    verts, joints = toy_model.pose(None, None)
    assert np.array_equal(verts, toy_model.v_template)
    eye = np.broadcast_to(np.eye(3), (4, NUM_JOINTS, 3, 3))
    verts4, _ = toy_model.pose(eye, np.zeros(toy_model.num_shapes))
    assert verts4.shape == (4, toy_model.num_vertices, 3)
    assert all(np.array_equal(v, toy_model.v_template) for v in verts4)
    assert np.array_equal(joints, toy_model.rest_joints())


def test_bone_lengths_constant_over_poses(toy_model):
    rng = np.random.default_rng(0)
    rots = random_rotations((20, NUM_JOINTS), rng)
    trans = rng.normal(size=(20, 3))
    for beta in (None, "horse", rng.normal(size=toy_model.num_shapes)):
        rest = toy_model.rest_joints(beta)
        _, g_pos = forward_kinematics(rots, rest, trans)
        assert np.allclose(bone_lengths(g_pos), bone_lengths(rest)[None], atol=1e-12)


def test_fk_matches_naive_reference(toy_model):
    rng = np.random.default_rng(1)
    rots = random_rotations((5, NUM_JOINTS), rng)
    trans = rng.normal(size=(5, 3))
    rest = toy_model.rest_joints("cat")
    g_rot, g_pos = forward_kinematics(rots, rest, trans)
    for t in range(5):
        G = naive_fk(rots[t], rest, trans[t])
        assert np.allclose(g_rot[t], G[:, :3, :3], atol=1e-12)
        assert np.allclose(g_pos[t], G[:, :3, 3], atol=1e-12)
    # extra leading axes
    g_rot2, g_pos2 = forward_kinematics(rots.reshape(5, 1, NUM_JOINTS, 3, 3), rest, trans.reshape(5, 1, 3))
    assert np.allclose(g_pos2[:, 0], g_pos)


def test_lbs_matches_per_vertex_loop(toy_model):
    rng = np.random.default_rng(2)
    rots = random_rotations((2, NUM_JOINTS), rng, max_angle=1.0)
    trans = rng.normal(size=(2, 3))
    beta = rng.normal(size=toy_model.num_shapes)
    verts, _ = toy_model.pose(rots, beta, trans)
    v_shaped = toy_model.shaped_vertices(beta)
    rest = toy_model.rest_joints(beta)
    sub = np.arange(0, toy_model.num_vertices, 7)
    for t in range(2):
        ref = naive_lbs(v_shaped[sub], toy_model.weights[sub], rots[t], rest, trans[t])
        assert np.allclose(verts[t, sub], ref, atol=1e-12)


def test_lbs_chunk_boundary(toy_model, monkeypatch):
    rng = np.random.default_rng(3)
    n_frames = 7
    rots = random_rotations((n_frames, NUM_JOINTS), rng)
    rest = toy_model.rest_joints()
    g_rot, g_pos = forward_kinematics(rots, rest)
    tr = skinning_transforms(g_rot, g_pos, rest)
    whole = skinning.linear_blend_skinning(toy_model.v_template, toy_model.weights, tr)
    # Force chunks of 3 frames (7 = 3 + 3 + 1): every frame must come out the same.
    monkeypatch.setattr(skinning, "_CHUNK_FLOATS", 3 * toy_model.num_vertices * 12)
    chunked = skinning.linear_blend_skinning(toy_model.v_template, toy_model.weights, tr)
    assert np.allclose(chunked, whole, atol=1e-12)
    for t in (0, 2, 3, 5, 6):
        ref = naive_lbs(toy_model.v_template[:50], toy_model.weights[:50], rots[t], rest, np.zeros(3))
        assert np.allclose(chunked[t, :50], ref, atol=1e-12)
    # sparse weights give the same result
    import scipy.sparse as sp
    assert np.allclose(skinning.linear_blend_skinning(toy_model.v_template, sp.csr_matrix(toy_model.weights), tr),
                       whole, atol=1e-12)


def test_bind_rotation_transforms(toy_model):
    """A mesh bound in a non-rest pose is carried by G·B⁻¹ (the rigging path)."""
    rng = np.random.default_rng(4)
    rest = toy_model.rest_joints()
    bind_rot, bind_pos = forward_kinematics(random_rotations((NUM_JOINTS,), rng, 0.5), rest)
    g_rot, g_pos = forward_kinematics(random_rotations((NUM_JOINTS,), rng, 0.5), rest)
    tr = skinning_transforms(g_rot, g_pos, bind_pos, bind_rot)
    # a point rigidly attached to joint 5 in the bind pose goes to the same local offset in the new pose
    local = np.array([0.1, -0.2, 0.05])
    p_bind = bind_rot[5] @ local + bind_pos[5]
    assert np.allclose(tr[5, :, :3] @ p_bind + tr[5, :, 3], g_rot[5] @ local + g_pos[5])


def test_bone_frames(toy_model):
    rest = toy_model.rest_joints()
    frames, heads, tails = bone_rest_frames(rest)
    assert frames.shape == (NUM_JOINTS, 3, 3)
    eye = np.broadcast_to(np.eye(3), frames.shape)
    assert np.allclose(np.swapaxes(frames, -1, -2) @ frames, eye, atol=1e-12)
    assert np.allclose(np.linalg.det(frames), 1.0)
    assert np.allclose(heads, rest)
    kids = children()
    for j in range(NUM_JOINTS):
        y = frames[j][:, 1]
        assert np.allclose(tails[j] - heads[j], y * np.linalg.norm(tails[j] - heads[j]))
        c = bone_child(j)
        if c is not None:
            d = rest[c] - rest[j]
            assert np.allclose(y, d / np.linalg.norm(d), atol=1e-9), j
        assert kids[j] or c is None


def test_pose_quaternion_round_trip(toy_model):
    frames, _, _ = bone_rest_frames(toy_model.rest_joints())
    rots = random_rotations((6, NUM_JOINTS), np.random.default_rng(5))
    q = local_to_pose_quaternions(rots, frames)
    assert q.shape == (6, NUM_JOINTS, 4)
    assert np.allclose(np.linalg.norm(q, axis=-1), 1.0)
    assert np.allclose(pose_quaternions_to_local(q, frames), rots, atol=1e-12)
    # identity maps to the identity quaternion
    ident = local_to_pose_quaternions(np.broadcast_to(np.eye(3), (NUM_JOINTS, 3, 3)), frames)
    assert np.allclose(ident, [1, 0, 0, 0])


@pytest.mark.parametrize("beta", [None, "horse", "hippo"])
def test_posed_joints_equal_fk(toy_model, beta):
    rots = random_rotations((3, NUM_JOINTS), np.random.default_rng(6), 0.8)
    _, joints = toy_model.pose(rots, beta)
    _, g_pos = forward_kinematics(rots, toy_model.rest_joints(beta))
    assert np.allclose(joints, g_pos)
