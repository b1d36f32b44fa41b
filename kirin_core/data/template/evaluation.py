"""`kirin template eval`: how closely the template's species presets reproduce the species' meshes (Chamfer after a
similarity alignment, % of body length; target ≤ 2 %)."""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ...body.model import BodyModel, body_length
from .. import quaternius as qz
from .geometry import sample_surface


def similarity(A: np.ndarray, B: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Umeyama: s, R, t minimising |s R A + t − B|² for paired points."""
    ma, mb = A.mean(0), B.mean(0)
    a, b = A - ma, B - mb
    U, S, Vt = np.linalg.svd(b.T @ a / len(A))
    d = np.sign(np.linalg.det(U @ Vt))
    Dm = np.diag([1, 1, d])
    R = U @ Dm @ Vt
    s = float(np.trace(np.diag(S) @ Dm) / (a * a).sum(1).mean())
    return s, R, mb - s * R @ ma


def chamfer_after_similarity(Va: np.ndarray, Fa: np.ndarray, Vb: np.ndarray, Fb: np.ndarray, count: int = 20000,
                             iters: int = 25) -> float:
    """Symmetric surface Chamfer (mean of both mean nearest distances, metres of B) after aligning A onto B."""
    pa, _ = sample_surface(Va, Fa, count, seed=11)
    pb, _ = sample_surface(Vb, Fb, count, seed=12)
    tb = cKDTree(pb)
    s = np.sqrt(((pb - pb.mean(0)) ** 2).sum(1).mean() / ((pa - pa.mean(0)) ** 2).sum(1).mean())
    R, t = np.eye(3), pb.mean(0) - s * pa.mean(0)
    for _ in range(iters):
        x = s * pa @ R.T + t
        _, i = tb.query(x)
        _, j = cKDTree(x).query(pb)
        s, R, t = similarity(np.concatenate([pa, pa[j]]), np.concatenate([pb[i], pb]))
    x = s * pa @ R.T + t
    return float(0.5 * (tb.query(x)[0].mean() + cKDTree(x).query(pb)[0].mean()))


def evaluate(model: BodyModel) -> list[dict]:
    """One row per shared species: its preset's Chamfer to its mesh (% of body length) and the preset's β norm."""
    rows = []
    for s in qz.SPECIES:
        a = qz.load_asset(s)
        beta = model.preset(s)
        v = model.shaped_vertices(beta)
        d = chamfer_after_similarity(v, model.faces, a.vertices, a.faces)
        bl = float(body_length(a.joints))
        rows.append({"species": s, "chamfer_percent": 100.0 * d / bl, "beta_norm": float(np.linalg.norm(beta))})
    return rows


def format_table(rows: list[dict]) -> str:
    """The rows of :func:`evaluate` as a Markdown table."""
    lines = ["| species | Chamfer % of body length | β norm |", "|---|---|---|"]
    lines += [f"| {r['species']} | {r['chamfer_percent']:.2f} | {r['beta_norm']:.2f} |" for r in rows]
    return "\n".join(lines)
