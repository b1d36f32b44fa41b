"""The ground bone's keys (issue 19): under the ground bone every frame of the root is where it was (root motion),
the ground stays on the floor turning only about Z; in place the root keeps its first spot on the floor."""
from __future__ import annotations

import numpy as np
import pytest

from kirin_core.body.rotations import axis_angle_to_quat, quat_to_matrix, random_rotations, matrix_to_quat
from kirin_core.errors import KirinError
from kirin_core.motion import ground_bone as gb


def _case(n=40, seed=0):
    rng = np.random.default_rng(seed)
    r0 = np.eye(4)
    r0[:3, :3] = random_rotations((), rng)
    r0[:3, 3] = [0.1, -0.2, 0.9]                               # the pelvis, 0.9 above the floor
    t = np.linspace(0, 2 * np.pi, n)
    # walking a circle while turning, bobbing and rolling: keys in the root's own rest frame
    world_pos = np.stack([2 * np.sin(t), 2 * np.cos(t) - 2, 0.05 * np.sin(4 * t)], 1)
    yaw = axis_angle_to_quat(np.stack([np.zeros(n), np.zeros(n), -t], 1))
    roll = axis_angle_to_quat(np.stack([0.1 * np.sin(4 * t), np.zeros(n), np.zeros(n)], 1))
    world_rot = quat_to_matrix(yaw) @ quat_to_matrix(roll)
    basis_rot = np.einsum("ab,tbc,cd->tad", r0[:3, :3].T, world_rot, r0[:3, :3])
    loc = np.einsum("ba,tb->ta", r0[:3, :3], world_pos)
    head, tail = gb.ground_rest(r0, 0.3)
    g0 = np.eye(4)
    g0[:3, :3] = np.stack([[1, 0, 0], [0, -1, 0], [0, 0, -1]], 1)
    g0[:3, 3] = head
    return r0, g0, loc, matrix_to_quat(basis_rot)


def _world(r0, loc, quat):
    m = np.zeros((len(loc), 4, 4))
    m[:, :3, :3], m[:, :3, 3], m[:, 3, 3] = quat_to_matrix(quat), loc, 1
    return r0 @ m


def test_root_motion_keeps_every_frame_and_the_ground_on_the_floor():
    r0, g0, loc, quat = _case()
    keys = gb.ground_keys(r0, g0, loc, quat, "root_motion")
    np.testing.assert_allclose(gb.posed_root(r0, g0, keys), _world(r0, loc, quat), atol=1e-9)
    ground = g0 @ _world(np.eye(4), keys["ground_loc"], keys["ground_quat"])
    np.testing.assert_allclose(ground[:, 2, 3], 0.0, atol=1e-12)                 # on the floor
    up = ground[:, :3, :3] @ np.linalg.inv(g0[:3, :3]) @ [0, 0, 1]
    np.testing.assert_allclose(up, np.tile([0, 0, 1.0], (len(up), 1)), atol=1e-9)  # only yaw
    world = _world(r0, loc, quat)
    np.testing.assert_allclose(ground[:, :2, 3], world[:, :2, 3], atol=1e-9)    # under the pelvis
    # the travel is the ground's: the root moves only within a small box around it
    assert np.abs(keys["root_loc"][:, :2] - keys["root_loc"][:1, :2]).max() < 0.2
    assert np.ptp(keys["ground_loc"], 0).max() > 3.0


def test_in_place_keeps_the_first_spot_and_height():
    r0, g0, loc, quat = _case()
    keys = gb.ground_keys(r0, g0, loc, quat, "in_place")
    np.testing.assert_allclose(keys["ground_loc"], 0.0, atol=1e-12)
    posed, world = gb.posed_root(r0, g0, keys), _world(r0, loc, quat)
    np.testing.assert_allclose(posed[:, :2, 3], np.repeat(world[:1, :2, 3], len(world), 0), atol=1e-9)
    np.testing.assert_allclose(posed[:, 2, 3], world[:, 2, 3], atol=1e-9)
    np.testing.assert_allclose(posed[:, :3, :3], world[:, :3, :3], atol=1e-9)


def test_unknown_variant_is_one_sentence():
    r0, g0, loc, quat = _case(n=3)
    with pytest.raises(KirinError, match="ground-bone variant"):
        gb.ground_keys(r0, g0, loc, quat, "sideways")
