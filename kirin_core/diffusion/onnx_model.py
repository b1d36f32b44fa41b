"""The shipped ONNX denoiser: loading ``<stem>.onnx`` + ``<stem>.json`` and checking them (DESIGN.md §6).

``load_model(path)`` reads the one-step graph and its json (format, version, feature layout, stats, schedule, the
settings of its latent inputs) and refuses a missing or mismatched pair with one sentence; the same checks serve
everyone who reads an exported denoiser (:func:`read_model_config`: the export, warm starts). The loaded
:class:`OnnxDenoiser` is the step function of :func:`kirin_core.diffusion.sampler.sample_features`.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..encoders.common import default_threads
from ..errors import KirinError
from ..fileio import read_kirin_json
from ..motion.events import FlightPrior
from ..motion.features import FEATURE_DIM, LAYOUT, FeatureStats
from ..motion.gait_phase import StrideModel
from .sampler import FLIGHT_GUIDANCE, SAMPLING_PRIORS, Conditions, sample_features

MODEL_FORMAT = "kirin-denoiser"
MODEL_VERSION = 1
BASE_INPUTS = ["x_t", "t", "z_text", "text_mask", "z_img", "img_flag", "frame_mask"]   # the one-step graph's inputs
PHASE_INPUTS = ["phase", "phase_flag"]                                                 # + those of a gait-clock model
FLIGHT_INPUTS = ["flight", "flight_flag"]                                              # + those of a flight-clock model


def default_model_path() -> Path:
    return Path(__file__).resolve().parents[2] / "models" / "kirin_denoiser.onnx"


def _latent_settings(meta: dict, key: str, kind, json_path: Path, what: str, latent: str):
    """``kind.from_dict(meta[key])`` — the settings that drive a latent input (the gait clock's stride model, the
    flight clock's prior) or the sampler (the turn prior, ``latent`` None) — or one sentence naming the json that
    lacks them."""
    try:
        return kind.from_dict(meta.get(key) or {})
    except KirinError:
        where = f" for its denoiser's {latent} input" if latent else ""
        raise KirinError(f"{json_path} lacks valid {what} settings{where}.") from None


def read_model_config(json_path: Path, onnx_path: Path) -> dict:
    """The json config beside an exported denoiser, checked once for everyone who reads it (the sampler, warm starts):
    present, JSON, Kirin's format and version, this Kirin's feature layout."""
    meta = read_kirin_json(json_path, "denoiser config", MODEL_FORMAT, MODEL_VERSION,
                           missing=f"The denoiser config {json_path} is missing next to {onnx_path.name}.")
    if meta.get("feature_dim") != FEATURE_DIM or meta.get("layout") != [f"{n}:{k}" for n, k in LAYOUT]:
        raise KirinError(f"{json_path} belongs to another motion feature layout than this Kirin's "
                         f"{FEATURE_DIM} dimensions.")
    return meta


class OnnxDenoiser:
    """The shipped denoiser: an onnxruntime session of the one-step graph and its json config."""

    def __init__(self, path: str | os.PathLike | None = None, threads: int | None = None, spin: bool = True):
        path = Path(path) if path else default_model_path()
        if path.is_dir():
            raise KirinError(f"{path} is a folder, not a denoiser model (give its .onnx file).")
        if path.suffix.lower() not in ("", ".onnx", ".json"):
            raise KirinError(f"The denoiser model must be an .onnx file (with its .json beside it); got {path.name}.")
        onnx_path = path.with_suffix(".onnx")
        json_path = path.with_suffix(".json")
        if not onnx_path.is_file():
            raise KirinError(f"The denoiser model {onnx_path} is missing; train and export one with "
                             f"`kirin train` and `kirin export denoiser`.")
        meta = self.meta = read_model_config(json_path, onnx_path)
        self.stats = FeatureStats(mean=meta["stats"]["mean"], std=meta["stats"]["std"],
                                  count=int(meta["stats"].get("count", 0)))
        import onnxruntime as ort
        so = ort.SessionOptions()
        so.intra_op_num_threads = threads or default_threads()
        so.inter_op_num_threads = 1
        so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        # ``spin=False`` (the add-on's UI): no busy-waiting pool between calls — on 2 cores a spinning pool starved
        # Blender's UI and Esc reached Generate up to 0.9 s late. Kept for the CLI and batch: `kirin bench generate`
        # here, 4 s of motion, 0.32 s spinning against 0.38 s not (same run, 2 cores).
        if not spin:
            so.add_session_config_entry("session.intra_op.allow_spinning", "0")
        try:
            self.session = ort.InferenceSession(str(onnx_path), so, providers=["CPUExecutionProvider"])
        except Exception as exc:  # noqa: BLE001 - onnxruntime raises several types for a bad file
            raise KirinError(f"The denoiser model {onnx_path} cannot be loaded ({type(exc).__name__}).") from None
        names = sorted(i.name for i in self.session.get_inputs())
        if names not in [sorted(BASE_INPUTS + p + f) for p in ([], PHASE_INPUTS) for f in ([], FLIGHT_INPUTS)]:
            raise KirinError(f"The denoiser model {onnx_path} has other inputs than this Kirin's sampler expects.")
        self.takes_phase = "phase" in names
        self.takes_flight = "flight" in names
        self.flight_prior = _latent_settings(meta, "flight_prior", FlightPrior, json_path, "flight-prior", "flight") \
            if self.takes_flight else None
        self.gait_clock = _latent_settings(meta, "gait_clock", StrideModel, json_path, "gait-clock", "clock") \
            if self.takes_phase else None
        # optional: a model exported before it had them samples as the network draws (no turn or stay held)
        for key, kind in SAMPLING_PRIORS.items():
            setattr(self, key, _latent_settings(meta, key, kind, json_path, key.replace("_", "-"), None)
                    if meta.get(key) is not None else None)
        self.path = onnx_path

    @property
    def encoders(self) -> str:
        return str(self.meta.get("encoders", self.meta.get("provenance", {}).get("encoders", "onnx")))

    def __call__(self, feed: dict) -> np.ndarray:
        return self.session.run(["x0"], {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in feed.items()})[0]

    def sample(self, cond: Conditions, frames: int, seed: int = 0, guidance: float | None = None,
               variations: int = 1, steps: int | None = None, method: str | None = None,
               progress=None, flight_guidance: float | None = None, known: np.ndarray | None = None,
               known_mask: np.ndarray | None = None, project=None, free_priors: bool = False,
               rate_seed: int | None = None, candidates: int = 1) -> np.ndarray:
        """(K·candidates, T, D) denormalised features (``free_priors``, ``rate_seed``, ``candidates``:
        :func:`~kirin_core.diffusion.sampler.sample_features`);
        guidance, flight guidance, steps and method default to the ones the
        model's json records (its ``guidance``, ``flight_guidance``, ``schedule.sample_steps``,
        ``schedule.method``; :data:`~kirin_core.diffusion.sampler.FLIGHT_GUIDANCE` where it records none); the
        guidance rescale is the json's ``guidance_rescale`` (0, none, where it records none)."""
        if flight_guidance is None:
            flight_guidance = float(self.meta.get("flight_guidance", FLIGHT_GUIDANCE))
        sch = self.meta["schedule"]
        method = method or str(sch.get("method", "ddpm"))
        return sample_features(self, self.stats, cond, frames, seed=seed,
                               guidance=float(self.meta.get("guidance", 1.5) if guidance is None else guidance),
                               variations=variations, steps=int(steps or sch.get("sample_steps", 50)),
                               train_steps=int(sch["train_steps"]), method=method, schedule=sch.get("kind", "cosine"),
                               progress=progress, flight_guidance=flight_guidance, known=known,
                               known_mask=known_mask, project=project, free_priors=free_priors,
                               guidance_rescale=float(self.meta.get("guidance_rescale", 0.0)), rate_seed=rate_seed,
                               candidates=candidates)


def load_model(path: str | os.PathLike | None = None, threads: int | None = None, spin: bool = True) -> OnnxDenoiser:
    return OnnxDenoiser(path, threads, spin)


__all__ = ["BASE_INPUTS", "FLIGHT_INPUTS", "MODEL_FORMAT", "MODEL_VERSION", "OnnxDenoiser", "PHASE_INPUTS",
           "default_model_path", "load_model", "read_model_config"]
