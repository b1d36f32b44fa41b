"""Training of the denoiser: ``kirin train --config CONFIG.json|toml`` (DESIGN.md §6). Torch (training only).

Config (json or toml; every key optional except ``dataset``; paths relative to the config file's folder):

``dataset`` (a ``kirin data build`` folder), ``out`` (checkpoint folder, default ``.cache/train/<config stem>``),
``model`` (:class:`~kirin_core.diffusion.denoiser.DenoiserConfig` fields), ``steps``, ``batch``, ``lr``,
``weight_decay``, ``warmup``, ``ema_decay``, ``seed``, ``max_frames`` (longest crop, 200 = 10 s), ``p_drop_text``,
``p_drop_image`` (per-modality condition dropout, independent), ``loss`` weights (``vel``, ``foot``),
``checkpoint_every``, ``log_every``, ``encoders`` ("onnx" shipped encoders, "hash" test stand-ins),
``image_folder`` (reference images per category for clips whose index lists none; default the repository's
``data/images``), ``schedule`` ("cosine"), ``train_steps`` (1000), ``feature_weights`` ({block: w}: the block's std
is divided by w, :meth:`~kirin_core.motion.features.FeatureStats.reweighted`), ``init_from`` (a checkpoint whose
weights start a fresh run, refitted to this run's statistics by :func:`warm_start`; a ``.pt`` checkpoint or an exported
``.onnx`` denoiser with its ``.json`` beside it, e.g. the shipped ``models/kirin_denoiser.onnx``, read back by
:mod:`kirin_core.diffusion.onnx_weights`), ``p_drop_phase`` (dropout of the
gait clock of a model with ``model.phase``, :mod:`kirin_core.motion.gait_phase`; the run fits the sampling-time
stride-frequency model on the training split and keeps it in the checkpoint as ``gait_clock``), ``oversample``
({segment name: factor, "gait>name": factor}: clips with that segment, or with it right after a gait segment, are
drawn that many times as often; :func:`clip_weights`), ``p_drop_flight`` (dropout of the flight clock of a model with
``model.flight``, :mod:`kirin_core.motion.events`; the run fits the sampling-time flight prior on the training captions
and keeps it in the checkpoint as ``flight_prior``), ``flight_lr_scale`` (the flight clock's MLP learns this many
times faster: it starts at zero in a warm-started model whose other weights are trained).

Caches (written once into ``<dataset>/cache/``, reused while the dataset is unchanged): the normalised features of
every training clip (float16) and the encoded text tokens of every caption and image features of every image, so a
training step never runs an encoder. Checkpoints: ``<out>/latest.pt`` (+ ``step_<n>.pt`` every ``checkpoint_every``),
holding model, EMA, optimiser, step, config and the dataset statistics; a run resumes from ``latest.pt``.
Batches and noise are a pure function of (seed, rank, step), so a resumed run continues the same sequence.
DDP: under ``torchrun`` (``WORLD_SIZE`` > 1) every process trains on its own batches and gradients are averaged
(``gloo`` on CPU, ``nccl`` on GPUs); rank 0 writes checkpoints and the progress bar.
"""
from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from ..errors import KirinError
from ..motion.clip import load_clip
from ..motion.events import FlightPrior, feature_apexes, flight_signal, prior_label
from ..motion.features import FEATURE_DIM, FOOT_INDICES, SLICES, FeatureStats, block_weights, encode, load_stats
from ..motion.gait_phase import StrideModel, clip_strides, phase_clock, phase_features
from ..motion.generated import FPS
from .conditions import IMAGE_DIM, MAX_TOKENS, TEXT_DIM, encoder_tag, get_encoders, stack_text
from .denoiser import Denoiser, DenoiserConfig
from .gaussian import make_schedule
from .onnx_model import BASE_INPUTS, FLIGHT_INPUTS, PHASE_INPUTS

CHECKPOINT_FORMAT = "kirin-denoiser-checkpoint"


def clip_weights(entries: list[dict], oversample: dict) -> np.ndarray | None:
    """(N,) sampling weight per clip: the largest factor of ``oversample`` that matches one of its segments (a
    segment name, or "gait>name": that segment right after a gait), 1 where none does; None without ``oversample``.
    Why: the composition "runs, then jumps" is 129 of 2852 training clips, and the shipped model does not jump after a
    run-up."""
    from ..data.synth.gaits import GAITS
    if not oversample:
        return None
    out = np.ones(len(entries))
    for i, e in enumerate(entries):
        names = [s.get("name", "") for s in e.get("segments", [])]
        keys = set(names) | {f"gait>{b}" for a, b in zip(names[:-1], names[1:]) if a in GAITS}
        out[i] = max([1.0] + [float(f) for k, f in oversample.items() if k in keys])
    return out


@dataclass
class TrainConfig:
    dataset: str
    out: str = ""
    model: dict = field(default_factory=dict)
    steps: int = 10000
    batch: int = 32
    lr: float = 2e-4
    weight_decay: float = 0.0
    warmup: int = 200
    ema_decay: float = 0.999
    seed: int = 0
    max_frames: int = 200
    p_drop_text: float = 0.2
    p_drop_image: float = 0.2
    loss: dict = field(default_factory=lambda: {"vel": 0.5, "foot": 0.5})
    checkpoint_every: int = 1000
    keep_checkpoints: int = 3
    log_every: int = 20
    encoders: str = "onnx"
    image_folder: str = ""
    schedule: str = "cosine"
    train_steps: int = 1000
    grad_clip: float = 1.0
    threads: int = 1        # torch CPU threads (OpenMP spin-waits badly on a shared 2-core machine)
    feature_weights: dict = field(default_factory=dict)   # {feature block: weight}, see FeatureStats.reweighted
    init_from: str = ""     # a .pt checkpoint or exported .onnx to start from (refitted to this run's statistics)
    p_drop_phase: float = 0.1   # gait-phase input dropout (models with model.phase)
    p_drop_flight: float = 0.1  # flight-clock input dropout (models with model.flight)
    flight_lr_scale: float = 1.0  # learning-rate factor of the flight clock's MLP
    oversample: dict = field(default_factory=dict)   # {segment name or "gait>name": factor}, see clip_weights

    @classmethod
    def load(cls, path: str | os.PathLike) -> "TrainConfig":
        from ..fileio import check_input_file
        path = check_input_file(path, "training config")
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise KirinError(f"The training config {path} cannot be read ({type(exc).__name__}).") from None
        try:
            if path.suffix.lower() == ".toml":
                import tomllib
                raw = tomllib.loads(text)
            else:
                raw = json.loads(text)
        except ValueError as exc:
            raise KirinError(f"The training config {path} is not valid {path.suffix.lstrip('.') or 'json'} ({exc}).") \
                from None
        return cls.from_dict(raw, base=path.parent, stem=path.stem)

    @classmethod
    def from_dict(cls, raw: dict, base: Path | None = None, stem: str = "run") -> "TrainConfig":
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(raw) - known)
        if unknown:
            raise KirinError(f"Unknown training config keys: {', '.join(unknown)}.")
        if "dataset" not in raw:
            raise KirinError("The training config needs a 'dataset' folder.")
        cfg = cls(**raw)
        base = base or Path(".")
        cfg.dataset = str((base / cfg.dataset).resolve()) if not Path(cfg.dataset).is_absolute() else cfg.dataset
        if not cfg.out:
            cfg.out = str(Path(".cache") / "train" / stem)
        if not Path(cfg.out).is_absolute():
            cfg.out = str((base / cfg.out).resolve())
        if cfg.init_from and not Path(cfg.init_from).is_absolute():
            cfg.init_from = str((base / cfg.init_from).resolve())
        block_weights(cfg.feature_weights)
        for key, factor in cfg.oversample.items():
            if not isinstance(factor, (int, float)) or not factor > 0:
                raise KirinError(f"The training config's oversample factor for {key!r} must be a positive number.")
        if not isinstance(cfg.flight_lr_scale, (int, float)) or not cfg.flight_lr_scale > 0:
            raise KirinError("The training config's 'flight_lr_scale' must be a positive number.")
        if cfg.image_folder and not Path(cfg.image_folder).is_absolute():
            cfg.image_folder = str((base / cfg.image_folder).resolve())
        DenoiserConfig.from_dict(cfg.model)
        for k in ("steps", "batch", "max_frames", "checkpoint_every"):
            if int(getattr(cfg, k)) < 1:
                raise KirinError(f"The training config's {k!r} must be at least 1.")
        return cfg

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


# ---- data -------------------------------------------------------------------------------------------------------
def _default_image_folder() -> Path:
    from ..data.images import default_folder
    return default_folder()


def _clip_images(entry: dict, root: Path, folder: Path) -> list[str]:
    imgs = [str((root / p) if not Path(p).is_absolute() else Path(p)) for p in entry.get("images", [])]
    imgs = [p for p in imgs if Path(p).is_file()]
    if imgs:
        return imgs
    d = folder / entry.get("category", "")
    return sorted(str(p) for p in d.glob("*.png")) if entry.get("category") and d.is_dir() else []


def _index_digest(root: Path) -> str:
    h = hashlib.sha1((root / "index.jsonl").read_bytes())
    h.update((root / "stats.npz").read_bytes())
    return h.hexdigest()[:16]


class TrainingData:
    """The training split in memory: normalised features (float16), caption token features, image features."""

    def __init__(self, root: str | os.PathLike, encoders: str = "onnx", image_folder: str | os.PathLike = "",
                 split: str = "train", progress: bool = True, feature_weights: dict | None = None):
        from ..data.dataset import read_index
        self.root = root = Path(root)
        if not root.is_dir():
            raise KirinError(f"The dataset folder {root} does not exist; build it with `kirin data build`.")
        entries = [e for e in read_index(root) if e.get("split") == split]
        if not entries:
            raise KirinError(f"The dataset {root} has no {split!r} clips.")
        if not (root / "stats.npz").is_file():
            raise KirinError(f"The dataset {root} has no stats.npz.")
        self.stats = load_stats(root / "stats.npz")
        self.entries = entries
        folder = Path(image_folder) if image_folder else _default_image_folder()
        cache = root / "cache"
        cache.mkdir(exist_ok=True)
        digest = _index_digest(root)
        self.encoders = encoders
        self.encoder_tag = tag = encoder_tag(encoders)
        self._load_motion(cache / f"motion_{split}_{digest}.npz", progress)
        self._clock = None
        self._flight = self._apexes = None
        self._load_text(cache / f"text_{tag}_{split}_{digest}.npz", encoders, progress)
        self._load_images(cache / f"image_{tag}_{split}_{digest}.npz", encoders, folder)
        # the caches hold the dataset's own normalisation (``data_stats``, which alone decodes them); feature weights
        # rescale each batch on the fly, and ``stats`` (what the model is trained and exported with) carries them
        self.weights = block_weights(feature_weights).astype(np.float32)
        self.data_stats = self.stats
        self.stats = self.stats.reweighted(feature_weights)

    def _load_motion(self, path: Path, progress: bool) -> None:
        if path.is_file():
            d = np.load(path)
            self.features, self.offsets = d["features"], d["offsets"]
            return
        feats = []
        it = self.entries
        if progress:
            from tqdm import tqdm
            it = tqdm(it, desc="encoding motion", unit="clip", dynamic_ncols=True)
        for e in it:
            feats.append(self.stats.normalise(encode(load_clip(self.root / e["file"]))).astype(np.float16))
        self.offsets = np.concatenate([[0], np.cumsum([f.shape[0] for f in feats])]).astype(np.int64)
        self.features = np.concatenate(feats, axis=0)
        _save(path, features=self.features, offsets=self.offsets)

    def _load_text(self, path: Path, encoders: str, progress: bool) -> None:
        caps = [list(e.get("captions", [])) for e in self.entries]
        if path.is_file():
            d = np.load(path)
            self.tokens, self.tok_offsets, self.cap_offsets = d["tokens"], d["tok_offsets"], d["cap_offsets"]
            return
        enc, _ = get_encoders(encoders)
        flat = [c for cs in caps for c in cs]
        toks: list[np.ndarray] = []
        step = 64
        rng = range(0, len(flat), step)
        if progress:
            from tqdm import tqdm
            rng = tqdm(rng, desc="encoding captions", unit="batch", dynamic_ncols=True)
        for i in rng:
            toks.extend(t[:MAX_TOKENS].astype(np.float16) for t in enc.encode_tokens(flat[i:i + step]))
        self.tok_offsets = np.concatenate([[0], np.cumsum([t.shape[0] for t in toks])]).astype(np.int64)
        self.tokens = np.concatenate(toks, axis=0) if toks else np.zeros((0, TEXT_DIM), np.float16)
        self.cap_offsets = np.concatenate([[0], np.cumsum([len(c) for c in caps])]).astype(np.int64)
        _save(path, tokens=self.tokens, tok_offsets=self.tok_offsets, cap_offsets=self.cap_offsets)

    def _load_images(self, path: Path, encoders: str, folder: Path) -> None:
        lists = [_clip_images(e, self.root, folder) for e in self.entries]
        uniq = sorted({p for ps in lists for p in ps})
        if path.is_file():
            d = np.load(path, allow_pickle=False)
            names = [str(x) for x in d["names"]]
            if names == uniq:
                self.img_feats = d["features"]
                self._img_lists(lists, uniq)
                return
        feats = np.zeros((0, IMAGE_DIM), np.float32)
        if uniq:
            _, enc = get_encoders(encoders)
            feats = np.concatenate([enc.encode(uniq[i:i + 16]) for i in range(0, len(uniq), 16)], axis=0)
        self.img_feats = feats.astype(np.float32)
        _save(path, features=self.img_feats, names=np.array(uniq, dtype=str))
        self._img_lists(lists, uniq)

    def _img_lists(self, lists, uniq) -> None:
        where = {p: i for i, p in enumerate(uniq)}
        self.img_lists = [np.array([where[p] for p in ps], dtype=np.int64) for ps in lists]

    def __len__(self) -> int:
        return len(self.entries)

    @property
    def clock(self) -> np.ndarray:
        """(frames,) the gait clock of every training frame (cycles; NaN off-gait), from the LFoot contacts."""
        if self._clock is None:
            c = SLICES["foot_contacts"].start
            contact = self.features[:, c].astype(np.float32) * self.data_stats.std[c] + self.data_stats.mean[c] > 0.5
            self._clock = np.concatenate([phase_clock(contact[a:b], FPS)
                                          for a, b in zip(self.offsets[:-1], self.offsets[1:])])
        return self._clock

    @property
    def flight(self) -> np.ndarray:
        """(frames,) the flight clock of every training frame (:func:`kirin_core.motion.events.flight_signal` of
        each clip's jump apexes)."""
        if self._flight is None:
            self._flight = np.concatenate([flight_signal(ap, b - a) for ap, (a, b) in
                                           zip(self.flight_apexes(), zip(self.offsets[:-1], self.offsets[1:]))])
        return self._flight

    def flight_apexes(self) -> list[np.ndarray]:
        """Each clip's jump apex frames, read from its features (root height, root-relative paw heights)."""
        if self._apexes is None:
            self._apexes = [feature_apexes(self.decoded(a, b)) for a, b in zip(self.offsets[:-1], self.offsets[1:])]
        return self._apexes

    def flight_prior(self) -> FlightPrior:
        """The sampling-time prior of the flight clock, fitted on this split's captions (each caption's mean token
        feature → its clip's class: no jump, or the time bin of the first apex)."""
        pooled, labels = [], []
        for i, ap in enumerate(self.flight_apexes()):
            label = prior_label(ap, int(self.offsets[i + 1] - self.offsets[i]))
            for ci in range(int(self.cap_offsets[i]), int(self.cap_offsets[i + 1])):
                tok = self.tokens[self.tok_offsets[ci]:self.tok_offsets[ci + 1]].astype(np.float64)
                if len(tok):
                    pooled.append(tok.mean(0))
                    labels.append(label)
        if not labels:
            raise KirinError("The flight prior needs captioned training clips.")
        return FlightPrior.fit(np.stack(pooled), np.array(labels))

    def decoded(self, a: int, b: int) -> np.ndarray:
        """Frames ``a:b`` of the cache in physical units. With the dataset's own statistics, which the cache holds: the
        reweighted ``stats`` decoded it once, squeezing the speeds towards their mean under a root-velocity weight 3
        (the stride model of such a run had no clock below √Froude 0.32: its walks stood or shuffled)."""
        return self.data_stats.denormalise(self.features[a:b].astype(np.float64))

    def stride_model(self) -> StrideModel:
        """The sampling-time stride-frequency model fitted on this split's strides."""
        vy = SLICES["root_velocity"].start + 1
        strides = [clip_strides(self.decoded(a, b), FPS, SLICES["foot_contacts"].start, vy, SLICES["joint_positions"])
                   for a, b in zip(self.offsets[:-1], self.offsets[1:])]
        return StrideModel.fit(np.concatenate(strides, axis=0))

    def lengths(self) -> np.ndarray:
        return np.diff(self.offsets)

    def batch(self, rng: np.random.Generator, size: int, max_frames: int, p_text: float, p_img: float,
              p_phase: float | None = None, p_flight: float | None = None) -> dict:
        """A length-bucketed random batch as float32 arrays (x0, frame_mask, z_text, text_mask, z_img, img_flag;
        when ``p_phase`` is given also the gait clock: phase (B, T, 2) and phase_flag (B, T), 1 on the crop's
        frames in a gait unless the crop's clock is dropped, probability ``p_phase``; when ``p_flight`` is given
        the flight clock: flight (B, T) and flight_flag (B, T), 1 on the crop's frames unless dropped)."""
        lens = self.lengths()
        order = getattr(self, "_order", None)
        if order is None:
            order = self._order = np.argsort(lens, kind="stable")
        n = len(order)
        width = min(n, max(size * 4, size))
        start = int(rng.integers(0, n - width + 1))
        weights = getattr(self, "clip_weights", None)
        if weights is None:
            pick = order[start + rng.choice(width, size=size, replace=width < size)]
        else:                       # within the length bucket, clips drawn in proportion to their weights
            w = weights[order[start:start + width]]
            pick = order[start + rng.choice(width, size=size, replace=True, p=w / w.sum())]
        crops, starts = [], []
        for i in pick:
            a, b = int(self.offsets[i]), int(self.offsets[i + 1])
            t_len = b - a
            k = min(t_len, max_frames)
            s = int(rng.integers(0, t_len - k + 1))
            crops.append(self.features[a + s:a + s + k])
            starts.append(a + s)
        t_max = max(c.shape[0] for c in crops)
        x0 = np.zeros((size, t_max, FEATURE_DIM), np.float32)
        fm = np.zeros((size, t_max), np.float32)
        for j, c in enumerate(crops):
            x0[j, :c.shape[0]] = c * self.weights
            fm[j, :c.shape[0]] = 1
        toks = []
        for i in pick:
            c0, c1 = self.cap_offsets[i], self.cap_offsets[i + 1]
            if c1 <= c0:
                toks.append(np.zeros((0, TEXT_DIM), np.float32))
                continue
            ci = int(c0 + rng.integers(0, c1 - c0))
            toks.append(self.tokens[self.tok_offsets[ci]:self.tok_offsets[ci + 1]].astype(np.float32))
        z_text, text_mask = stack_text(toks, MAX_TOKENS)
        drop_t = rng.random(size) < p_text
        text_mask[drop_t] = 0.0
        z_text[drop_t] = 0.0
        z_img = np.zeros((size, IMAGE_DIM), np.float32)
        flag = np.zeros(size, np.float32)
        drop_i = rng.random(size) < p_img
        for j, i in enumerate(pick):
            lst = self.img_lists[i]
            if len(lst) and not drop_i[j]:
                z_img[j] = self.img_feats[lst[int(rng.integers(0, len(lst)))]]
                flag[j] = 1.0
        out = {"x0": x0, "frame_mask": fm, "z_text": z_text, "text_mask": text_mask, "z_img": z_img, "img_flag": flag}
        if p_phase is not None:
            keep = rng.random(size) >= p_phase  # drawn after the others: those are the draws of a model without it
            clock = np.full((size, t_max), np.nan)
            for j, (a, c) in enumerate(zip(starts, crops)):
                clock[j, :len(c)] = self.clock[a:a + len(c)]
            flag = (~np.isnan(clock) & keep[:, None]).astype(np.float32)
            out.update(phase=phase_features(clock).astype(np.float32), phase_flag=flag)
        if p_flight is not None:
            keep = rng.random(size) >= p_flight
            sig = np.zeros((size, t_max), np.float32)
            for j, (a, c) in enumerate(zip(starts, crops)):
                sig[j, :len(c)] = self.flight[a:a + len(c)]
            flag = fm * keep[:, None].astype(np.float32)
            out.update(flight=sig * flag, flight_flag=flag)
        return out


def _save(path: Path, **arrays) -> None:
    tmp = path.with_name(path.stem + f".tmp{os.getpid()}.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


# ---- losses -----------------------------------------------------------------------------------------------------
def _foot_vel_index() -> torch.Tensor:
    base = SLICES["joint_velocities"].start
    return torch.tensor([base + 3 * int(j) + k for j in FOOT_INDICES for k in range(3)])


def diffusion_loss(pred: torch.Tensor, x0: torch.Tensor, frame_mask: torch.Tensor, weights: dict,
                   std: torch.Tensor, mean: torch.Tensor) -> tuple[torch.Tensor, dict]:
    """Masked x0 MSE + optional velocity (time-difference) and foot-contact (planted feet do not move) terms."""
    m = frame_mask[..., None]
    denom = m.sum().clamp(min=1.0) * pred.shape[-1]
    mse = ((pred - x0) ** 2 * m).sum() / denom
    parts = {"mse": mse}
    total = mse
    if weights.get("vel", 0) > 0 and pred.shape[1] > 1:
        mv = m[:, 1:] * m[:, :-1]
        dv = (pred[:, 1:] - pred[:, :-1]) - (x0[:, 1:] - x0[:, :-1])
        vel = (dv ** 2 * mv).sum() / (mv.sum().clamp(min=1.0) * pred.shape[-1])
        parts["vel"] = vel
        total = total + weights["vel"] * vel
    if weights.get("foot", 0) > 0:
        # In normalised units and per element, like the MSE: the squared distance of the predicted foot velocity from
        # zero velocity where the ground truth's foot is planted. (An earlier version summed raw (m/s)² over the three
        # axes: ~400× the per-element weight of the MSE; at high noise, where the phase of the gait is unknown, it
        # taught the model to keep every foot still — legs froze and the body glided.)
        idx = _foot_vel_index().to(pred.device)
        cs = SLICES["foot_contacts"]
        contact = (x0[..., cs] * std[cs] + mean[cs] > 0.5).to(pred.dtype) * frame_mask[..., None]   # (B,T,4)
        still = (-mean[idx] / std[idx]).view(4, 3)                     # zero velocity, normalised
        fv = pred[..., idx].view(*pred.shape[:2], 4, 3)
        foot = (((fv - still) ** 2).mean(-1) * contact).sum() / contact.sum().clamp(min=1.0)
        parts["foot"] = foot
        total = total + weights["foot"] * foot
    return total, parts


# ---- warm start -------------------------------------------------------------------------------------------------
def warm_start(model: Denoiser, path: str | os.PathLike, stats: FeatureStats, mcfg: DenoiserConfig) -> None:
    """Load a checkpoint's EMA weights into ``model``, refitting the input and output layers to ``stats``.

    With x_old = a ⊙ x_new + c (a = std_new / std_old, c = (mean_new − mean_old) / std_old) the network computes the
    same function of the motion: input W·x_old + b = (W·diag(a))·x_new + (b + W·c), output x̂_new = (x̂_old − c) / a.
    (The diffusion noise is added in the new units, so the warm-started model is a start, not the same model.)
    ``path`` may be an exported ``.onnx`` (with its ``.json``): :func:`~.onnx_weights.onnx_checkpoint` gives the same
    dict a ``.pt`` does."""
    if Path(path).suffix.lower() == ".onnx":
        from .onnx_weights import onnx_checkpoint
        state = onnx_checkpoint(path)
    else:
        state = load_checkpoint(path)
    latents = {"phase": False, "flight": False}
    if {**state["model_config"], **latents} != {**mcfg.to_dict(), **latents}:
        raise KirinError(f"{path} belongs to a model of another size than this run's.")
    sd = {k: v.clone() for k, v in state["ema"].items()}
    for name in latents:
        if getattr(mcfg, name) and not state["model_config"].get(name, False):
            # a model without this clock input: its new MLP keeps its initialisation (last layer zero)
            sd.update({k: v.clone() for k, v in model.state_dict().items() if k.startswith(f"{name}_mlp.")})
        elif not getattr(mcfg, name):       # this run's model has no such input: the old one's MLP is left out
            sd = {k: v for k, v in sd.items() if not k.startswith(f"{name}_mlp.")}
    old_std = torch.as_tensor(np.asarray(state["stats_std"]), dtype=torch.float32)
    old_mean = torch.as_tensor(np.asarray(state["stats_mean"]), dtype=torch.float32)
    a = torch.as_tensor(stats.std, dtype=torch.float32) / old_std
    c = (torch.as_tensor(stats.mean, dtype=torch.float32) - old_mean) / old_std
    w_in, b_in = sd["input_proj.weight"], sd["input_proj.bias"]
    sd["input_proj.bias"] = b_in + w_in @ c
    sd["input_proj.weight"] = w_in * a[None, :]
    sd["out.weight"] = sd["out.weight"] / a[:, None]
    sd["out.bias"] = (sd["out.bias"] - c) / a
    model.load_state_dict(sd)


# ---- checkpoints ------------------------------------------------------------------------------------------------
def save_checkpoint(path: Path, state: dict) -> None:
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    torch.save(state, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: str | os.PathLike) -> dict:
    from ..fileio import load_torch_data
    path = Path(path)
    state = load_torch_data(path, "checkpoint")                  # data only: a crafted file cannot run code
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise KirinError(f"{path} is not a Kirin denoiser checkpoint.")
    return state


def load_checkpoint_model(path: str | os.PathLike, ema: bool = True) -> tuple[Denoiser, FeatureStats, dict]:
    """The (EMA) model of a checkpoint in eval mode, its dataset statistics and provenance."""
    state = load_checkpoint(path)
    model = Denoiser(DenoiserConfig.from_dict(state["model_config"]))
    model.load_state_dict(state["ema" if ema and state.get("ema") else "model"])
    model.eval()
    stats = FeatureStats(mean=np.asarray(state["stats_mean"]), std=np.asarray(state["stats_std"]),
                         count=int(state.get("stats_count", 0)))
    cfg = state.get("train_config", {})
    meta = {"checkpoint": str(path), "step": int(state["step"]), "weights": "ema" if ema else "raw",
            "dataset": cfg.get("dataset", ""), "encoders": cfg.get("encoders", ""), "train_config": cfg,
            "commit": state.get("commit", ""), "loss": state.get("loss"), "encoder_tag": state.get("encoder_tag", ""),
            "gait_clock": state.get("gait_clock"), "flight_prior": state.get("flight_prior")}
    return model, stats, meta


def _git_commit() -> str:
    import subprocess
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=5,
                              cwd=Path(__file__).resolve().parent).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


# ---- the loop ---------------------------------------------------------------------------------------------------
def _dist_env() -> tuple[int, int, int]:
    return int(os.environ.get("RANK", 0)), int(os.environ.get("WORLD_SIZE", 1)), int(os.environ.get("LOCAL_RANK", 0))


def train(cfg: TrainConfig, progress: bool = True, max_steps: int | None = None) -> dict:
    """Train (or resume) per ``cfg``; returns a summary (final step, last losses, checkpoint path)."""
    rank, world, local = _dist_env()
    ddp = world > 1
    if ddp:
        import torch.distributed as dist
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        if not dist.is_initialized():
            dist.init_process_group(backend=backend)
    device = torch.device(f"cuda:{local}" if torch.cuda.is_available() else "cpu")
    if cfg.threads and cfg.threads > 0:
        torch.set_num_threads(int(cfg.threads))
    if device.type == "cuda":
        torch.cuda.set_device(device)
    out = Path(cfg.out)
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
    if ddp:
        # rank 0 builds the caches first; the others then read them
        if rank == 0:
            data = TrainingData(cfg.dataset, cfg.encoders, cfg.image_folder, progress=progress,
                                feature_weights=cfg.feature_weights)
        dist.barrier()
        if rank != 0:
            data = TrainingData(cfg.dataset, cfg.encoders, cfg.image_folder, progress=False,
                                feature_weights=cfg.feature_weights)
    else:
        data = TrainingData(cfg.dataset, cfg.encoders, cfg.image_folder, progress=progress,
                            feature_weights=cfg.feature_weights)

    data.clip_weights = clip_weights(data.entries, cfg.oversample)
    mcfg = DenoiserConfig.from_dict({**cfg.model, "train_steps": cfg.train_steps})
    mcfg.max_frames = max(mcfg.max_frames, cfg.max_frames)
    torch.manual_seed(cfg.seed)
    model = Denoiser(mcfg).to(device)
    ema = copy.deepcopy(model).eval()
    for p in ema.parameters():
        p.requires_grad_(False)
    fast = cfg.flight_lr_scale != 1.0 and mcfg.flight        # one parameter group otherwise (as older runs resume)
    groups = [{"params": [p for n, p in model.named_parameters() if not (fast and n.startswith("flight_mlp."))],
               "lr_scale": 1.0}]
    if fast:
        groups.append({"params": [p for n, p in model.named_parameters() if n.startswith("flight_mlp.")],
                       "lr_scale": float(cfg.flight_lr_scale)})
    opt = torch.optim.AdamW(groups, lr=cfg.lr, weight_decay=cfg.weight_decay)
    step = 0
    latest = out / "latest.pt"
    if latest.is_file():
        state = load_checkpoint(latest)
        if state["model_config"] != mcfg.to_dict():
            raise KirinError(f"{latest} belongs to a model of another size; use another 'out' folder.")
        model.load_state_dict(state["model"])
        ema.load_state_dict(state["ema"])
        opt.load_state_dict(state["opt"])
        step = int(state["step"])
    elif cfg.init_from:
        warm_start(model, cfg.init_from, data.stats, mcfg)
        ema.load_state_dict(model.state_dict())
    net = model
    if ddp:
        from torch.nn.parallel import DistributedDataParallel
        net = DistributedDataParallel(model, device_ids=[local] if device.type == "cuda" else None)

    gait_clock = data.stride_model().to_dict() if mcfg.phase else None
    flight_prior = data.flight_prior().to_dict() if mcfg.flight else None
    sched = make_schedule(cfg.train_steps, kind=cfg.schedule)
    sqrt_ac = torch.tensor(sched.sqrt_ac, dtype=torch.float32, device=device)
    sqrt_1m = torch.tensor(sched.sqrt_1m_ac, dtype=torch.float32, device=device)
    mean_t = torch.tensor(data.stats.mean, dtype=torch.float32, device=device)
    std_t = torch.tensor(data.stats.std, dtype=torch.float32, device=device)
    total_steps = cfg.steps if max_steps is None else min(cfg.steps, step + max_steps)
    bar = None
    if progress and rank == 0:
        from tqdm import tqdm
        bar = tqdm(total=cfg.steps, initial=step, desc="train", unit="step", dynamic_ncols=True)
    log = open(out / "log.jsonl", "a", encoding="utf-8") if rank == 0 else None
    last: dict = {}
    smooth = None
    t_start = time.time()
    net.train()

    def state_dict(loss_val):
        return {"format": CHECKPOINT_FORMAT, "step": step, "model": model.state_dict(), "ema": ema.state_dict(),
                "opt": opt.state_dict(), "model_config": mcfg.to_dict(), "train_config": cfg.to_dict(),
                "stats_mean": data.stats.mean, "stats_std": data.stats.std, "stats_count": data.stats.count,
                "commit": _git_commit(), "loss": loss_val, "world_size": world, "encoder_tag": data.encoder_tag,
                "gait_clock": gait_clock, "flight_prior": flight_prior}

    while step < total_steps:
        rng = np.random.default_rng([cfg.seed, rank, step])
        torch.manual_seed((cfg.seed * 1_000_003 + step * 7919 + rank) % (2 ** 63))
        b = data.batch(rng, cfg.batch, cfg.max_frames, cfg.p_drop_text, cfg.p_drop_image,
                       cfg.p_drop_phase if mcfg.phase else None, cfg.p_drop_flight if mcfg.flight else None)
        bt = {k: torch.from_numpy(v).to(device) for k, v in b.items()}
        t = torch.from_numpy(rng.integers(0, cfg.train_steps, size=cfg.batch)).to(device)
        noise = torch.from_numpy(rng.standard_normal(b["x0"].shape).astype(np.float32)).to(device)
        x0 = bt["x0"]
        xt = sqrt_ac[t][:, None, None] * x0 + sqrt_1m[t][:, None, None] * noise
        lr = cfg.lr * min(1.0, (step + 1) / max(cfg.warmup, 1))
        for g in opt.param_groups:
            g["lr"] = lr * g.get("lr_scale", 1.0)
        pred = net(xt, t.to(torch.float32), bt["z_text"], bt["text_mask"], bt["z_img"], bt["img_flag"],
                   bt["frame_mask"], bt.get("phase"), bt.get("phase_flag"), bt.get("flight"), bt.get("flight_flag"))
        loss, parts = diffusion_loss(pred, x0, bt["frame_mask"], cfg.loss, std_t, mean_t)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.grad_clip:
            torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
        opt.step()
        with torch.no_grad():
            d = min(cfg.ema_decay, (1 + step) / (10 + step))
            for pe, pm in zip(ema.parameters(), model.parameters()):
                pe.mul_(d).add_(pm.detach(), alpha=1 - d)
        step += 1
        lv = float(loss.detach())
        smooth = lv if smooth is None else 0.98 * smooth + 0.02 * lv
        last = {k: float(v.detach()) for k, v in parts.items()}
        last["loss"] = lv
        if rank == 0:
            if bar:
                bar.update(1)
                bar.set_postfix(loss=f"{smooth:.4f}", lr=f"{lr:.1e}")
            if log and (step % cfg.log_every == 0 or step == total_steps):
                log.write(json.dumps({"step": step, "loss_smooth": smooth, **last, "lr": lr,
                                      "elapsed_s": round(time.time() - t_start, 1)}) + "\n")
                log.flush()
            if step % cfg.checkpoint_every == 0 or step == total_steps:
                st = state_dict(smooth)
                save_checkpoint(latest, st)
                if step % cfg.checkpoint_every == 0:
                    save_checkpoint(out / f"step_{step:07d}.pt", st)
                    olds = sorted(out.glob("step_*.pt"))[:-max(cfg.keep_checkpoints, 1)]
                    for f in olds:
                        f.unlink(missing_ok=True)
    if bar:
        bar.close()
    if log:
        log.close()
    if ddp:
        import torch.distributed as dist
        dist.barrier()
    return {"step": step, "loss": smooth, "last": last, "checkpoint": str(latest), "out": str(out)}


# ---- torch sampler (the reference the ONNX sampler is checked against) --------------------------------------
class TorchStep:
    """One guided-batch denoiser call with the same feed dict as the ONNX graph (float32 numpy in and out)."""

    def __init__(self, model: Denoiser, gait_clock: dict | None = None, flight_prior: dict | None = None):
        self.model = model.eval()
        self.takes_phase = bool(model.config.phase)
        self.takes_flight = bool(model.config.flight)
        self.gait_clock = StrideModel.from_dict(gait_clock) if gait_clock else None
        self.flight_prior = FlightPrior.from_dict(flight_prior) if flight_prior else None

    def __call__(self, feed: dict) -> np.ndarray:
        names = BASE_INPUTS + (PHASE_INPUTS if self.takes_phase else []) + (FLIGHT_INPUTS if self.takes_flight else [])
        with torch.no_grad():
            args = {k: torch.from_numpy(np.ascontiguousarray(feed[k], dtype=np.float32)) for k in names}
            return self.model(**args).numpy()


def cli_train(args) -> int:
    cfg = TrainConfig.load(args.config)
    if getattr(args, "steps", None):
        cfg.steps = int(args.steps)
    if getattr(args, "out", None):
        cfg.out = str(Path(args.out).resolve())
    res = train(cfg, progress=not getattr(args, "quiet", False))
    if _dist_env()[0] == 0:
        print(f"trained to step {res['step']} (loss {res['loss']:.4f}); checkpoint {res['checkpoint']}.")
    return 0


__all__ = ["TorchStep", "TrainConfig", "TrainingData", "clip_weights", "diffusion_loss", "load_checkpoint",
           "load_checkpoint_model", "train"]
