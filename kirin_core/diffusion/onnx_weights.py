"""The weights of an exported one-step denoiser graph read back into a torch :class:`~.denoiser.Denoiser` state dict.

Why this exists: the shipped model is only ``models/kirin_denoiser.onnx`` + ``.json``; the torch checkpoint it was
exported from is gone, so without this nothing could fine-tune it. With it a training config's ``init_from`` may name
the ``.onnx`` (:func:`kirin_core.diffusion.train.warm_start` calls :func:`onnx_checkpoint`), and the run starts from
the shipped weights, refitted to its own statistics, as it would from a ``.pt`` checkpoint.

How the graph's values map back to torch parameter names (what ``torch.onnx.export`` of
:func:`~.export_onnx.export_step` writes, opset 17, constant folding on):

* an initializer named ``model.<param>`` (the export wraps the denoiser as ``model``) is that parameter, as is;
* a Linear on a 3-D input becomes ``MatMul(x, Wᵀ)``, the transposed weight constant-folded into an anonymous
  ``onnx::MatMul_<n>`` initializer: it is ``<module>.weight`` transposed back, the module read off the MatMul node's
  scope name (``/model/blocks.0/ff/ff.3/MatMul`` → ``blocks.0.ff.3``);
* a Linear on a 2-D input becomes ``Gemm`` (``transB``, ``alpha``, ``beta`` undone), a LayerNorm a
  ``LayerNormalization`` (scale, bias); where such an input or the bias ``Add`` after a MatMul is anonymous it is
  named from the node's scope the same way;
* parameters with equal values (the zero-initialised last layers of the clock MLPs, fresh LayerNorms) are stored
  once: the exporter keeps one initializer and names the others through ``Identity`` nodes, which are followed
  (``Constant`` and ``Transpose``-of-constant nodes are read as values too, for graphs exported without folding).

The attention's q/k/v projections are separate Linears in :class:`~.denoiser.Attention` (no fused ``in_proj``), and
the sinusoidal frame table is a non-persistent buffer (folded into a constant, not a parameter). Every parameter of a
``Denoiser`` built from the json's network config must be filled with its exact shape, and one value may not map to
one parameter in two different ways; otherwise one sentence says which parameter could not be mapped.

Needs torch and the ``onnx`` package (training/export time only, never the Blender path).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from ..errors import KirinError
from ..motion.events import FlightPrior
from ..motion.features import FEATURE_DIM
from ..motion.gait_phase import StrideModel
from .denoiser import Denoiser, DenoiserConfig
from .onnx_model import FLIGHT_INPUTS, PHASE_INPUTS, _latent_settings, read_model_config
from .sampler import SAMPLING_PRIORS

ONNX_CHECKPOINT_FORMAT = "kirin-denoiser-onnx"
WRAPPER = "model"          # the export's wrapper attribute (export_onnx._ByName.model)


def _onnx():
    try:
        import onnx
        from onnx import numpy_helper
    except ImportError:
        raise KirinError("Starting from an ONNX denoiser needs the onnx package (pip install onnx).") from None
    return onnx, numpy_helper


def _module_paths(node_name: str) -> list[str]:
    """The module paths a node's scope name can mean, longest first: ``/model/blocks.0/ff/ff.3/MatMul`` →
    ``model.blocks.0.ff.3``, ``blocks.0.ff.3``, ``ff.3`` (a Sequential child's scope repeats its parent's name)."""
    parts = [p for p in node_name.split("/") if p][:-1]
    path: list[str] = []
    for p in parts:
        if path and p.startswith(path[-1] + "."):
            path[-1] = p
        else:
            path.append(p)
    return [".".join(path[i:]) for i in range(len(path))]


class _Mapping:
    """Parameter name → array, refusing one parameter filled with two different arrays."""

    def __init__(self, onnx_path: Path, shapes: dict[str, tuple]):
        self.path, self.shapes, self.arrays, self.how = onnx_path, shapes, {}, {}

    def put(self, name: str, value: np.ndarray, how: str) -> None:
        value = np.asarray(value, np.float32)
        if value.shape != self.shapes[name]:
            raise KirinError(f"The ONNX denoiser {self.path} holds {name} with shape {tuple(value.shape)} where its "
                             f"json's network config needs {self.shapes[name]}.")
        old = self.arrays.get(name)
        if old is not None and not np.array_equal(old, value):
            raise KirinError(f"The ONNX denoiser {self.path} gives {name} two different values ({self.how[name]} "
                             f"and {how}), so its weights cannot be mapped back.")
        self.arrays[name], self.how[name] = value, how


def read_onnx_state_dict(onnx_path: str | os.PathLike, config: DenoiserConfig) -> dict[str, torch.Tensor]:
    """The state dict of a :class:`Denoiser` of ``config`` from the initializers of its exported one-step graph (see
    the module docstring); one sentence if a parameter cannot be mapped."""
    onnx, numpy_helper = _onnx()
    onnx_path = Path(onnx_path)
    try:
        graph = onnx.load(str(onnx_path)).graph
    except Exception as exc:  # noqa: BLE001 - any unreadable file is one sentence
        raise KirinError(f"The ONNX denoiser {onnx_path} cannot be read ({type(exc).__name__}).") from None
    ref = Denoiser(config)
    shapes = {k: tuple(v.shape) for k, v in ref.named_parameters()}
    buffers = {k for k, _ in ref.named_buffers()}
    out = _Mapping(onnx_path, shapes)

    def param_name(value_name: str) -> str | None:
        for cand in (value_name, value_name[len(WRAPPER) + 1:] if value_name.startswith(WRAPPER + ".") else None):
            if cand in shapes:
                return cand
        return None

    # the graph's constant values: initializers, Constant nodes, Identity aliases, Transposes of constants
    values = {t.name: numpy_helper.to_array(t) for t in graph.initializer}
    for node in graph.node:
        if node.op_type == "Constant":
            attr = {a.name: a for a in node.attribute}
            if "value" in attr:
                values[node.output[0]] = numpy_helper.to_array(attr["value"].t)
        elif node.op_type == "Identity" and node.input[0] in values:
            values[node.output[0]] = values[node.input[0]]
        elif node.op_type == "Transpose" and node.input[0] in values:
            perm = [list(a.ints) for a in node.attribute if a.name == "perm"]
            values[node.output[0]] = np.transpose(values[node.input[0]], perm[0] if perm else None)

    # 1. by name
    for name, arr in values.items():
        p = param_name(name)
        if p is not None:
            out.put(p, arr, f"the value {name!r}")
        elif name.startswith(WRAPPER + ".") and name[len(WRAPPER) + 1:] not in buffers:
            raise KirinError(f"The ONNX denoiser {onnx_path} has a weight {name!r} that a denoiser of its json's "
                             f"network config does not have.")

    # 2. by the consuming node's scope
    def module_of(node, leaf: str) -> str | None:
        for m in _module_paths(node.name):
            if f"{m}.{leaf}" in shapes:
                return m
        return None

    linear_out: dict[str, str] = {}                  # MatMul output → its module (for the bias Add after it)
    for node in graph.node:
        ins = list(node.input)
        if node.op_type == "MatMul" and len(ins) == 2 and ins[1] in values and values[ins[1]].ndim == 2:
            m = module_of(node, "weight")
            if m is not None and param_name(ins[1]) is None:
                out.put(f"{m}.weight", values[ins[1]].T, f"the MatMul {node.name!r}")
                linear_out[node.output[0]] = m
        elif node.op_type == "Gemm" and len(ins) >= 2 and ins[1] in values:
            m = module_of(node, "weight")
            if m is None:
                continue
            attr = {a.name: onnx.helper.get_attribute_value(a) for a in node.attribute}
            if attr.get("transA", 0):
                continue
            if param_name(ins[1]) is None:
                w = values[ins[1]] if attr.get("transB", 0) else values[ins[1]].T
                out.put(f"{m}.weight", w * float(attr.get("alpha", 1.0)), f"the Gemm {node.name!r}")
            if len(ins) > 2 and ins[2] in values and param_name(ins[2]) is None and f"{m}.bias" in shapes:
                out.put(f"{m}.bias", values[ins[2]] * float(attr.get("beta", 1.0)), f"the Gemm {node.name!r}")
        elif node.op_type == "LayerNormalization":
            m = module_of(node, "weight")
            if m is None:
                continue
            for i, leaf in ((1, "weight"), (2, "bias")):
                if len(ins) > i and ins[i] in values and param_name(ins[i]) is None and f"{m}.{leaf}" in shapes:
                    out.put(f"{m}.{leaf}", values[ins[i]], f"the LayerNormalization {node.name!r}")
    for node in graph.node:                          # the bias of a MatMul Linear: the constant Add right after it
        if node.op_type != "Add" or len(node.input) != 2:
            continue
        a, b = node.input
        for lin, const in ((a, b), (b, a)):
            m = linear_out.get(lin)
            if m is not None and const in values and param_name(const) is None and f"{m}.bias" in shapes:
                out.put(f"{m}.bias", values[const].reshape(-1), f"the Add {node.name!r}")

    missing = [k for k in shapes if k not in out.arrays]
    if missing:
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        odd = sorted({n.domain for n in graph.node if n.domain not in ("", "ai.onnx")})
        hint = f"; its graph uses {', '.join(odd)} operators, so it may be an onnxruntime-optimised copy" if odd else ""
        raise KirinError(f"No weight of the ONNX denoiser {onnx_path} maps to its parameter {missing[0]}{more}"
                         f"{hint}.")
    return {k: torch.from_numpy(np.array(out.arrays[k], np.float32, copy=True)) for k in shapes}


def read_model_json(onnx_path: str | os.PathLike) -> dict:
    """The json beside an exported denoiser, checked as the sampler checks it (:func:`.onnx_model.read_model_config`)."""
    onnx_path = Path(onnx_path)
    if not onnx_path.is_file():
        raise KirinError(f"The ONNX denoiser {onnx_path} does not exist.")
    json_path = onnx_path.with_suffix(".json")
    meta = read_model_config(json_path, onnx_path)
    if not isinstance(meta.get("network"), dict) or not isinstance(meta.get("stats"), dict):
        raise KirinError(f"{json_path} lacks the network config or the feature statistics of its denoiser.")
    return meta


def onnx_checkpoint(onnx_path: str | os.PathLike) -> dict:
    """An exported denoiser (``.onnx`` + its ``.json``) as the dict :func:`kirin_core.diffusion.train.load_checkpoint`
    gives for a ``.pt``: model config, weights (as both ``model`` and ``ema``: the export holds one set, the EMA one
    by default), the dataset statistics, the gait-clock stride model and flight prior, and provenance."""
    onnx_path = Path(onnx_path)
    meta = read_model_json(onnx_path)
    json_path = onnx_path.with_suffix(".json")
    config = DenoiserConfig.from_dict(meta["network"])
    # the graph's inputs must be those of its config (an ONNX and a json from different models otherwise)
    onnx, _ = _onnx()
    try:
        names = {i.name for i in onnx.load(str(onnx_path), load_external_data=False).graph.input}
    except Exception as exc:  # noqa: BLE001
        raise KirinError(f"The ONNX denoiser {onnx_path} cannot be read ({type(exc).__name__}).") from None
    for flag, inputs in ((config.phase, PHASE_INPUTS), (config.flight, FLIGHT_INPUTS)):
        if bool(flag) != (set(inputs) <= names):
            raise KirinError(f"The ONNX denoiser {onnx_path} and its config {json_path.name} disagree on whether "
                             f"it takes the {inputs[0]} input.")
    if config.phase:                   # checked as the sampler checks them, kept as the json has them
        _latent_settings(meta, "gait_clock", StrideModel, json_path, "gait-clock", "clock")
    if config.flight:
        _latent_settings(meta, "flight_prior", FlightPrior, json_path, "flight-prior", "flight")
    gait_clock, flight_prior = meta.get("gait_clock"), meta.get("flight_prior")
    sd = read_onnx_state_dict(onnx_path, config)
    stats = meta["stats"]
    try:
        mean, std = np.asarray(stats["mean"], np.float64), np.asarray(stats["std"], np.float64)
    except (KeyError, TypeError, ValueError):
        raise KirinError(f"{json_path} lacks valid feature statistics.") from None
    if mean.shape != (FEATURE_DIM,) or std.shape != (FEATURE_DIM,) or not np.all(std > 0):
        raise KirinError(f"{json_path} lacks valid feature statistics.")
    prov = meta.get("provenance") or {}
    return {"format": ONNX_CHECKPOINT_FORMAT, "source": str(onnx_path), "step": int(prov.get("step", 0) or 0),
            "model": sd, "ema": {k: v.clone() for k, v in sd.items()}, "model_config": config.to_dict(), "train_config": meta.get("train_config", {}),
            "stats_mean": mean, "stats_std": std, "stats_count": int(stats.get("count", 0)),
            "commit": prov.get("commit", ""), "loss": prov.get("loss"), "encoder_tag": meta.get("encoder_tag", ""),
            "gait_clock": gait_clock, "flight_prior": flight_prior, **{k: meta.get(k) for k in SAMPLING_PRIORS}}


__all__ = ["ONNX_CHECKPOINT_FORMAT", "onnx_checkpoint", "read_model_json", "read_onnx_state_dict"]
