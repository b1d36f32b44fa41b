"""Analytic leg IK in each leg's sagittal plane, vectorised over frames.

A leg is three bones: a = top→mid (shoulder→elbow, hip→stifle), b = mid→low (elbow→wrist, stifle→hock),
c = low→paw (the metacarpus/metatarsus with the paw). The distal bone c gets a prescribed pitch φ (so the paw stays
plausible: upright in stance, folded back in swing); a and b are then an exact 2-link solve for the rest of the
distance, bending the middle joint the same way it bends at rest. A roll about the body's long axis (Y) at the top
joint takes up the sideways offset. In the parent joint's frame (SMAL: local rotations in rest-world axes) the leg's
local rotations are ``R_top = Ry(ψ)·Rx(θ1)``, ``R_mid = Rx(θ2 − θ1)``, ``R_low = Rx(φ − θ2)``, so bone a points along
``Ry(ψ)Rx(θ1)a``, b along ``Ry(ψ)Rx(θ2)b`` and c along ``Ry(ψ)Rx(φ)c``. Positive Rx angles swing a downward bone's
lower end backwards (+Y). Targets out of reach are clamped (the leg stretches to 99.9 % of its length toward it).
"""
from __future__ import annotations

import numpy as np

_EPS = 1e-9


def _rx(angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    m = np.zeros(np.shape(angle) + (3, 3))
    m[..., 0, 0] = 1.0
    m[..., 1, 1], m[..., 1, 2], m[..., 2, 1], m[..., 2, 2] = c, -s, s, c
    return m


def _ry(angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    m = np.zeros(np.shape(angle) + (3, 3))
    m[..., 1, 1] = 1.0
    m[..., 0, 0], m[..., 0, 2], m[..., 2, 0], m[..., 2, 2] = c, s, -s, c
    return m


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def solve_leg(chain_rest: np.ndarray, parent_rot: np.ndarray, top_pos: np.ndarray, target: np.ndarray,
              phi: np.ndarray, paw: np.ndarray | None = None, follow: np.ndarray | float = 0.0,
              max_roll: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations of one leg.

    chain_rest: (4, 3) rest positions top, mid, low, paw; parent_rot: (T, 3, 3) global rotation of the top joint's
    parent; top_pos: (T, 3) world position of the top joint; target: (T, 3) world paw target; phi: (T,) pitch of bone
    c in the parent frame; paw: (T,) extra pitch of the paw joint (default 0: the paw keeps c's rest attitude
    relative to the parent); follow: (T,) or scalar, the fraction by which c also turns with the top→target line
    (only when the paw is behind: the heel lifts before toe-off, so the leg reaches further back). Returns ((T, 4, 3, 3) local rotations of top, mid, low, paw; (T,) reach residual m).
    """
    a, b, c = np.diff(np.asarray(chain_rest, dtype=np.float64), axis=0)
    d = np.einsum("tba,tb->ta", parent_rot, target - top_pos)             # target in the parent frame
    phi = np.asarray(phi, dtype=np.float64)
    x_rest = a[0] + b[0] + c[0]
    z_plane = -np.sqrt(np.maximum(d[:, 0] ** 2 + d[:, 2] ** 2 - x_rest ** 2, 1e-12))
    roll = _wrap(np.arctan2(d[:, 0], d[:, 2]) - np.arctan2(x_rest, z_plane))
    roll = np.clip(roll, -max_roll, max_roll)

    line_rest = np.arctan2(a[2] + b[2] + c[2], a[1] + b[1] + c[1])
    phi = phi + np.asarray(follow, dtype=np.float64) * np.maximum(_wrap(np.arctan2(z_plane, d[:, 1]) - line_rest), 0.0)
    u = complex(a[1], a[2])
    v = complex(b[1], b[2])
    cc = complex(c[1], c[2])
    tgt = (d[:, 1] + 1j * z_plane) - np.exp(1j * phi) * cc
    lu, lv = abs(u), abs(v)
    dist = np.clip(np.abs(tgt), abs(lu - lv) + 1e-6, 0.999 * (lu + lv))
    gamma0 = float(np.angle(v / u))                                       # rest bend of the middle joint
    cosg = np.clip((dist ** 2 - lu ** 2 - lv ** 2) / (2.0 * lu * lv), -1.0, 1.0)
    gamma = np.arccos(cosg) * (1.0 if gamma0 >= 0 else -1.0)
    delta = gamma - gamma0
    w = u + np.exp(1j * delta) * v
    theta1 = np.angle(tgt) - np.angle(w)
    theta1 = _wrap(theta1)
    theta2 = theta1 + delta

    rot = np.empty((len(phi), 4, 3, 3))
    rot[:, 0] = _ry(roll) @ _rx(theta1)
    rot[:, 1] = _rx(delta)
    rot[:, 2] = _rx(_wrap(phi - theta2))
    rot[:, 3] = _rx(-phi if paw is None else paw - phi)
    # Residual: how far the solved paw lies from the target (out of reach, or the roll clamp).
    yz = np.exp(1j * theta1) * w + np.exp(1j * phi) * cc
    local = np.stack([np.full_like(phi, x_rest), yz.real, yz.imag], axis=-1)
    got = np.einsum("tab,tb->ta", _ry(roll), local)
    return rot, np.linalg.norm(got - d, axis=-1)


def parent_pitch(parent_rot: np.ndarray) -> np.ndarray:
    """(T,) pitch of a frame in Rx's sense (+ = nose down) from its forward axis (−Y)."""
    f = -parent_rot[..., :, 1]
    return np.arctan2(-f[..., 2], np.hypot(f[..., 0], f[..., 1]))
