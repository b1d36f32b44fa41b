"""A small exact triangle rasteriser in numpy: silhouettes (and optionally a depth buffer) of a projected mesh.

Pixel (x, y) covers the point (x + 0.5, y + 0.5) of image coordinates (origin top-left, as the keypoint files). A
pixel is inside when its centre lies in a projected triangle (edge functions, either winding). Triangles are
processed in groups by bounding-box size, each group as one vectorised (faces × box pixels) test, so a 7,884-face
mesh at 256² takes a few milliseconds — no Python loop over faces.
"""
from __future__ import annotations

import numpy as np


def rasterize(uv: np.ndarray, faces: np.ndarray, size: tuple[int, int], depth: np.ndarray | None = None
              ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Silhouette (H, W) bool of triangles ``faces`` over projected vertices ``uv`` (V, 2) in pixels; with per-vertex
    ``depth`` (V,) also the nearest depth per pixel (inf outside), interpolated linearly in screen space."""
    W, H = int(size[0]), int(size[1])
    mask = np.zeros(H * W, dtype=bool)
    zbuf = np.full(H * W, np.inf) if depth is not None else None
    tri = uv[faces]                                                    # (F, 3, 2)
    ok = np.all(np.isfinite(tri), axis=(1, 2))
    if depth is not None:
        ok &= np.all(depth[faces] > 0, axis=1)
    lo = np.floor(tri.min(1) - 0.5).astype(np.int64)
    hi = np.ceil(tri.max(1) - 0.5).astype(np.int64)
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [W - 1, H - 1])
    ok &= np.all(hi >= lo, axis=1)
    ext = (hi - lo).max(1) + 1
    for k in (2, 4, 8, 16, 32, 64, 128, 256, 512, 1024, 4096):
        sel = np.flatnonzero(ok & (ext <= k) & (ext > k // 2 if k > 2 else True))
        if sel.size == 0:
            continue
        for chunk in np.array_split(sel, max(1, sel.size * k * k // 2_000_000 + 1)):
            t = tri[chunk]
            off = np.arange(k)
            px = lo[chunk, 0, None, None] + off[None, None, :]          # (n, 1, k)
            py = lo[chunk, 1, None, None] + off[None, :, None]          # (n, k, 1)
            cx, cy = px + 0.5, py + 0.5
            a, b, c = t[:, 0], t[:, 1], t[:, 2]

            def edge(p, q):
                return ((q[:, 0, None, None] - p[:, 0, None, None]) * (cy - p[:, 1, None, None])
                        - (q[:, 1, None, None] - p[:, 1, None, None]) * (cx - p[:, 0, None, None]))
            e0, e1, e2 = edge(b, c), edge(c, a), edge(a, b)
            inside = ((e0 >= 0) & (e1 >= 0) & (e2 >= 0)) | ((e0 <= 0) & (e1 <= 0) & (e2 <= 0))
            inside &= (px <= hi[chunk, 0, None, None]) & (py <= hi[chunk, 1, None, None])
            area = e0 + e1 + e2
            inside &= np.abs(area) > 1e-12
            n_i, y_i, x_i = np.nonzero(inside)
            flat = (py[n_i, y_i, 0] * W + px[n_i, 0, x_i])
            mask[flat] = True
            if zbuf is not None:
                dz = depth[faces[chunk]]                                # (n, 3)
                ar = area[n_i, y_i, x_i]
                z = (e0[n_i, y_i, x_i] * dz[n_i, 0] + e1[n_i, y_i, x_i] * dz[n_i, 1]
                     + e2[n_i, y_i, x_i] * dz[n_i, 2]) / ar
                np.minimum.at(zbuf, flat, z)
    mask = mask.reshape(H, W)
    return mask if zbuf is None else (mask, zbuf.reshape(H, W))


def silhouette_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two boolean masks (1.0 when both are empty)."""
    a, b = np.asarray(a, bool), np.asarray(b, bool)
    union = np.logical_or(a, b).sum()
    return 1.0 if union == 0 else float(np.logical_and(a, b).sum() / union)
