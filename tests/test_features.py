"""The network's motion features: layout, encode/decode round trip, heading, contacts, dataset statistics."""
from __future__ import annotations

import numpy as np
import pytest

from kirin_core.body.rotations import axis_angle_to_matrix, matrix_to_quat
from kirin_core.errors import KirinError
from kirin_core.motion import features as F
from kirin_core.motion.clip import MotionClip
from motion_helpers import smooth_clip
from toy_model import toy_rest_joints


def test_layout():
    assert F.FEATURE_DIM == 1 + 2 + 1 + 34 * 3 + 35 * 6 + 35 * 3 + 4 == 425
    stops = [(s.start, s.stop) for s in F.SLICES.values()]
    assert stops[0][0] == 0 and stops[-1][1] == F.FEATURE_DIM
    assert all(a[1] == b[0] for a, b in zip(stops, stops[1:]))


def _pos_error(a: MotionClip, b: MotionClip) -> float:
    return float(np.linalg.norm(a.joint_positions() - b.joint_positions(), axis=-1).max())


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_round_trip_long_trajectory_with_turns(dtype):
    # 60 s at 20 fps, ~1.5 m/s along a curving path (about 90 m, several full turns): drift would show.
    clip = smooth_clip(11, num_frames=1200, fps=20.0, speed=1.5, turn_rate=1.0)
    path = np.linalg.norm(np.diff(clip.root_positions(), axis=0), axis=1).sum()
    assert path > 60.0
    feats = F.encode(clip)
    assert feats.shape == (1200, F.FEATURE_DIM)
    back = F.decode(feats.astype(dtype), clip.rest_joints, clip.fps, start=F.initial_state(clip))
    err = _pos_error(back, clip) / clip.body_length()
    assert err < 1e-3 if dtype == np.float32 else err < 1e-9
    np.testing.assert_allclose(back.root_translation, clip.root_translation, atol=1e-3 * clip.body_length())


def test_round_trip_at_other_fps_and_default_start():
    clip = smooth_clip(12, num_frames=150, fps=30.0, turn_rate=1.5)
    back = F.decode(F.encode(clip), clip.rest_joints, 30.0)
    assert _pos_error(back, F.canonicalize(clip)) < 1e-9
    x, y, yaw = F.initial_state(F.canonicalize(clip))
    assert abs(x) < 1e-12 and abs(y) < 1e-12 and abs(yaw) < 1e-12


def test_heading_yaw_convention():
    eye = np.eye(3)
    assert F.heading_yaw(eye) == pytest.approx(0.0)
    turned_left = axis_angle_to_matrix(np.array([0, 0, np.pi / 2]))      # faces +X, the animal's left
    assert F.heading_yaw(turned_left) == pytest.approx(np.pi / 2)
    assert (turned_left @ [0, -1, 0]) == pytest.approx([1, 0, 0])
    # pitch and roll do not change the heading
    tilt = axis_angle_to_matrix(np.array([0.4, 0.0, 0.0])) @ axis_angle_to_matrix(np.array([0.0, 0.3, 0.0]))
    assert F.heading_yaw(turned_left @ tilt) == pytest.approx(np.pi / 2)
    # rearing straight up: the heading comes from the back
    yaw = axis_angle_to_matrix(np.array([0.0, 0.0, 0.7]))
    rear = yaw @ axis_angle_to_matrix(np.array([-np.pi / 2, 0, 0]))
    assert (rear @ [0, -1, 0])[2] == pytest.approx(1.0)
    assert F.heading_yaw(rear) == pytest.approx(0.7)
    dive = yaw @ axis_angle_to_matrix(np.array([np.pi / 2, 0, 0]))
    assert F.heading_yaw(dive) == pytest.approx(0.7)


def test_features_are_invariant_to_where_and_which_way_the_clip_is_on_the_ground():
    clip = smooth_clip(13, num_frames=60)
    turn = axis_angle_to_matrix(np.array([0.0, 0.0, 2.1]))
    rot = clip.rotation_matrices()
    rot[:, 0] = turn @ rot[:, 0]
    root = clip.root_positions() @ turn.T + np.array([3.0, -7.0, 0.0])
    moved = MotionClip.from_matrices(clip.fps, rot, root - clip.rest_joints[0], clip.rest_joints)
    np.testing.assert_allclose(F.encode(moved), F.encode(clip), atol=1e-9)


def test_velocities_and_yaw_rate_blocks():
    clip = smooth_clip(14, num_frames=40, fps=20.0)
    feats = F.encode(clip)
    pos = clip.joint_positions()
    yaw = F.heading_yaw(clip.rotation_matrices()[:, 0])
    np.testing.assert_allclose(feats[:-1, 0], F.wrap_angle(np.diff(yaw)) * 20.0, atol=1e-12)
    np.testing.assert_allclose(feats[-1], np.concatenate([feats[-2, :3], feats[-1, 3:-109], feats[-2, -109:-4],
                                                          feats[-1, -4:]]))   # last frame repeats velocities
    vel = F.feature_block(feats, "joint_velocities")
    speed_world = np.linalg.norm(np.diff(pos, axis=0), axis=-1) * 20.0
    np.testing.assert_allclose(np.linalg.norm(vel[:-1], axis=-1), speed_world, atol=1e-9)
    rel = F.feature_block(feats, "joint_positions")
    np.testing.assert_allclose(np.linalg.norm(rel, axis=-1), np.linalg.norm(pos[:, 1:] - pos[:, :1], axis=-1))
    one = F.encode(clip.copy(rotations=clip.rotations[:1], root_translation=clip.root_translation[:1]))
    assert one.shape == (1, F.FEATURE_DIM) and np.all(one[:, :3] == 0)


def test_foot_contacts():
    rest = toy_rest_joints()
    stand = MotionClip.rest(rest, 10)
    assert np.all(F.feature_block(F.encode(stand), "foot_contacts") == 1.0)
    # jumping: the root rises 0.5 m → no foot on the ground at the top
    t = np.linspace(0, 1, 21)
    jump = MotionClip.rest(rest, 21).copy(root_translation=np.stack([0 * t, 0 * t, 2.0 * t * (1 - t)], -1))
    c = F.feature_block(F.encode(jump), "foot_contacts")
    assert np.all(c[8:13] == 0.0)
    # a lifted front-left leg (rotated at the shoulder) loses only its contact
    q = np.tile([1.0, 0, 0, 0], (5, 35, 1))
    q[:, 7] = matrix_to_quat(axis_angle_to_matrix(np.array([0.8, 0, 0])))
    lift = MotionClip(fps=20, rotations=q, root_translation=np.zeros((5, 3)), rest_joints=rest)
    assert np.all(F.feature_block(F.encode(lift), "foot_contacts") == [0.0, 1.0, 1.0, 1.0])


def test_decode_rejects_bad_features():
    rest = toy_rest_joints()
    with pytest.raises(KirinError, match="shape"):
        F.decode(np.zeros((5, 100)), rest, 20)
    bad = F.encode(smooth_clip(0, num_frames=5))
    bad[2, 7] = np.nan
    with pytest.raises(KirinError, match="NaN"):
        F.decode(bad, rest, 20)


def test_feature_stats(tmp_path):
    clips = [smooth_clip(s, num_frames=20 + 7 * s) for s in range(4)]
    feats = [F.encode(c) for c in clips]
    stats = F.FeatureStats.from_features(feats)
    allf = np.concatenate(feats)
    assert stats.count == len(allf)
    np.testing.assert_allclose(stats.mean, allf.mean(0), atol=1e-12)
    np.testing.assert_allclose(stats.std, np.maximum(allf.std(0), F.DEFAULT_MIN_STD), atol=1e-9)
    assert stats.std.min() >= F.DEFAULT_MIN_STD       # contacts never change here: floored, not zero
    z = stats.normalise(feats[0])
    np.testing.assert_allclose(stats.denormalise(z), feats[0], atol=1e-12)
    np.testing.assert_allclose(np.concatenate([stats.normalise(f) for f in feats]).mean(0)[stats.std > 0.02], 0,
                               atol=1e-9)
    p = stats.save(tmp_path / "stats.npz")
    back = F.load_stats(p)
    np.testing.assert_array_equal(back.mean, stats.mean)
    np.testing.assert_array_equal(back.std, stats.std)
    with pytest.raises(KirinError, match="already exists"):
        stats.save(p)


def test_feature_stats_loader_rejects(tmp_path):
    stats = F.FeatureStats(mean=np.zeros(F.FEATURE_DIM), std=np.ones(F.FEATURE_DIM))
    good = dict(np.load(stats.save(tmp_path / "s.npz")))
    for change, msg in [(dict(version=np.array(9)), "version"), (dict(format=np.array("x")), "not a Kirin"),
                        (dict(layout=np.array(["root:1"])), "layout")]:
        np.savez(tmp_path / "b.npz", **{**good, **change})
        with pytest.raises(KirinError, match=msg):
            F.load_stats(tmp_path / "b.npz")
    (tmp_path / "t.npz").write_bytes((tmp_path / "s.npz").read_bytes()[:100])
    with pytest.raises(KirinError, match="truncated"):
        F.load_stats(tmp_path / "t.npz")
    with pytest.raises(KirinError, match="empty"):
        F.FeatureStats.from_features([])


def test_feature_weights_per_joint():
    """``block:Joint`` keys weigh one joint's share of a per-joint block, over its block's weight; the rest stay."""
    from kirin_core.body.skeleton import JOINT_INDEX
    from kirin_core.errors import KirinError
    from kirin_core.motion.features import FEATURE_DIM, SLICES, block_weights
    w = block_weights({"rotations_6d:spine1": 2.0, "rotations_6d": 1.5, "joint_positions:Head": 3.0,
                       "joint_velocities:Tail7": 0.5})
    rot = w[SLICES["rotations_6d"]].reshape(-1, 6)
    assert np.all(rot[JOINT_INDEX["spine1"]] == 2.0) and np.all(np.delete(rot, JOINT_INDEX["spine1"], 0) == 1.5)
    pos = w[SLICES["joint_positions"]].reshape(-1, 3)                 # joints 1…34: the root has no row
    assert np.all(pos[JOINT_INDEX["Head"] - 1] == 3.0) and (pos == 3.0).sum() == 3
    vel = w[SLICES["joint_velocities"]].reshape(-1, 3)
    assert np.all(vel[JOINT_INDEX["Tail7"]] == 0.5) and (vel == 0.5).sum() == 3
    assert (w != 1.0).sum() == 6 * 35 + 3 + 3 and w.shape == (FEATURE_DIM,)
    for bad in ({"rotations_6d:Wing": 2.0}, {"root_height:Head": 2.0}, {"joint_positions:root": 2.0},
                {"rotations_6d:Head": 0.0}, {"rotations_6d:Head": True}):
        with pytest.raises(KirinError):
            block_weights(bad)
