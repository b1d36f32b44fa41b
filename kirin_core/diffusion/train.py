"""Training of the denoiser: ``kirin train --config CONFIG.json|toml`` (DESIGN.md §6). Torch (training only).

Config (json or toml; every key optional except ``dataset``; paths relative to the config file's folder):

``dataset`` (a ``kirin data build`` folder), ``out`` (checkpoint folder, default ``.cache/train/<config stem>``),
``model`` (:class:`~kirin_core.diffusion.denoiser.DenoiserConfig` fields), ``steps``, ``batch``, ``lr``,
``weight_decay``, ``warmup``, ``ema_decay``, ``seed``, ``max_frames`` (longest crop, 200 = 10 s), ``p_drop_text``,
``p_drop_image`` (per-modality condition dropout, independent), ``loss`` weights (``vel``, ``foot``),
``checkpoint_every``, ``log_every``, ``encoders`` ("onnx" shipped encoders, "hash" test stand-ins),
``image_folder`` (reference images per category for clips whose index lists none; default the repository's
``data/images``), ``schedule`` ("cosine"), ``train_steps`` (1000), ``feature_weights`` ({block: w} or {"block:Joint":
w}: the std of the block, or of that joint's part of it, is divided by w,
:meth:`~kirin_core.motion.features.FeatureStats.reweighted`), ``init_from`` (a checkpoint whose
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
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..errors import KirinError
from ..motion.events import FlightPrior
from ..motion.features import FOOT_INDICES, SLICES, FeatureStats, block_weights
from ..motion.gait_phase import StrideModel
from .denoiser import Denoiser, DenoiserConfig
from .gaussian import make_schedule
from .onnx_model import BASE_INPUTS, FLIGHT_INPUTS, PHASE_INPUTS
from .sampler import SAMPLING_PRIORS
from .training_data import TrainingData, clip_weights

CHECKPOINT_FORMAT = "kirin-denoiser-checkpoint"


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
            "gait_clock": state.get("gait_clock"), "flight_prior": state.get("flight_prior"),
            **{key: state.get(key) for key in SAMPLING_PRIORS}}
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
    # the sampling priors the shipped sampler uses (the stay prior was measured and not adopted, MODEL_CARD fifth
    # round; scripts/fit_sampling_priors.py adds it to an exported model)
    sampling_priors = {"turn_prior": data.turn_prior().to_dict()}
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
                "gait_clock": gait_clock, "flight_prior": flight_prior, **sampling_priors}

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

    def __init__(self, model: Denoiser, gait_clock: dict | None = None, flight_prior: dict | None = None,
                 turn_prior: dict | None = None, stay_prior: dict | None = None):
        self.model = model.eval()
        self.takes_phase = bool(model.config.phase)
        self.takes_flight = bool(model.config.flight)
        self.gait_clock = StrideModel.from_dict(gait_clock) if gait_clock else None
        self.flight_prior = FlightPrior.from_dict(flight_prior) if flight_prior else None
        given = {"turn_prior": turn_prior, "stay_prior": stay_prior}
        for key, kind in SAMPLING_PRIORS.items():
            setattr(self, key, kind.from_dict(given[key]) if given[key] else None)

    def __call__(self, feed: dict) -> np.ndarray:
        names = BASE_INPUTS + (PHASE_INPUTS if self.takes_phase else []) + (FLIGHT_INPUTS if self.takes_flight else [])
        with torch.no_grad():
            args = {k: torch.from_numpy(np.ascontiguousarray(feed[k], dtype=np.float32)) for k in names}
            return self.model(**args).numpy()


def cli_train(args) -> int:
    """`kirin train --config CONFIG` for one training config (a recipe goes through :mod:`.recipe`)."""
    cfg = TrainConfig.load(args.config)
    if getattr(args, "steps", None):
        cfg.steps = int(args.steps)
    if getattr(args, "out", None):
        cfg.out = str(Path(args.out).resolve())
    res = train(cfg, progress=not getattr(args, "quiet", False))
    if _dist_env()[0] == 0:
        print(f"trained to step {res['step']} (loss {res['loss']:.4f}); checkpoint {res['checkpoint']}.")
    return 0


__all__ = ["TorchStep", "TrainConfig", "diffusion_loss", "load_checkpoint",
           "load_checkpoint_model", "train"]
