"""Sampling a glTF animation (step 1 of :mod:`kirin_core.data.quaternius_clips`): every node's world matrix at
given times, a looped clip's times wrapped and its loop closed, and the rotation part of scaled matrices — the
glTF-side arithmetic the asset source builds on, apart from any Quaternius specifics."""
from __future__ import annotations

import numpy as np

from ...gltf import GLTF, Channel, quat_xyzw_to_matrix, sample_channel

# ---- sampling the glTF animation ------------------------------------------------------------------------------
def _loop_channel(ch: Channel, period: float) -> Channel:
    """The channel with its first key repeated at ``period`` (closes a loop whose last key precedes the first pose)."""
    if ch.interpolation == "CUBICSPLINE" or period <= ch.times[-1] + 1e-9:
        return ch
    return Channel(node=ch.node, path=ch.path, times=np.append(ch.times, period),
                   values=np.concatenate([ch.values, ch.values[:1]]), interpolation=ch.interpolation)


def world_transforms(g: GLTF, anim_index: int, times: np.ndarray, period: float | None = None) -> np.ndarray:
    """(T, N, 4, 4) world matrices of every node of ``g`` (glTF frame) at ``times`` for one animation; with ``period``
    the times wrap around it (a looped clip) and the loop is closed by :func:`_loop_channel`."""
    t = np.asarray(times, dtype=np.float64)
    anim = g.animations[anim_index]
    chans = anim.channels if period is None else [_loop_channel(c, period) for c in anim.channels]
    if period is not None:
        t = np.mod(t, period)
    n_t = len(t)
    trs = {n.index: [np.broadcast_to(n.translation, (n_t, 3)), np.broadcast_to(n.rotation, (n_t, 4)),
                     np.broadcast_to(n.scale, (n_t, 3))] for n in g.nodes}
    slot = {"translation": 0, "rotation": 1, "scale": 2}
    for c in chans:
        if c.path in slot:
            trs[c.node][slot[c.path]] = sample_channel(c, t)
    world: list[np.ndarray | None] = [None] * len(g.nodes)

    def solve(i: int) -> np.ndarray:
        if world[i] is None:
            n = g.nodes[i]
            if n.matrix is not None and not any(c.node == i for c in chans):
                local = np.broadcast_to(n.matrix, (n_t, 4, 4))
            else:
                tr, rot, sc = trs[i]
                local = np.zeros((n_t, 4, 4))
                local[:, :3, :3] = quat_xyzw_to_matrix(rot) * sc[:, None, :]
                local[:, :3, 3] = tr
                local[:, 3, 3] = 1.0
            world[i] = local if n.parent < 0 else solve(n.parent) @ local
        return world[i]

    return np.stack([solve(i) for i in range(len(g.nodes))], axis=1)


def _orthonormal(m: np.ndarray) -> np.ndarray:
    """Rotation part (polar decomposition) of (..., 3, 3) matrices that may carry scale."""
    u, _, vt = np.linalg.svd(m)
    det = np.linalg.det(u @ vt)
    u[..., :, -1] *= np.where(det < 0, -1.0, 1.0)[..., None]
    return u @ vt
