"""Best of N: each variation is drawn N times and the candidate whose motion matches the prompt's words best is kept.

The denoiser follows its prompt on some seeds and not on others: on the held-out prompt set (speed pairs aside) a
first draw does what was asked 60 % of the time, yet for 79 % of the prompts one of 4 draws does. A small text–motion
scorer — the contrastive network of :mod:`kirin_core.eval.evaluator` (a 1-D conv motion encoder and an MLP over the
prompt's mean MiniLM token feature, symmetric InfoNCE on the training captions), trained with its own seed and
shipped as ``models/kirin_scorer.onnx`` + ``.json`` — ranks the N candidates by the cosine of their embeddings and
the best is kept (the reranking of DALL·E's CLIP, here on motion), passing over draws that jerk far beyond our
data (:func:`peak_jerk`) and, where a draw meets motion it did not make (a sequence's join, an eased hold:
:func:`seam_frames`), over draws that jerk there beyond the data's own 99th percentile. Measured in MODEL_CARD
("Prompt scorer").

Run time is numpy + onnxruntime; the graph takes motions padded to :data:`SCORER_FRAMES` frames (B, 200, 425,
normalised with the scorer's own statistics, kept in its json), their frame mask and the pooled prompt feature, and
gives one cosine per motion. A motion longer than 200 frames is scored on its first 200 (10 s at 20 fps, the
longest window).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..encoders.common import make_session
from ..errors import KirinError
from ..fileio import read_kirin_json
from ..motion.desnap import held_frames
from ..motion.features import FEATURE_DIM, LAYOUT, FeatureStats
from ..motion.jerk import draw_accel
from ..request import check_candidates
from .sampler import Conditions, pooled_text

SCORER_FORMAT = "kirin-scorer"
SCORER_VERSION = 1
SCORER_INPUTS = ["motion", "frame_mask", "text_pooled"]
SCORER_OUTPUT = "similarity"
SCORER_FRAMES = 200
# Candidates per variation when a scorer is shipped and the prompt has words: on the held-out set best-of-4 took
# most of best-of-8's gain at half its sampling time (MODEL_CARD "Prompt scorer").
DEFAULT_CANDIDATES = 4
# At most this many rows sampled at once (variations × candidates): 16 variations already took 16 rows.
MAX_ROWS = 16


def default_scorer_path() -> Path:
    return Path(__file__).resolve().parents[2] / "models" / "kirin_scorer.onnx"


class PromptScorer:
    """The shipped text–motion scorer: an onnxruntime session and its json (format, feature layout, statistics)."""

    def __init__(self, path: str | os.PathLike | None = None, threads: int | None = None):
        path = Path(path) if path else default_scorer_path()
        onnx_path, json_path = path.with_suffix(".onnx"), path.with_suffix(".json")
        if not onnx_path.is_file():
            raise KirinError(f"The prompt scorer {onnx_path} is missing; make one with `kirin export scorer`.")
        meta = self.meta = read_kirin_json(json_path, "prompt scorer", SCORER_FORMAT, SCORER_VERSION,
                                           missing=f"The scorer config {json_path} is missing next to "
                                                   f"{onnx_path.name}.")
        if meta.get("feature_dim") != FEATURE_DIM or meta.get("layout") != [f"{n}:{k}" for n, k in LAYOUT]:
            raise KirinError(f"{json_path} belongs to another motion feature layout than this Kirin's "
                             f"{FEATURE_DIM} dimensions.")
        try:
            self.stats = FeatureStats(mean=meta["stats"]["mean"], std=meta["stats"]["std"])
        except (KeyError, TypeError, ValueError):
            raise KirinError(f"{json_path} lacks valid feature statistics.") from None
        self.session = make_session(onnx_path, threads)          # (the encoders' session: no spinning pool)
        if [i.name for i in self.session.get_inputs()] != SCORER_INPUTS or \
                [o.name for o in self.session.get_outputs()] != [SCORER_OUTPUT]:
            raise KirinError(f"The prompt scorer {onnx_path} has other inputs or outputs than this Kirin expects.")
        self.path = onnx_path

    def score(self, features: np.ndarray, text_pooled: np.ndarray) -> np.ndarray:
        """(K,) cosine between each of (K, T, D) denormalised motions and a prompt's pooled (384,) token feature."""
        f = np.asarray(features, np.float64)
        if f.ndim != 3 or f.shape[-1] != FEATURE_DIM:
            raise KirinError(f"The scorer takes (K, T, {FEATURE_DIM}) features; got shape {f.shape}.")
        t = min(f.shape[1], SCORER_FRAMES)
        x = np.zeros((len(f), SCORER_FRAMES, FEATURE_DIM), np.float32)
        x[:, :t] = self.stats.normalise(f[:, :t])
        mask = np.zeros((len(f), SCORER_FRAMES), np.float32)
        mask[:, :t] = 1.0
        text = np.asarray(text_pooled, np.float32).reshape(1, -1)
        return np.asarray(self.session.run([SCORER_OUTPUT], {"motion": x, "frame_mask": mask,
                                                              "text_pooled": text})[0], np.float64).reshape(-1)


def load_scorer(path: str | os.PathLike | None = None, threads: int | None = None) -> PromptScorer | None:
    """The scorer at ``path``; with no path the shipped one, or None where none is shipped (then every variation is
    its first candidate)."""
    if path is None and not default_scorer_path().is_file():
        return None
    return PromptScorer(path, threads)


def candidate_count(requested: int | None, variations: int, scorer: PromptScorer | None, cond: Conditions,
                    say=None) -> int:
    """How many candidates each variation gets: the request's number (None: :data:`DEFAULT_CANDIDATES` where a
    scorer and words are there to rank by, else 1), at most :data:`MAX_ROWS` rows in all. Asking for more than one
    without a scorer for this denoiser's text features (none shipped, or a model on other encoders), without words,
    or for too many rows is said and reduced: the takes are still good first draws, so nothing is refused."""
    words = pooled_text(cond) is not None
    if requested is None:
        n = DEFAULT_CANDIDATES if scorer is not None and words else 1
    else:
        n = check_candidates(requested)
        if n > 1 and scorer is None:
            if say is not None:
                say("kirin: no prompt scorer for this model (models/kirin_scorer.onnx, made for the shipped "
                    "encoders); each variation is its first candidate.")
            n = 1
        if n > 1 and not words:
            if say is not None:
                say("kirin: no prompt to rank candidates by; each variation is its first candidate.")
            n = 1
    fit = max(1, MAX_ROWS // max(int(variations), 1))
    if n > fit:
        if requested is not None and say is not None:
            say(f"kirin: {variations} variations × {n} candidates is more than {MAX_ROWS} samples at once; "
                f"{fit} candidate{'s' if fit > 1 else ''} each.")
        n = fit
    return n


# A draw whose joints jerk harder than this × the data's 99th percentile (motion/jerk.py) is passed over while
# another does not: ranked by the words alone, "the dog stops and looks around" took a draw with a 2.1× snap (the
# synthesised look-around peaks at 0.03×; `kirin bench direct`'s joins 0.99 -> 1.85× with it).
JERK_LIMIT = 1.5


# Frames where a draw meets motion it did not make (a sequence's join, an in-between's end poses, a re-done range's
# edges: :func:`seam_frames`) are held under the data's own 99th percentile: at one join of `kirin bench direct` the
# draw kept by the words alone peaked at 1.01× there, inside the whole-draw guard. 5 % under it, because a seam is
# measured before the windows after it, which still change the skeleton the whole sequence is decoded on (seed 3 of
# the bench: 1.00× when its window was chosen, 1.003× in the sequence as written).
SEAM_LIMIT = 0.95
SEAM_REACH = 2            # frames either side of a seam whose acceleration it moves (a second difference)


def seam_frames(frames: int, known_mask: np.ndarray | None = None, tail: int = 0) -> np.ndarray:
    """(frames,) bool: the frames of a window near a seam — where ``known_mask`` (broadcastable to (K, frames, D)
    or (frames, D)) changes between frames or eases between held and free, and the last ``tail`` frames (the next
    window's hold) — each widened by :data:`SEAM_REACH`."""
    t = int(frames)
    seam = np.zeros(t, bool)
    if known_mask is not None:
        mt = held_frames(known_mask, t, columns=None)                 # (any variation's, any feature's hold)
        seam |= (mt > 0.0) & (mt < 1.0)
        step = np.flatnonzero(np.diff(mt) != 0.0)
        seam[step] = seam[np.minimum(step + 1, t - 1)] = True
    if int(tail) > 0:
        seam[t - int(tail):] = True
    at = np.flatnonzero(seam)
    out = np.zeros(t, bool)
    for d in range(-SEAM_REACH, SEAM_REACH + 1):
        out[np.clip(at + d, 0, t - 1)] = True
    return out if at.size else seam


def peak_jerk(features: np.ndarray) -> np.ndarray:
    """(R,) each (T, D) denormalised draw's peak frame acceleration over the data's 99th percentile, decoded on the
    skeleton it implies (:func:`kirin_core.motion.jerk.draw_accel`; inf where it does not decode to finite
    positions). (The generator reads the same figure from :func:`kirin_core.motion.desnap.ease_draws`.)"""
    out = []
    for f in np.asarray(features, np.float64):
        a = draw_accel(f)
        out.append(float(np.max(a)) if np.all(np.isfinite(a)) else np.inf)
    return np.array(out)


def seam_jerk(features: np.ndarray, seams: np.ndarray, before: np.ndarray | None = None) -> np.ndarray:
    """(R,) each (T, D) draw's peak frame acceleration over the data's 99th percentile on the ``seams`` frames
    ((T,) bool, :func:`seam_frames`; 0 where there are none), measured with the frames ``before`` ((R, B, D): what a
    sequence already holds ahead of the draw) in front of it and the whole decoded once, as the sequence will be (on
    the skeleton the whole implies)."""
    out = []
    for r, f in enumerate(np.asarray(features, np.float64)):
        lead = 0 if before is None else len(before[r])
        g = f if not lead else np.concatenate([np.asarray(before[r], np.float64), f], 0)
        a = draw_accel(g)
        mask = np.r_[np.zeros(lead, bool), np.asarray(seams, bool)][1:-1]     # draw_accel's value i is frame i + 1's
        pick = a[mask] if len(a) == len(mask) else a[:0]
        out.append(np.inf if not np.all(np.isfinite(a)) else float(np.max(pick)) if pick.size else 0.0)
    return np.array(out)


def choose(scores: np.ndarray, variations: int, candidates: int, jerk: np.ndarray | None = None,
           seam_jerk: np.ndarray | None = None) -> np.ndarray:
    """(K,) row index of each variation's best candidate among rows k·N … k·N + N − 1 of (K·N,) scores; with ``jerk``
    (:func:`peak_jerk`) among the candidates under :data:`JERK_LIMIT` (all jerk: the least jerky), and with
    ``seam_jerk`` (:func:`seam_jerk`) among those also under :data:`SEAM_LIMIT` at their seams (none: the one
    calmest there)."""
    s = np.asarray(scores, np.float64).reshape(int(variations), int(candidates))
    s = np.where(np.isfinite(s), s, -np.inf)
    if jerk is not None:
        j = np.asarray(jerk, np.float64).reshape(s.shape)
        ok = j <= JERK_LIMIT
        if seam_jerk is not None:
            sj = np.asarray(seam_jerk, np.float64).reshape(s.shape)
            calm = ok & (sj <= SEAM_LIMIT)
            rows = calm.any(axis=1)
            s = np.where(rows[:, None], np.where(calm, s, -np.inf),            # calm at the seams: by the words
                         np.where(ok, -sj, -np.inf))                          # else the calmest there
        else:
            s = np.where(ok, s, -np.inf)
        none = ~ok.any(axis=1)
        s[none] = -j[none]
    return np.arange(int(variations)) * int(candidates) + np.argmax(s, axis=1)


__all__ = ["DEFAULT_CANDIDATES", "JERK_LIMIT", "MAX_ROWS", "PromptScorer", "SCORER_FORMAT", "SCORER_FRAMES",
           "SCORER_INPUTS", "SCORER_OUTPUT", "SCORER_VERSION", "SEAM_LIMIT", "SEAM_REACH", "candidate_count", "choose",
           "default_scorer_path", "load_scorer", "peak_jerk", "seam_frames", "seam_jerk"]
