"""What the run-time encoders share: the manifest next to each ONNX file, and onnxruntime sessions.

An encoder in a models folder is three things: ``<name>.onnx``, ``<name>.json`` (this manifest: format, version,
input/output names, feature size, preprocessing or tokenizer settings, provenance, int8 measurements) and, for text,
a ``tokenizers`` JSON. Run time needs numpy + onnxruntime (+ tokenizers / Pillow), never torch.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from ..errors import KirinError
from ..fileio import read_kirin_json

MANIFEST_FORMAT = "kirin-encoder"
MANIFEST_VERSION = 1
DEFAULT_DIR = Path(__file__).resolve().parents[2] / "models"
TEXT_NAME = "text_encoder"
IMAGE_NAME = "image_encoder"


THREADS_ENV = "KIRIN_THREADS"


def default_threads() -> int:
    """Threads for one onnxruntime session: ``$KIRIN_THREADS`` where set (a batch gives each of its N worker
    processes its share of the cores, so N workers do not run N × cores spinning threads), else all cores up to 4
    (more rarely helps models this small)."""
    raw = os.environ.get(THREADS_ENV, "").strip()
    if raw.isdigit() and int(raw) > 0:
        return int(raw)
    return max(1, min(4, os.cpu_count() or 1))


def read_manifest(models_dir: str | os.PathLike | None, name: str, kind: str) -> tuple[Path, dict[str, Any]]:
    """(folder, manifest) of encoder ``name`` in ``models_dir``; KirinError if it is missing or not understood."""
    folder = Path(models_dir) if models_dir else DEFAULT_DIR
    path = folder / f"{name}.json"
    missing = f"The {kind} encoder is missing: {path} not found (run `kirin export encoders`)."
    manifest = read_kirin_json(path, "encoder manifest", MANIFEST_FORMAT, MANIFEST_VERSION, missing=missing)
    if manifest.get("kind") != kind:
        raise KirinError(f"{path} describes a {manifest.get('kind')!r} encoder, not a {kind} encoder.")
    return folder, manifest


def make_session(model_path: Path, threads: int | None = None):
    """An onnxruntime CPU session with ``threads`` intra-op threads (default: :func:`default_threads`)."""
    import onnxruntime as ort

    if not model_path.is_file():
        raise KirinError(f"The encoder model file {model_path} is missing.")
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = int(threads) if threads else default_threads()
    opts.inter_op_num_threads = 1
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    opts.log_severity_level = 3
    # No busy-waiting threads between ops: on a 2-core machine a spinning pool starved Blender's UI (Esc reached
    # Generate 0.9–3 s late), and a 4 s × 2 generation ran faster without spinning (1.5–2.2 s vs 2.7–3.6 s).
    opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
    try:
        return ort.InferenceSession(str(model_path), sess_options=opts, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own exception types for broken files
        raise KirinError(f"{model_path} is not a usable ONNX model ({str(exc).splitlines()[0][:120]}).") from exc


def check_io(session, manifest: dict[str, Any], path: Path) -> None:
    """The session's input/output names must be the manifest's (a mismatched model file fails here, clearly)."""
    have_in = [i.name for i in session.get_inputs()]
    have_out = [o.name for o in session.get_outputs()]
    if have_in != list(manifest["inputs"]) or have_out[:1] != [manifest["output"]]:
        raise KirinError(f"{path} does not match its manifest (inputs {have_in}, outputs {have_out}); "
                         "re-run `kirin export encoders`.")
