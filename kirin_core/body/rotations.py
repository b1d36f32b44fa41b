"""All rotation maths of Kirin, vectorised over leading axes (numpy 1.26 and 2.x).

Conventions (DESIGN.md §2): quaternions are ``(w, x, y, z)``; rotation matrices act on column vectors; the 6D
representation is the first two matrix *columns* ``[c0, c1]`` (Zhou et al. 2019) and maps back to SO(3) by
Gram–Schmidt; axis-angle is a 3-vector whose norm is the angle in radians. Every other module calls these functions
and never re-derives a conversion.
"""
from __future__ import annotations

import numpy as np

_EPS = 1e-12


def _f(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a)
    return a if a.dtype in (np.float32, np.float64) else a.astype(np.float64)


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternions with a non-negative w (the canonical hemisphere)."""
    q = _f(q)
    q = q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), _EPS)
    return np.where(q[..., :1] < 0, -q, q)


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``)."""
    a, b = _f(a), _f(b)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """The inverse of a unit quaternion."""
    q = _f(q)
    return q * np.array([1.0, -1.0, -1.0, -1.0], dtype=q.dtype)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (need not be unit) → (..., 3, 3) rotation matrices."""
    q = _f(q)
    q = q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), _EPS)
    w, x, y, z = np.moveaxis(q, -1, 0)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    m = np.stack([
        1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy),
        2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx),
        2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy),
    ], axis=-1)
    return m.reshape(q.shape[:-1] + (3, 3))


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices → (..., 4) unit quaternions with w ≥ 0 (Shepperd's stable method)."""
    m = _f(m)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    tr = m00 + m11 + m22
    # Four candidate solutions; pick the numerically largest denominator per element.
    cands = np.stack([
        np.stack([1 + tr, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1),
        np.stack([m[..., 2, 1] - m[..., 1, 2], 1 + m00 - m11 - m22, m[..., 0, 1] + m[..., 1, 0],
                  m[..., 0, 2] + m[..., 2, 0]], -1),
        np.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0], 1 - m00 + m11 - m22,
                  m[..., 1, 2] + m[..., 2, 1]], -1),
        np.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1],
                  1 - m00 - m11 + m22], -1),
    ], axis=-2)
    choice = np.argmax(np.stack([tr, m00, m11, m22], -1), axis=-1)
    q = np.take_along_axis(cands, choice[..., None, None], axis=-2)[..., 0, :]
    return quat_normalize(q)


def axis_angle_to_matrix(aa: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle → (..., 3, 3) by Rodrigues' formula (exact at zero)."""
    return quat_to_matrix(axis_angle_to_quat(aa))


def axis_angle_to_quat(aa: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle → (..., 4) unit quaternions."""
    aa = _f(aa)
    angle = np.linalg.norm(aa, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(x/2)/x with its Taylor series near zero.
    small = angle < 1e-6
    safe = np.where(small, 1.0, angle)
    k = np.where(small, 0.5 - angle * angle / 48.0, np.sin(half) / safe)
    return np.concatenate([np.cos(half), aa * k], axis=-1)


def quat_to_axis_angle(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions → (..., 3) axis-angle with angle in [0, π]."""
    q = quat_normalize(q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    small = s < 1e-7
    k = np.where(small, 2.0, angle / np.where(small, 1.0, s))
    return v * k


def matrix_to_axis_angle(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) → (..., 3) axis-angle."""
    return quat_to_axis_angle(matrix_to_quat(m))


def matrix_to_6d(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) → (..., 6): the first two columns, concatenated."""
    m = _f(m)
    return np.concatenate([m[..., :, 0], m[..., :, 1]], axis=-1)


def sixd_to_matrix(r: np.ndarray) -> np.ndarray:
    """(..., 6) → (..., 3, 3) in SO(3) by Gram–Schmidt on the two columns (Zhou et al.'s map)."""
    r = _f(r)
    a1, a2 = r[..., :3], r[..., 3:6]
    b1 = a1 / np.maximum(np.linalg.norm(a1, axis=-1, keepdims=True), _EPS)
    a2 = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    b2 = a2 / np.maximum(np.linalg.norm(a2, axis=-1, keepdims=True), _EPS)
    b3 = np.cross(b1, b2)
    return np.stack([b1, b2, b3], axis=-1)


def quat_slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """Spherical interpolation from ``q0`` to ``q1`` at fraction ``t`` (broadcast against the leading axes), along
    the shorter arc."""
    q0, q1 = quat_normalize(q0), quat_normalize(q1)
    t = np.asarray(t, dtype=q0.dtype)[..., None]
    d = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(d < 0, -q1, q1)
    d = np.clip(np.abs(d), 0.0, 1.0)
    theta = np.arccos(d)
    sin_t = np.sin(theta)
    near = sin_t < 1e-6
    safe = np.where(near, 1.0, sin_t)
    w0 = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    w1 = np.where(near, t, np.sin(t * theta) / safe)
    return quat_normalize(w0 * q0 + w1 * q1)


def geodesic_angle(r1: np.ndarray, r2: np.ndarray) -> np.ndarray:
    """Angle in [0, π] of the relative rotation ``r1ᵀ r2`` for (..., 3, 3) matrices.

    Uses atan2(sin, cos) of the relative rotation, so it is exactly 0 for equal inputs and accurate near 0 and π."""
    rel = np.swapaxes(_f(r1), -1, -2) @ _f(r2)
    cos = 0.5 * (np.trace(rel, axis1=-2, axis2=-1) - 1.0)
    vee = np.stack([rel[..., 2, 1] - rel[..., 1, 2], rel[..., 0, 2] - rel[..., 2, 0], rel[..., 1, 0] - rel[..., 0, 1]], -1)
    sin = 0.5 * np.linalg.norm(vee, axis=-1)
    return np.arctan2(sin, cos)


def random_rotations(shape: tuple[int, ...], rng: np.random.Generator, max_angle: float = np.pi) -> np.ndarray:
    """Random rotation matrices: uniform axes, angles uniform in [0, max_angle]."""
    axis = rng.normal(size=shape + (3,))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = rng.uniform(0.0, max_angle, size=shape + (1,))
    return axis_angle_to_matrix(axis * angle)


_AXIS = {"X": 0, "Y": 1, "Z": 2}


def _euler_axes(order: str) -> tuple[int, int, int]:
    axes = tuple(_AXIS.get(c, -1) for c in order.upper())
    if len(axes) != 3 or sorted(axes) != [0, 1, 2]:
        raise ValueError(f"Euler order must be a permutation of XYZ, got {order!r}")
    return axes  # type: ignore[return-value]


def _axis_rotation(axis: int, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    m = np.zeros(np.shape(angle) + (3, 3))
    i, j, k = axis, (axis + 1) % 3, (axis + 2) % 3
    m[..., i, i] = 1.0
    m[..., j, j] = c
    m[..., k, k] = c
    m[..., k, j] = s
    m[..., j, k] = -s
    return m


def euler_to_matrix(angles: np.ndarray, order: str) -> np.ndarray:
    """(..., 3) Euler angles in radians → (..., 3, 3), *intrinsic* in the given order (BVH's channel order):
    ``order="ZXY"`` with angles ``(a, b, c)`` is ``Rz(a) · Rx(b) · Ry(c)`` (the last axis is applied first).

    Blender names the same rotation by the reversed string (Euler order ``'YXZ'``)."""
    angles = _f(angles)
    i, j, k = _euler_axes(order)
    return _axis_rotation(i, angles[..., 0]) @ _axis_rotation(j, angles[..., 1]) @ _axis_rotation(k, angles[..., 2])


def matrix_to_euler(m: np.ndarray, order: str) -> np.ndarray:
    """Inverse of :func:`euler_to_matrix`: (..., 3, 3) → (..., 3) angles in radians, the middle one in [-π/2, π/2].

    At gimbal lock (middle angle ±π/2) the last angle is set to 0 and the first carries the whole rotation."""
    m = _f(m)
    i, j, k = _euler_axes(order)
    s = 1.0 if (j - i) % 3 == 1 else -1.0        # +1 for cyclic orders (XYZ, YZX, ZXY)
    mid = np.arcsin(np.clip(s * m[..., i, k], -1.0, 1.0))
    first = np.arctan2(-s * m[..., j, k], m[..., k, k])
    last = np.arctan2(-s * m[..., i, j], m[..., i, i])
    lock = np.sqrt(m[..., j, k] ** 2 + m[..., k, k] ** 2) < 1e-9
    if np.any(lock):
        # last = 0 → m = R_i(first) R_j(mid): read ``first`` from the rotation about axis i.
        ri = m @ np.swapaxes(_axis_rotation(j, mid), -1, -2)
        a, b = (i + 1) % 3, (i + 2) % 3
        first = np.where(lock, np.arctan2(ri[..., b, a], ri[..., a, a]), first)
        last = np.where(lock, 0.0, last)
    return np.stack([first, mid, last], axis=-1)


def quat_to_blender_euler(q: np.ndarray, order: str) -> np.ndarray:
    """(..., 4) quaternions (w, x, y, z) → (..., 3) Euler angles as Blender keys them: ``order`` is Blender's rotation
    mode ("XYZ": X applied first, the matrix Rz·Ry·Rx — :func:`euler_to_matrix`'s order reversed), the values indexed
    X, Y, Z whatever the order."""
    ours = order.upper()[::-1]
    angles = matrix_to_euler(quat_to_matrix(q), ours)
    out = np.empty_like(angles)
    for n, axis in enumerate(ours):
        out[..., _AXIS[axis]] = angles[..., n]
    return out


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 3, 3) shortest-arc rotations taking the directions of ``a`` onto those of ``b`` (..., 3).

    Zero vectors give the identity; opposite directions turn by π about an axis perpendicular to ``a``."""
    a, b = _f(a), _f(b)
    na, nb = np.linalg.norm(a, axis=-1, keepdims=True), np.linalg.norm(b, axis=-1, keepdims=True)
    degenerate = (na[..., 0] < _EPS) | (nb[..., 0] < _EPS)
    a = a / np.maximum(na, _EPS)
    b = b / np.maximum(nb, _EPS)
    w = 1.0 + np.sum(a * b, axis=-1, keepdims=True)
    v = np.cross(a, b)
    opposite = w[..., 0] < 1e-9
    if np.any(opposite):
        ref = np.where(np.abs(a[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
        perp = np.cross(a, ref)
        v = np.where(opposite[..., None], perp / np.maximum(np.linalg.norm(perp, axis=-1, keepdims=True), _EPS), v)
        w = np.where(opposite[..., None], 0.0, w)
    q = np.concatenate([w, v], axis=-1)
    q = np.where(degenerate[..., None], np.array([1.0, 0.0, 0.0, 0.0]), q)
    return quat_to_matrix(q)
