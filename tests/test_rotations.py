"""Round trips and properties of kirin_core.body.rotations, batched over leading axes, float64 and float32."""
from __future__ import annotations

import numpy as np
import pytest

from kirin_core.body import rotations as rot

RNG = np.random.default_rng(0)


def rand_quats(shape, rng=RNG):
    q = rng.normal(size=shape + (4,))
    return rot.quat_normalize(q)


def same_rotation_quats(a, b, atol=1e-9):
    """q and −q are the same rotation."""
    d = np.abs(np.sum(a * b, axis=-1))
    return np.allclose(d, 1.0, atol=atol)


def is_rotation(m, atol=1e-9):
    eye = np.broadcast_to(np.eye(3), m.shape)
    return np.allclose(np.swapaxes(m, -1, -2) @ m, eye, atol=atol) and np.allclose(np.linalg.det(m), 1.0, atol=atol)


@pytest.mark.parametrize("shape", [(), (7,), (3, 5), (2, 3, 4)])
def test_quat_matrix_round_trip(shape):
    q = rand_quats(shape)
    m = rot.quat_to_matrix(q)
    assert m.shape == shape + (3, 3) and is_rotation(m)
    q2 = rot.matrix_to_quat(m)
    assert q2.shape == q.shape and same_rotation_quats(q, q2)
    assert np.all(q2[..., 0] >= 0)
    assert np.allclose(rot.quat_to_matrix(q2), m, atol=1e-12)


@pytest.mark.parametrize("shape", [(9,), (4, 6)])
def test_6d_round_trip(shape):
    m = rot.quat_to_matrix(rand_quats(shape))
    r6 = rot.matrix_to_6d(m)
    assert r6.shape == shape + (6,)
    assert np.allclose(rot.sixd_to_matrix(r6), m, atol=1e-12)
    assert np.allclose(r6[..., :3], m[..., :, 0]) and np.allclose(r6[..., 3:], m[..., :, 1])


def test_6d_of_arbitrary_vectors_is_so3():
    r6 = RNG.normal(size=(50, 3, 6)) * RNG.uniform(0.1, 10.0, size=(50, 3, 1))
    m = rot.sixd_to_matrix(r6)
    assert is_rotation(m)
    # Gram–Schmidt: the first column is the normalised first vector, the second lies in span(a1, a2).
    a1, a2 = r6[..., :3], r6[..., 3:]
    assert np.allclose(m[..., :, 0], a1 / np.linalg.norm(a1, axis=-1, keepdims=True))
    normal = np.cross(a1, a2)
    assert np.allclose(np.sum(m[..., :, 1] * normal, -1), 0.0, atol=1e-9 * np.linalg.norm(normal, axis=-1).max())


@pytest.mark.parametrize("shape", [(11,), (2, 5)])
def test_axis_angle_round_trip(shape):
    axis = RNG.normal(size=shape + (3,))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = RNG.uniform(0.0, np.pi - 1e-3, size=shape + (1,))
    aa = axis * angle
    m = rot.axis_angle_to_matrix(aa)
    assert is_rotation(m)
    assert np.allclose(rot.matrix_to_axis_angle(m), aa, atol=1e-9)
    assert np.allclose(rot.quat_to_axis_angle(rot.axis_angle_to_quat(aa)), aa, atol=1e-12)


def test_axis_angle_matches_rodrigues():
    aa = RNG.normal(size=(20, 3))
    m = rot.axis_angle_to_matrix(aa)
    for a, r in zip(aa, m):
        t = np.linalg.norm(a)
        k = a / t
        kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        assert np.allclose(r, np.eye(3) + np.sin(t) * kx + (1 - np.cos(t)) * kx @ kx, atol=1e-12)


def test_near_zero_angles():
    for eps in (0.0, 1e-12, 1e-9, 1e-7, 1e-5):
        aa = np.array([eps, -eps / 2, eps / 3])
        m = rot.axis_angle_to_matrix(aa)
        assert is_rotation(m, atol=1e-12)
        assert np.allclose(rot.matrix_to_axis_angle(m), aa, atol=1e-12)
        assert np.allclose(rot.quat_to_axis_angle(rot.axis_angle_to_quat(aa)), aa, rtol=1e-6, atol=1e-15)
    assert np.array_equal(rot.axis_angle_to_matrix(np.zeros(3)), np.eye(3))


def test_near_pi_angles():
    axis = RNG.normal(size=(10, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    for delta in (0.0, 1e-9, 1e-6, 1e-3):
        aa = axis * (np.pi - delta)
        m = rot.axis_angle_to_matrix(aa)
        back = rot.matrix_to_axis_angle(m)
        assert np.allclose(rot.axis_angle_to_matrix(back), m, atol=1e-9)
        assert np.allclose(np.linalg.norm(back, axis=-1), np.pi - delta, atol=1e-7)
        assert same_rotation_quats(rot.matrix_to_quat(m), rot.axis_angle_to_quat(aa))


def test_quat_product_is_matrix_product():
    a, b = rand_quats((30,)), rand_quats((30,))
    ab = rot.quat_multiply(a, b)
    assert np.allclose(rot.quat_to_matrix(ab), rot.quat_to_matrix(a) @ rot.quat_to_matrix(b), atol=1e-12)
    ident = rot.quat_multiply(a, rot.quat_conjugate(a))
    assert np.allclose(ident, [1, 0, 0, 0], atol=1e-12)
    # broadcasting over leading axes
    assert rot.quat_multiply(rand_quats((4, 1)), rand_quats((1, 5))).shape == (4, 5, 4)


def test_slerp():
    q0, q1 = rand_quats((25,)), rand_quats((25,))
    assert same_rotation_quats(rot.quat_slerp(q0, q1, 0.0), q0)
    assert same_rotation_quats(rot.quat_slerp(q0, q1, 1.0), q1)
    mid = rot.quat_slerp(q0, q1, 0.5)
    m0, m1, mm = rot.quat_to_matrix(q0), rot.quat_to_matrix(q1), rot.quat_to_matrix(mid)
    assert np.allclose(rot.geodesic_angle(m0, mm), rot.geodesic_angle(mm, m1), atol=1e-9)
    assert np.allclose(2 * rot.geodesic_angle(m0, mm), rot.geodesic_angle(m0, m1), atol=1e-9)
    # per-element t, and the shorter arc for a sign-flipped end
    t = np.linspace(0, 1, 25)
    assert same_rotation_quats(rot.quat_slerp(q0, -q0, t), q0)
    # nearly equal quaternions do not blow up
    near = rot.quat_normalize(q0 + 1e-9)
    assert np.all(np.isfinite(rot.quat_slerp(q0, near, 0.3)))


def test_geodesic():
    m1 = rot.quat_to_matrix(rand_quats((40,)))
    m2 = rot.quat_to_matrix(rand_quats((40,)))
    g = rot.geodesic_angle(m1, m2)
    assert np.allclose(g, rot.geodesic_angle(m2, m1), atol=1e-12)
    assert np.all((g >= 0) & (g <= np.pi + 1e-12))
    assert np.array_equal(rot.geodesic_angle(m1, m1), np.zeros(40))
    axis = RNG.normal(size=(40, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    half = rot.axis_angle_to_matrix(axis * np.pi)
    assert np.allclose(rot.geodesic_angle(m1, m1 @ half), np.pi, atol=1e-7)
    small = rot.axis_angle_to_matrix(axis * 1e-8)
    assert np.allclose(rot.geodesic_angle(m1, m1 @ small), 1e-8, rtol=1e-3)
    # the angle of a known rotation
    assert np.allclose(rot.geodesic_angle(np.eye(3), rot.axis_angle_to_matrix(axis * 0.7)), 0.7)


def test_float32_inputs():
    q = rand_quats((16,)).astype(np.float32)
    m = rot.quat_to_matrix(q)
    assert m.dtype == np.float32 and is_rotation(m.astype(np.float64), atol=1e-5)
    q2 = rot.matrix_to_quat(m)
    assert q2.dtype == np.float32 and same_rotation_quats(q.astype(np.float64), q2.astype(np.float64), atol=1e-5)
    m6 = rot.sixd_to_matrix(rot.matrix_to_6d(m))
    assert m6.dtype == np.float32 and np.allclose(m6, m, atol=1e-5)
    aa = rot.matrix_to_axis_angle(m)
    assert np.allclose(rot.axis_angle_to_matrix(aa), m, atol=1e-5)
    s = rot.quat_slerp(q, q[::-1], np.float32(0.5))
    assert s.dtype == np.float32
    # integer inputs are promoted, not truncated
    assert rot.quat_to_matrix(np.array([1, 0, 0, 0])).dtype == np.float64


def test_random_rotations():
    m = rot.random_rotations((3, 35), np.random.default_rng(1), max_angle=0.5)
    assert m.shape == (3, 35, 3, 3) and is_rotation(m)
    assert np.all(rot.geodesic_angle(np.eye(3), m) <= 0.5 + 1e-9)
