"""Table-1 metrics on evaluator embeddings (numpy only) and physical metrics on decoded clips.

Embeddings are unit vectors (the evaluator L2-normalises), so distances lie in [0, 2]; MM-Dist / Diversity /
MModality are Euclidean distances between such unit embeddings (Guo et al. use unnormalised ones: the scale differs).
"""
from __future__ import annotations

import numpy as np

from ..body.skeleton import PARENTS
from ..motion.features import foot_contacts
from ..data.motion_checks import penetration, skating


def fid(a: np.ndarray, b: np.ndarray) -> float:
    """Fréchet distance between Gaussians fitted to two embedding sets (N, d)."""
    from scipy import linalg
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    mu1, mu2 = a.mean(0), b.mean(0)
    s1, s2 = np.cov(a, rowvar=False), np.cov(b, rowvar=False)
    covmean, _ = linalg.sqrtm(s1 @ s2, disp=False)
    if not np.isfinite(covmean).all():
        off = np.eye(s1.shape[0]) * 1e-6
        covmean = linalg.sqrtm((s1 + off) @ (s2 + off))
    covmean = np.real(covmean)
    return float(max(0.0, np.sum((mu1 - mu2) ** 2) + np.trace(s1) + np.trace(s2) - 2 * np.trace(covmean)))


def r_precision(motion: np.ndarray, text: np.ndarray, rng: np.random.Generator, pool: int = 32,
                top: int = 3) -> np.ndarray:
    """Top-1…top-k retrieval accuracy: item i's motion ranks its own text among ``pool`` (its own + pool−1 random
    others) by Euclidean distance. Ties count against (strictly closer others)."""
    n = len(motion)
    pool = min(pool, n)
    hits = np.zeros(top)
    for i in range(n):
        others = rng.choice(np.delete(np.arange(n), i), size=pool - 1, replace=False)
        cand = np.concatenate([[i], others])
        d = np.linalg.norm(text[cand] - motion[i], axis=1)
        rank = int(np.sum(d[1:] < d[0]))
        hits += rank < np.arange(1, top + 1)
    return hits / n


def mm_dist(motion: np.ndarray, text: np.ndarray) -> float:
    """Mean distance between each motion and its own text."""
    return float(np.mean(np.linalg.norm(motion - text, axis=1)))


def diversity(motion: np.ndarray, rng: np.random.Generator, pairs: int = 300) -> float:
    n = len(motion)
    i, j = rng.integers(0, n, pairs), rng.integers(0, n, pairs)
    keep = i != j
    if not np.any(keep):
        return 0.0
    return float(np.mean(np.linalg.norm(motion[i[keep]] - motion[j[keep]], axis=1)))


def mmodality(groups: list[np.ndarray], rng: np.random.Generator, pairs: int = 10) -> float:
    """Mean distance between pairs of samples generated for the same text (``groups``: one (k, d) array per text)."""
    out = []
    for g in groups:
        k = len(g)
        if k < 2:
            continue
        i = rng.integers(0, k, pairs)
        j = (i + rng.integers(1, k, pairs)) % k
        out.append(np.mean(np.linalg.norm(g[i] - g[j], axis=1)))
    return float(np.mean(out)) if out else float("nan")


def mean_ci(values) -> tuple[float, float]:
    """Mean and 95 % CI half-width (1.96·std/√n) over repeats."""
    v = np.asarray(values, np.float64)
    if len(v) < 2:
        return float(v.mean()), 0.0
    return float(v.mean()), float(1.96 * v.std(ddof=1) / np.sqrt(len(v)))


# ---- physical metrics -------------------------------------------------------------------------------------------
def physical(clip) -> dict:
    """Foot skating (mean horizontal paw speed while the paw is low: below its rest height + 0.01 body lengths,
    body lengths/s; height-only contacts so the measure is not bounded by a speed threshold), ground penetration (deepest,
    body lengths), jitter (mean joint acceleration magnitude, body lengths/s²), bone-length variance (max over bones
    of the variance of the bone length over frames, relative to body length²)."""
    pos = clip.joint_positions()
    bl = clip.body_length()
    contacts = foot_contacts(pos, clip.rest_joints, clip.fps, contact_velocity=1e9, contact_height=0.01)
    sk = skating(clip, contacts, pos)
    acc = np.diff(pos, n=2, axis=0) * clip.fps ** 2 / bl if len(pos) > 2 else np.zeros((1,) + pos.shape[1:])
    lengths = np.stack([np.linalg.norm(pos[:, j] - pos[:, p], axis=-1) for j, p in enumerate(PARENTS) if p >= 0], 1)
    return {"skating": float(sk.mean()) if sk.size else 0.0, "skating_n": int(sk.size),
            "penetration": penetration(clip, pos), "jitter": float(np.linalg.norm(acc, axis=-1).mean()),
            "bone_var": float(np.max(np.var(lengths / bl, axis=0)))}


def physical_summary(clips) -> dict:
    ps = [physical(c) for c in clips]
    n = sum(p["skating_n"] for p in ps)
    sk = sum(p["skating"] * p["skating_n"] for p in ps) / max(n, 1)
    return {"skating": float(sk), "penetration": float(np.mean([p["penetration"] for p in ps])),
            "jitter": float(np.mean([p["jitter"] for p in ps])), "bone_var": float(np.max([p["bone_var"] for p in ps]))}
