"""Where the fit starts (:mod:`kirin_core.rig.fit`): orientation hypotheses for the template on an asset, and the
flat support (a base plate, a ground patch) that is left out of the fit. Moved out of ``fit.py`` unchanged."""
from __future__ import annotations

import numpy as np

from ..body.rotations import geodesic_angle


def axis_rotations() -> np.ndarray:
    """The 24 proper rotations that map coordinate axes onto coordinate axes."""
    mats = []
    for perm in ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)):
        for signs in np.ndindex(2, 2, 2):
            m = np.zeros((3, 3))
            for r, c in enumerate(perm):
                m[r, c] = 1.0 if signs[r] == 0 else -1.0
            if np.linalg.det(m) > 0:
                mats.append(m)
    return np.array(mats)


def orientation_hypotheses(points: np.ndarray, kinds: bool = False):
    """Candidate rotations R (asset ← template): the 24 axis-aligned ones, the 24 of the asset's principal frame and
    the principal frame's :func:`sagittal_hypotheses`; with ``kinds`` also a bool array, True for the sagittal
    ones."""
    axis = axis_rotations()
    c = points - points.mean(0)
    _, _, vt = np.linalg.svd(c[:: max(1, len(c) // 4000)], full_matrices=False)
    frame = vt.T
    if np.linalg.det(frame) < 0:
        frame[:, 2] *= -1
    # Template principal order is (length=Y, height=Z, width=X) roughly; map its axes onto the asset's.
    tmpl_frame = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # columns: Y, Z, X in template
    pca = np.array([frame @ a @ tmpl_frame.T for a in axis])
    sag = sagittal_hypotheses(frame[:, 2], frame[:, 0])
    hyps = np.concatenate([axis, pca, sag])
    is_sag = np.r_[np.zeros(len(axis) + len(pca), bool), np.ones(len(sag), bool)]
    # Drop near-duplicates (within 20°: an almost axis-aligned asset gives nearly the same set twice).
    apart = geodesic_angle(hyps[:, None], hyps[None, :]) > np.radians(20.0)      # (H, H), all pairs at once
    keep: list[int] = []
    for i in range(len(hyps)):
        if apart[i, keep].all():
            keep.append(i)
    return (hyps[keep], is_sag[keep]) if kinds else hyps[keep]


SAGITTAL_STEP_DEG = 30.0
SAGITTAL_GAIN = 0.8        # ... and each must cost under this fraction of the best principal-frame start


def sagittal_hypotheses(width: np.ndarray, major: np.ndarray, step_deg: float = SAGITTAL_STEP_DEG) -> np.ndarray:
    """Rotations that put the template's width axis (X) on ``width`` (either way) and its length axis anywhere in the
    plane across it, every ``step_deg``. Why: an animal is narrow, so its thinnest principal axis is its width, but
    its longest need not be its length — a long neck and head (an alpaca) tilt the principal frame in the body's own
    plane, and every one of the 24 principal-frame hypotheses then started 30–45° off (the suite's rotated alpaca was
    fitted upside down and refused)."""
    w = np.asarray(width, np.float64) / np.linalg.norm(width)
    u = np.asarray(major, np.float64) - np.dot(major, w) * w
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    out = []
    for sign in (1.0, -1.0):
        for theta in np.radians(np.arange(0.0, 360.0, step_deg)):
            y = np.cos(theta) * u + np.sin(theta) * v
            x = sign * w
            out.append(np.stack([x, y, np.cross(x, y)], axis=1))
    return np.array(out)


SUPPORT_BAND = 0.15        # a base plate or ground patch lies in the lowest 15 % of the extent along some axis
SUPPORT_BIN = 0.005        # in slabs this thin (fraction of the extent) ...
SUPPORT_DENSITY = 0.04     # ... holding this fraction of the surface points or more
SUPPORT_SPREAD = 0.5       # and spanning at least half the points' extent across the axis


def support_points(points: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, float]:
    """Which surface points belong to a flat support under the animal (a display base, a ground patch), the
    support's normal (None when there is none) and its top along that normal (points with ``p·n ≤ top`` are support).

    A support is what the template has no counterpart for and what misleads every orientation hypothesis (a plate
    1.3× the footprint is most of the surface): along each asset axis and each principal axis, the lowest
    SUPPORT_BAND of the extent is cut into SUPPORT_BIN-thin slabs; slabs holding ≥ SUPPORT_DENSITY of all points
    whose points span ≥ SUPPORT_SPREAD of the whole cloud across the axis are flat support (a lying animal's belly
    or a standing animal's paws are neither that dense nor that wide); everything up to the top dense slab goes."""
    pts = np.asarray(points, np.float64)
    c = pts - pts.mean(0)
    _, _, vt = np.linalg.svd(c[:: max(1, len(c) // 4000)], full_matrices=False)
    dirs = np.concatenate([np.eye(3), -np.eye(3), vt, -vt])
    best, best_mask, best_dir, best_top = 0.0, np.zeros(len(pts), bool), None, float("-inf")
    for n in dirs:
        h = pts @ n
        lo, ext = float(h.min()), float(np.ptp(h))
        if ext <= 0:
            continue
        nb = int(round(SUPPORT_BAND / SUPPORT_BIN))
        idx = np.floor((h - lo) / (SUPPORT_BIN * ext)).astype(np.int64)
        counts = np.bincount(idx[idx < nb], minlength=nb)
        dense = np.flatnonzero(counts >= SUPPORT_DENSITY * len(pts))
        if dense.size == 0:
            continue
        across = c - np.outer(c @ n, n)
        span_all = np.ptp(across, axis=0).max()
        slab = across[np.isin(idx, dense)]
        if np.ptp(slab, axis=0).max() < SUPPORT_SPREAD * span_all:
            continue
        top = lo + (dense.max() + 2) * SUPPORT_BIN * ext
        mask = h <= top
        if mask.mean() > best and mask.mean() < 0.95:
            best, best_mask, best_dir, best_top = float(mask.mean()), mask, n, top
    return best_mask, best_dir, best_top
