"""The paper's crop camera (Sec. 3.1): fixed intrinsics ``K = diag(f, f, 1)``, ``f = 1000``, translation ``E_t``.

Camera frame: OpenCV axes (x right, y down, z forward). The body's root rotation θ_t[0] maps the body (Kirin's
frame: Z up, facing −Y) into this frame, and a body point ``X`` (FK/LBS with zero root translation) sits at
``X + E_t``. ``K`` has no principal point, so it projects to coordinates centred on the crop; Kirin's keypoint files
are in crop pixels with the origin at the top-left, so the crop centre ``(W/2, H/2)`` is added:

    u = f · X_c / Z_c + W/2,    v = f · Y_c / Z_c + H/2.

numpy and torch versions compute the same thing (depth clamped at 1e-6 so points behind the camera stay finite).
"""
from __future__ import annotations

import numpy as np

FOCAL = 1000.0
MIN_DEPTH = 1e-6


def project(points: np.ndarray, size: tuple[int, int], focal: float = FOCAL) -> np.ndarray:
    """(..., 3) camera-frame points → (..., 2) crop pixels; ``size`` is the crop's (width, height)."""
    p = np.asarray(points, dtype=np.float64)
    z = np.maximum(p[..., 2], MIN_DEPTH)
    return np.stack([focal * p[..., 0] / z + 0.5 * size[0], focal * p[..., 1] / z + 0.5 * size[1]], axis=-1)


def project_torch(points, size: tuple[int, int], focal: float = FOCAL):
    """torch twin of :func:`project`."""
    import torch
    z = points[..., 2].clamp_min(MIN_DEPTH)
    return torch.stack([focal * points[..., 0] / z + 0.5 * size[0], focal * points[..., 1] / z + 0.5 * size[1]], -1)
