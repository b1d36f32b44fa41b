"""Step 4 of the build: registration of the base mesh onto one species.

A skeleton-driven warp (each vertex follows its bones from the canonical to the species skeleton, cross-sections
scaled by the body-length ratio), then non-rigid ICP: bidirectional closest points with normal compatibility,
uniform-Laplacian regularisation towards the warped shape with a decreasing stiffness, one sparse factorisation per
iteration. This puts all species in correspondence.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import factorized
from scipy.spatial import cKDTree

from ...body.model import body_length
from ...body.skeleton import NUM_JOINTS
from ...rig.mesh_io import vertex_normals
from .. import quaternius as qz
from .geometry import sample_surface, uniform_laplacian
from .skeleton import leaf_tails, skeleton_warp


def register(X0: np.ndarray, F: np.ndarray, W: np.ndarray, Jc: np.ndarray, Tc: np.ndarray,
             asset: qz.QuaterniusAsset, off: np.ndarray, iters: int = 30) -> tuple[np.ndarray, np.ndarray]:
    """The base mesh ``X0`` (canonical joints ``Jc``, tails ``Tc``, weights ``W``) warped then fitted by non-rigid
    ICP onto one species, in place (metres), and that species' joints."""
    bl = float(body_length(asset.joints))
    Js = asset.joints
    Ts = leaf_tails(Js, bl, {j: off[j] for j in range(NUM_JOINTS)})
    X = skeleton_warp(X0, W, Jc, Tc, Js, Ts, radial=bl)
    Xref = X.copy()
    P, N = sample_surface(asset.vertices, asset.faces, 20000, seed=1)
    tree = cKDTree(P)
    L = uniform_laplacian(len(X), F)
    LtL = (L.T @ L).tocsc()
    delta = L @ Xref
    n = len(X)
    for it in range(iters):
        alpha = 30.0 * (0.02 / 30.0) ** (it / (iters - 1))
        nx = vertex_normals(X, F)
        d, i = tree.query(X)
        wf = ((nx * N[i]).sum(1) > 0.2).astype(np.float64)
        C = P[i]
        t2 = cKDTree(X)
        d2, j = t2.query(P)
        ok = (nx[j] * N).sum(1) > 0.2
        wb = np.bincount(j[ok], minlength=n).astype(np.float64)
        B = np.zeros((n, 3))
        for c in range(3):
            B[:, c] = np.bincount(j[ok], weights=P[ok, c], minlength=n)
        B = np.where(wb[:, None] > 0, B / np.maximum(wb, 1)[:, None], 0.0)
        wb = np.minimum(wb, 3.0) * 0.5
        A = (alpha * LtL + sp.diags(wf + wb)).tocsc()
        solve = factorized(A)
        rhs = alpha * (L.T @ delta) + wf[:, None] * C + wb[:, None] * B
        X = np.stack([solve(rhs[:, c]) for c in range(3)], axis=1)
    return X, Js
