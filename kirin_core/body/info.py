"""`kirin model info PATH`: a short description of a body-model ``.npz`` or a SMAL ``.pkl``."""
from __future__ import annotations

import os

from .model import BodyModel, body_length, load_body_model


def load_any_body_model(path: str | os.PathLike) -> BodyModel:
    """A body model from a Kirin ``.npz`` or a SMAL pickle (chosen by content, not only by suffix)."""
    from ..fileio import check_input_file
    path = check_input_file(path, "body-model")
    with open(path, "rb") as fh:
        head = fh.read(4)
    if path.suffix.lower() in (".pkl", ".pickle") or head[:1] == b"\x80":
        from .smal import load_smal_pickle
        return load_smal_pickle(path)
    return load_body_model(path)


def _names(items, limit: int = 12) -> str:
    items = list(items)
    if not items:
        return "none"
    shown = ", ".join(items[:limit])
    return shown + (f", … (+{len(items) - limit} more)" if len(items) > limit else "")


def describe(model: BodyModel, path: str | os.PathLike = "") -> str:
    """The multi-line description printed by ``kirin model info``."""
    joints = model.rest_joints()
    verts = model.v_template
    lo, hi = verts.min(0), verts.max(0)
    lines = [
        f"{path}: {model.name}" if path else model.name,
        f"  vertices      {model.num_vertices}",
        f"  faces         {len(model.faces)}",
        f"  joints        {joints.shape[0]} (SMAL skeleton)",
        f"  shapes        {model.num_shapes} directions"
        + (f" ({_names(model.shape_names, 6)})" if model.shape_names else ""),
        f"  pose shapes   {'yes' if model.posedirs is not None else 'no'}",
        f"  presets       {len(model.presets)}: {_names(sorted(model.presets))}",
        f"  keypoints     {len(model.keypoints)}: {_names(list(model.keypoints))}",
        f"  body length   {float(body_length(joints)):.3f} (Mouth to Tail1, rest pose, mean shape)",
        f"  extent        x {hi[0] - lo[0]:.3f}  y {hi[1] - lo[1]:.3f}  z {hi[2] - lo[2]:.3f}",
    ]
    if model.source:
        lines.append(f"  source        {model.source}")
    if model.licence:
        lines.append(f"  licence       {model.licence}")
    return "\n".join(lines)


def cli_info(args) -> int:
    """Entry of ``kirin model info PATH`` (errors are KirinError sentences, printed by the CLI)."""
    model = load_any_body_model(args.path)
    print(describe(model, args.path))
    return 0


__all__ = ["cli_info", "describe", "load_any_body_model"]
