"""The measures of ``kirin bench direct`` on motion whose answer is known."""
import numpy as np
import pytest

from kirin_core.body.model import load_default_model
from kirin_core.diffusion import bench_direct as B
from kirin_core.motion.clip import MotionClip


def _still_clip(frames=20):
    rest = load_default_model().rest_joints(None)
    rot = np.tile([1.0, 0.0, 0.0, 0.0], (frames, len(rest), 1))
    return MotionClip(rest_joints=rest, rotations=rot, root_translation=np.tile(rest[0], (frames, 1)), fps=20.0)


def test_path_errors_on_a_known_offset():
    pts = np.array([[0.0, 0.0], [0.0, -10.0]])               # a straight 10 m path along −Y
    t = np.linspace(0, 1, 50)
    root = np.stack([np.full(50, 0.1), -10 * t], 1)           # 0.1 m to the side, facing along it
    err, head = B.path_errors(root, np.zeros(50), pts)
    assert err == pytest.approx(1.0)                            # 0.1 m of 10 m
    assert head == pytest.approx(0.0, abs=1e-9)
    _, head = B.path_errors(root, np.full(50, np.radians(20)), pts)
    assert head == pytest.approx(20.0)


def test_frame_accel_sees_a_jolt_and_not_a_still_pose():
    c = _still_clip()
    assert np.allclose(B.frame_accel(c), 0.0)
    tr = c.root_translation.copy()
    tr[10:, 0] += 0.05                                           # a 5 cm step in one frame
    a = B.frame_accel(c.copy(root_translation=tr))
    assert a.argmax() in (8, 9) and a.max() == pytest.approx(0.05 * 400 / c.body_length(), rel=1e-6)


def test_data_p99_is_a_real_figure_of_our_data():
    p99 = B.data_accel_p99(clips=4)
    assert np.isfinite(p99) and 5.0 < p99 < 2000.0


def test_ground_speed_of_a_known_travel():
    c = _still_clip()
    assert B.ground_speed(c) == 0.0
    tr = c.root_translation.copy()
    tr[:, 1] -= np.arange(20) * 0.05                             # 1 m/s at 20 fps along −Y
    assert B.ground_speed(c.copy(root_translation=tr)) == pytest.approx(1.0 / c.body_length(), rel=1e-9)
