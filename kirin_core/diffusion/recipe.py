"""A model's whole recipe in one file, run by one command: ``kirin train --config configs/shipped.json``.

The shipped denoiser is the end of a chain: the previously shipped model, datasets built by ``kirin data`` commands,
training stages each starting from the one before, then the export. A recipe file names all of it, so the chain lives
in the repository rather than in MODEL_CARD prose and ``.cache/`` folders:

``start`` — optional ``{"git": COMMIT, "path": "models/kirin_denoiser.onnx", "to": ".cache/recipe/start.onnx"}``: the
model a stage's ``init_from`` names, taken from git (with its ``.json``) so a later ship does not change the chain.
``data`` — ``[{"out": FOLDER, "run": [ARG, …]}, …]``: a ``kirin`` command (or, with ``"python": true``, a Python
script and its arguments) run, in order, only where ``out`` does not exist yet.
``stages`` — ``[{"config": FILE, "steps": N?, "continue_from": STAGE_INDEX?, "continue_step": N?}, …]``: training
configs run in order (each resumes by itself when its ``out`` holds a ``latest.pt``); ``continue_from`` copies that
earlier stage's checkpoint at ``continue_step`` (model, EMA, optimiser and step: the run goes on where that one was,
on this stage's data, which must share that run's statistics: a re-captioned copy) into a fresh ``out`` — how a run
is carried onto new captions without a warm restart.
``export`` — ``{"stage": INDEX, "step": N?, "out": PATH, "method": "ddpm"|"ddim", "steps": 50, "guidance": 1.5}``.

Paths are relative to the recipe file's folder's parent (the repository root for ``configs/``). A recipe reproduces
how a model was made, not its bits: datasets are rebuilt by today's generator (the ``generator`` the dataset records)
and runs on other machines draw other thread timings.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from ..errors import KirinError


def is_recipe(raw: dict) -> bool:
    return isinstance(raw, dict) and "stages" in raw and "dataset" not in raw


def _root(path: Path) -> Path:
    return path.resolve().parent.parent


def _start(spec: dict, root: Path, say) -> None:
    to = root / spec.get("to", ".cache/recipe/start.onnx")
    if to.is_file() and to.with_suffix(".json").is_file():
        return
    commit, path = str(spec["git"]), str(spec.get("path", "models/kirin_denoiser.onnx"))
    to.parent.mkdir(parents=True, exist_ok=True)
    for src, dst in ((path, to), (str(Path(path).with_suffix(".json")), to.with_suffix(".json"))):
        try:
            blob = subprocess.run(["git", "-C", str(root), "show", f"{commit}:{src}"], check=True,
                                  capture_output=True).stdout
        except (OSError, subprocess.CalledProcessError):
            raise KirinError(f"The recipe starts from {src} at commit {commit}, which git cannot show here "
                             "(a clone with the project's history is needed).") from None
        dst.write_bytes(blob)
    say(f"recipe: start model {path}@{commit} → {to}")


def _data(steps: list[dict], root: Path, say) -> None:
    for d in steps:
        out = root / d["out"]
        if out.exists():
            continue
        args = [str(a) for a in d["run"]]
        cmd = [sys.executable, *args] if d.get("python") else [sys.executable, "-m", "kirin_core.cli", *args]
        say(f"recipe: {' '.join(args)}")
        if subprocess.run(cmd, cwd=root).returncode != 0:
            raise KirinError(f"The recipe's data step for {d['out']} failed ({' '.join(args)}); a folder it left "
                             "half-made is taken as done, so remove it before running the recipe again.")


def _stage_configs(raw: dict, recipe: Path):
    from .train import TrainConfig
    cfgs = []
    for i, st in enumerate(raw["stages"]):
        if "config" not in st:
            raise KirinError(f"Stage {i} of the recipe {recipe} names no config.")
        cfg = TrainConfig.load(recipe.parent / st["config"])
        if st.get("steps"):
            cfg.steps = int(st["steps"])
        if "continue_from" in st and not 0 <= int(st["continue_from"]) < i:
            raise KirinError(f"Stage {i} of the recipe continues from stage {st['continue_from']}, which does not "
                             "come before it.")
        cfgs.append(cfg)
    return cfgs


def _same_stats(a: str, b: str) -> bool:
    """Whether two datasets share their feature statistics (a continued run keeps its checkpoint's normalisation)."""
    pa, pb = Path(a) / "stats.npz", Path(b) / "stats.npz"
    return pa.is_file() and pb.is_file() and pa.read_bytes() == pb.read_bytes()


def _checkpoint(cfg, step: int | None) -> Path:
    p = Path(cfg.out) / (f"step_{int(step):07d}.pt" if step else "latest.pt")
    if not p.is_file():
        raise KirinError(f"The recipe needs {p}, which its stage did not write.")
    return p


def run_recipe(path: str | os.PathLike, progress: bool = True, say=print) -> Path:
    """Run a recipe file end to end (every step skipped that is already done); returns the exported .onnx."""
    path = Path(path)
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise KirinError(f"Cannot read the recipe {path}: {exc}.") from None
    if not is_recipe(raw):
        raise KirinError(f"{path} is not a recipe (it needs 'stages').")
    root = _root(path)
    cfgs = _stage_configs(raw, path)                     # every stage checked before anything runs
    if raw.get("start"):
        _start(raw["start"], root, say)
    _data(list(raw.get("data", [])), root, say)
    for i, st in enumerate(raw["stages"]):                # before any training: a continued run keeps its statistics
        if "continue_from" in st and not _same_stats(cfgs[int(st["continue_from"])].dataset, cfgs[i].dataset):
            raise KirinError(f"Stage {i} of the recipe continues stage {st['continue_from']}'s run on a dataset with "
                             "other statistics; carry a run only onto a re-captioned copy, or start it with init_from.")
    from .train import train
    for i, (st, cfg) in enumerate(zip(raw["stages"], cfgs)):
        if "continue_from" in st:
            j = int(st["continue_from"])
            latest = Path(cfg.out) / "latest.pt"
            if not latest.is_file():
                latest.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(_checkpoint(cfgs[j], st.get("continue_step")), latest)
        say(f"recipe: stage {i} ({st['config']}, to step {cfg.steps})")
        train(cfg, progress=progress)
    ex = raw.get("export")
    if not ex:
        return _checkpoint(cfgs[-1], None)
    from .export_onnx import checkpoint_extra, export_model
    from .train import load_checkpoint_model
    ckpt = _checkpoint(cfgs[int(ex.get("stage", len(cfgs) - 1))], ex.get("step"))
    model, stats, meta = load_checkpoint_model(ckpt)
    extra = {**checkpoint_extra(model, meta, str(ckpt)), "recipe": path.name}
    onnx_path, _ = export_model(model, stats, root / ex["out"], overwrite=True,
                                sample_steps=int(ex.get("steps", 50)), guidance=float(ex.get("guidance", 1.5)),
                                method=str(ex.get("method", "ddpm")), extra=extra)
    say(f"recipe: exported {ckpt} → {onnx_path}")
    return onnx_path


def cli_train(args) -> int:
    """`kirin train --config FILE`: a recipe runs end to end, any other file is one training config
    (:func:`kirin_core.diffusion.train.cli_train`)."""
    path = Path(args.config)
    raw = None
    if path.suffix.lower() == ".json" and path.is_file():
        try:
            raw = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError):
            raw = None                                    # TrainConfig.load says what is wrong with it
    if not is_recipe(raw):
        from .train import cli_train as train_one
        return train_one(args)
    if getattr(args, "steps", None) or getattr(args, "out", None):
        raise KirinError("--steps and --out apply to one training config, not to a recipe's stages.")
    run_recipe(path, progress=not getattr(args, "quiet", False))
    return 0


__all__ = ["cli_train", "is_recipe", "run_recipe"]
