"""Which gait a prompt names, read with the speed the motion goes at, and the footfall pattern to put its legs in
(numpy).

Why: the network hears the gait a caption names — its speeds follow the words — but lands the legs in the wrong
order (:mod:`kirin_core.motion.footfall`). The gait is read the way the other sampling priors read the text
(:mod:`kirin_core.motion.text_prior`): a softmax regression from a caption's mean token feature to the gait of its
clip, fitted on our training captions (never on the held-out prompts). Speed then weighs in, because real quadrupeds
choose their gait by speed (Alexander & Jayes 1983: the same gait at the same Froude number across species): "runs"
is a trot at a trot's speed and a gallop at a gallop's. Each gait's Froude numbers in the training data give a
log-normal likelihood, and the gait is the most probable one given both — used only where the text names a gait
at all and the answer is sure (:data:`MIN_SURE`).

Patterns are the training data's (:data:`kirin_core.data.synth.gaits.GAITS`, Hildebrand's gait diagrams): a
"gallop" is transverse or rotary, whichever the legs are nearer to.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..body.model import template_rest_joints
from ..errors import KirinError
from ..fileio import read_kirin_json, save_text
from .footfall import gait_spans, pattern_distance, planted_paws, rephase
from .generated import rest_from_features
from .text_prior import fit_softmax, softmax

GAIT_CLASSES: tuple[str, ...] = ("none", "walk", "trot", "pace", "canter", "gallop", "bound", "pronk")
# The training data's gait names → the prior's classes (the two gallops are one gait to a caption: "gallops").
DATA_GAIT_CLASS = {"walk": "walk", "trot": "trot", "pace": "pace", "canter": "canter", "transverse_gallop": "gallop",
                   "rotary_gallop": "gallop", "bound": "bound", "pronk": "pronk"}
MIN_NAMED = 0.5          # p(the text names some gait) at or above which the gait is read at all
MIN_SURE = 0.6           # posterior of the chosen gait (text × speed) at or above which it is imposed
MIN_LOG_SPREAD = 0.35    # floor of a gait's log-Froude spread (the synthesiser draws narrow speed bands)
MIXED_SHARE = 0.3        # a clip whose second gait has this share of its gait time names no single gait
FORMAT, VERSION = "kirin-gait-prior", 1
DEFAULT_PATH = Path(__file__).resolve().parents[2] / "models" / "kirin_gait_prior.json"


def clip_gait_class(segments: list[dict]) -> str:
    """The gait class a training clip's captions name, from its index entry's segments: the gait it spends the most
    time in — "none" where it has no gait, or where a second gait takes :data:`MIXED_SHARE` of the gait time (its
    captions name both, and one pattern would be wrong for part of it)."""
    time: dict[str, float] = {}
    for s in segments:
        if s.get("kind") == "gait" and s.get("name") in DATA_GAIT_CLASS:
            c = DATA_GAIT_CLASS[s["name"]]
            time[c] = time.get(c, 0.0) + max(float(s.get("end", 0.0)) - float(s.get("start", 0.0)), 0.0)
    if not time or sum(time.values()) <= 0:
        return "none"
    ranked = sorted(time.values(), reverse=True)
    if len(ranked) > 1 and ranked[1] >= MIXED_SHARE * sum(ranked):
        return "none"
    return max(time, key=time.get)


def data_patterns(gait: str) -> list[np.ndarray]:
    """The footfall patterns ((4,) touch-down phases of LF, RF, LH, RH after the left hind) a class stands for."""
    from ..data.synth.gaits import GAITS
    return [np.array(GAITS[name].offsets, np.float64) for name, c in DATA_GAIT_CLASS.items() if c == gait]


@dataclass
class GaitPrior:
    """p(gait class | text) (softmax regression on pooled caption features) and each gait's log-Froude mean and
    spread in the training data."""
    weight: np.ndarray        # (text_dim, classes)
    bias: np.ndarray          # (classes,)
    log_froude: np.ndarray    # (classes, 2): mean and spread of log Froude number (NaN for "none")
    encoder_tag: str = ""
    meta: dict = field(default_factory=dict)      # where it was fitted (dataset, commit, counts)

    @classmethod
    def fit(cls, pooled: np.ndarray, labels: list[str], froude: np.ndarray, encoder_tag: str = "",
            l2: float = 1e-5, iters: int = 3000) -> "GaitPrior":
        """Fit on (N, text_dim) pooled caption features, their clips' gait classes and (N,) their clips' Froude
        numbers (NaN where the clip has no steady gait)."""
        bad = sorted(set(labels) - set(GAIT_CLASSES))
        if bad:
            raise KirinError(f"Unknown gait classes for the gait prior: {', '.join(bad)}.")
        y = np.array([GAIT_CLASSES.index(g) for g in labels])
        w, b = fit_softmax(pooled, y, len(GAIT_CLASSES), l2=l2, iters=iters)
        fr = np.asarray(froude, np.float64)
        lf = np.full((len(GAIT_CLASSES), 2), np.nan)
        for c in range(1, len(GAIT_CLASSES)):
            v = fr[(y == c) & np.isfinite(fr) & (fr > 0)]
            if len(v) >= 3:
                lv = np.log(v)
                lf[c] = (lv.mean(), max(lv.std(), MIN_LOG_SPREAD))
        return cls(weight=w, bias=b, log_froude=lf, encoder_tag=encoder_tag)

    def text_probabilities(self, pooled: np.ndarray) -> np.ndarray:
        """(classes,) p(gait class | text) for one prompt's pooled text feature."""
        return softmax(np.asarray(pooled, np.float64) @ self.weight + self.bias)

    def names_a_gait(self, pooled: np.ndarray | None) -> bool:
        """Whether the text names some gait at all (p ≥ :data:`MIN_NAMED`): without, no draw is looked at."""
        return pooled is not None and 1.0 - float(self.text_probabilities(pooled)[0]) >= MIN_NAMED

    def choose(self, pooled: np.ndarray | None, froude: float) -> tuple[str | None, float]:
        """The gait a prompt names at a motion's Froude number and its posterior — (None, p) where the text names
        no gait, no gait is sure enough, or there is no text."""
        if not self.names_a_gait(pooled):
            return None, 0.0 if pooled is None else float(1.0 - self.text_probabilities(pooled)[0])
        p = self.text_probabilities(pooled)
        mu, sd = self.log_froude[:, 0], self.log_froude[:, 1]
        known = np.isfinite(mu) & np.isfinite(sd)
        known[0] = False
        if not known.any():
            return None, 0.0
        lik = np.zeros_like(p)
        if froude > 0 and np.isfinite(froude):
            z = (np.log(froude) - mu[known]) / sd[known]
            lik[known] = np.exp(-0.5 * z * z) / sd[known]
        else:
            lik[known] = 1.0
        post = p * lik
        if post.sum() <= 0:
            return None, 0.0
        post = post / post.sum()
        c = int(np.argmax(post))
        return (GAIT_CLASSES[c], float(post[c])) if post[c] >= MIN_SURE else (None, float(post[c]))

    def to_dict(self) -> dict:
        return {"format": FORMAT, "version": VERSION, "classes": list(GAIT_CLASSES), "encoder_tag": self.encoder_tag,
                "meta": dict(self.meta),
                "weight": np.asarray(self.weight).tolist(), "bias": np.asarray(self.bias).tolist(),
                "log_froude": [[None if not np.isfinite(x) else float(x) for x in row] for row in self.log_froude]}

    @classmethod
    def from_dict(cls, d: dict) -> "GaitPrior":
        try:
            w, b = np.asarray(d["weight"], np.float64), np.asarray(d["bias"], np.float64)
            lf = np.array([[np.nan if x is None else float(x) for x in row] for row in d["log_froude"]])
            classes = tuple(d["classes"])
        except (KeyError, TypeError, ValueError):
            raise KirinError("The gait prior's settings are incomplete.") from None
        n = len(GAIT_CLASSES)
        if classes != GAIT_CLASSES or w.ndim != 2 or w.shape[1] != n or b.shape != (n,) or lf.shape != (n, 2):
            raise KirinError("The gait prior's settings do not match this Kirin's gait classes.")
        return cls(weight=w, bias=b, log_froude=lf, encoder_tag=str(d.get("encoder_tag", "")),
                   meta=dict(d.get("meta") or {}))

    def save(self, path: str | os.PathLike, overwrite: bool = False) -> Path:
        return save_text(path, json.dumps(self.to_dict()), overwrite=overwrite)

    @classmethod
    def load(cls, path: str | os.PathLike | None = None) -> "GaitPrior":
        return cls.from_dict(read_kirin_json(path or DEFAULT_PATH, "gait prior", FORMAT, VERSION))


def phase_draw(features: np.ndarray, pooled: np.ndarray | None, prior: GaitPrior, fps: float,
               held: np.ndarray | None = None, planted: np.ndarray | None = None) -> tuple[np.ndarray, list[str]]:
    """One (T, D) draw with each steady gait span's legs put in the footfall pattern of the gait its prompt names
    at the span's speed (:meth:`GaitPrior.choose`; :func:`kirin_core.motion.footfall.rephase`), and the gait
    imposed on each span that was changed. A span whose prompt names no sure gait, or whose legs are already in
    that gait, is left as drawn. ``planted``: the draw's plants ((T, 4) bool; default
    :func:`kirin_core.motion.footfall.planted_paws`)."""
    f = np.asarray(features, np.float64)
    if pooled is None:
        return f, []
    planted = planted_paws(f) if planted is None else planted
    spans = [s for s in gait_spans(f, fps, planted) if s.steady]
    done = []
    for s in spans:
        gait, _ = prior.choose(pooled, s.froude)
        if gait is None:
            continue
        patterns = data_patterns(gait)
        if not patterns:
            continue
        best = min(patterns, key=lambda p: pattern_distance(s.phases, p))
        keep = np.ones(len(f))                      # only this span's frames take its pattern
        keep[s.start:s.end] = 0.0
        hold = keep if held is None else np.maximum(keep, np.asarray(held, np.float64))
        g, changed = rephase(f, best, fps, held=hold, planted=planted)
        if changed:
            f, done = g, done + [gait]
    return f, done


def phase_draws(features: np.ndarray, pooled: np.ndarray | None, prior: GaitPrior | None, fps: float,
                held: np.ndarray | None = None) -> np.ndarray:
    """(R, T, D) draws, each through :func:`phase_draw` (unchanged without a prior or a prompt)."""
    f = np.asarray(features, np.float64)
    if prior is None or pooled is None or not prior.names_a_gait(pooled):
        return f
    template = template_rest_joints(None)
    return np.stack([phase_draw(g, pooled, prior, fps, held, planted_paws(g, rest_from_features(g, template)))[0]
                     for g in f])


def load_gait_prior(path: str | os.PathLike | None = None) -> GaitPrior | None:
    """The gait prior at ``path``; with no path the shipped one, or None where none is shipped."""
    if path is None and not DEFAULT_PATH.is_file():
        return None
    return GaitPrior.load(path)


__all__ = ["DATA_GAIT_CLASS", "DEFAULT_PATH", "GAIT_CLASSES", "GaitPrior", "MIN_LOG_SPREAD", "MIN_NAMED", "MIN_SURE",
           "MIXED_SHARE", "clip_gait_class", "data_patterns", "load_gait_prior", "phase_draw", "phase_draws"]
