"""The training split in memory for ``kirin train`` (:mod:`kirin_core.diffusion.train`): normalised features, caption
token features and image features, cached once per dataset in ``<dataset>/cache/`` so a training step never runs an
encoder; random crops with their condition dropout, gait clock and flight clock; the sampling-time stride model,
flight, turn and stay priors fitted on the split; the oversampling weights. Numpy only (no torch), so the caches and
measurements can be built and inspected without the training stack."""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from ..errors import KirinError
from ..motion.clip import load_clip
from ..motion.events import FlightPrior, feature_apexes, flight_signal, prior_label
from ..motion.features import FEATURE_DIM, SLICES, block_weights, encode, load_stats
from ..motion.gait_phase import StrideModel, clip_strides, phase_clock, phase_features
from ..motion.footfall import gait_spans
from ..motion.gait_prior import GaitPrior, clip_gait_class
from ..motion.generated import FPS
from ..motion.stays import StayPrior, root_path_legs
from ..motion.turns import TurnPrior
from .conditions import IMAGE_DIM, MAX_TOKENS, TEXT_DIM, encoder_tag, get_encoders, stack_text


def clip_weights(entries: list[dict], oversample: dict) -> np.ndarray | None:
    """(N,) sampling weight per clip: the largest factor of ``oversample`` that matches one of its segments (a
    segment name, "gait>name": that segment right after a gait, or "backward": a gait walked backwards), 1 where
    none does; None without ``oversample``.
    Why: the composition "runs, then jumps" is 129 of 2852 training clips, and the shipped model does not jump after a
    run-up."""
    from ..data.synth.gaits import GAITS
    if not oversample:
        return None
    out = np.ones(len(entries))
    for i, e in enumerate(entries):
        names = [s.get("name", "") for s in e.get("segments", [])]
        keys = set(names) | {f"gait>{b}" for a, b in zip(names[:-1], names[1:]) if a in GAITS}
        if any(s.get("backward") for s in e.get("segments", [])):
            keys.add("backward")
        out[i] = max([1.0] + [float(f) for k, f in oversample.items() if k in keys])
    return out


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


def index_digest(root: Path) -> str:
    """The digest a dataset's caches are named by (its index and statistics): a changed dataset gets new caches."""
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
        digest = index_digest(root)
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

    def caption_pooled(self, per_clip: list) -> tuple[np.ndarray, np.ndarray]:
        """(N, text_dim) mean token feature of every caption of the split and (N,) its clip's value of
        ``per_clip``: the training pairs of the text-conditioned priors."""
        pooled, values = [], []
        for i, value in enumerate(per_clip):
            for ci in range(int(self.cap_offsets[i]), int(self.cap_offsets[i + 1])):
                tok = self.tokens[self.tok_offsets[ci]:self.tok_offsets[ci + 1]].astype(np.float64)
                if len(tok):
                    pooled.append(tok.mean(0))
                    values.append(value)
        if not values:
            raise KirinError("The text priors need captioned training clips.")
        return np.stack(pooled), np.array(values)

    def flight_prior(self) -> FlightPrior:
        """The sampling-time prior of the flight clock, fitted on this split's captions (each caption's mean token
        feature → its clip's class: no jump, or the time bin of the first apex)."""
        labels = [prior_label(ap, int(self.offsets[i + 1] - self.offsets[i]))
                  for i, ap in enumerate(self.flight_apexes())]
        return FlightPrior.fit(*self.caption_pooled(labels))

    def headings(self) -> np.ndarray:
        """(clips,) each clip's net heading change in degrees, as the decoder integrates its yaw velocity."""
        yv = SLICES["root_yaw_velocity"].start
        return np.array([np.degrees(self.decoded(a, b)[:-1, yv].sum() / FPS)
                         for a, b in zip(self.offsets[:-1], self.offsets[1:])])

    def root_paths(self) -> np.ndarray:
        """(clips,) each clip's root ground path in front-leg lengths."""
        return np.array([root_path_legs(self.decoded(a, b), FPS) for a, b in zip(self.offsets[:-1], self.offsets[1:])])

    def stay_prior(self) -> StayPrior:
        """The sampling-time prior of staying in place (:mod:`kirin_core.motion.stays`), fitted on this split's
        captions (each caption's mean token feature → its clip's root path in leg lengths)."""
        return StayPrior.fit(*self.caption_pooled(list(self.root_paths())))

    def turn_prior(self) -> TurnPrior:
        """The sampling-time prior of the net turn (:mod:`kirin_core.motion.turns`), fitted on this split's captions
        (each caption's mean token feature → its clip's net heading change)."""
        return TurnPrior.fit(*self.caption_pooled(list(self.headings())))

    def gait_prior(self, clips: np.ndarray | None = None) -> GaitPrior:
        """The gait a prompt names (:mod:`kirin_core.motion.gait_prior`), fitted on this split's captions (each
        caption's mean token feature → its clip's gait class) and each gait's Froude numbers (the clip's longest
        steady gait span, measured as at run time); ``clips`` (indices) fits on those clips only."""
        use = np.arange(len(self.entries)) if clips is None else np.asarray(clips, int)
        labels = [clip_gait_class(e.get("segments", [])) for e in self.entries]
        froude = np.full(len(self.entries), np.nan)
        for i in use:
            if labels[i] == "none":
                continue
            spans = [s for s in gait_spans(self.decoded(self.offsets[i], self.offsets[i + 1]), FPS) if s.steady]
            if spans:
                froude[i] = max(spans, key=lambda s: s.end - s.start).froude
        keep = np.zeros(len(self.entries), bool)
        keep[use] = True
        pooled, clip = self.caption_pooled(list(range(len(self.entries))))
        take = keep[clip]
        return GaitPrior.fit(pooled[take], [labels[i] for i in clip[take]], froude[clip[take]],
                             encoder_tag=self.encoder_tag)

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


__all__ = ["TrainingData", "clip_weights", "index_digest"]
