"""`kirin template build` / `kirin template eval`, and ``python -m kirin_core.data.template`` (:func:`main`)."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ...body.model import default_model_path, load_body_model
from .builder import build
from .evaluation import evaluate, format_table


def cli_build(args: argparse.Namespace) -> int:
    """Build the template and write it (``--out``, default the shipped path; ``--overwrite`` to replace)."""
    out = Path(getattr(args, "out", None) or default_model_path())
    from ...fileio import check_writable
    check_writable(out, bool(getattr(args, "overwrite", False)))
    model, info = build(log=lambda m: print(m, file=sys.stderr))
    model.save(out, overwrite=bool(getattr(args, "overwrite", False)))
    print(f"wrote {out}: {info['vertices']} vertices, {info['faces']} faces, {info['shapes']} shape directions, "
          f"{len(model.presets)} presets")
    return 0


def cli_eval(args: argparse.Namespace) -> int:
    """Print the per-species Chamfer table (``--json`` for JSON); exit 1 when a species misses the 2 % target."""
    path = getattr(args, "model", None) or default_model_path()
    model = load_body_model(path)
    rows = evaluate(model)
    ok = all(r["chamfer_percent"] <= 2.0 for r in rows)
    if getattr(args, "json", False):
        print(json.dumps({"model": str(path), "target_percent": 2.0, "pass": ok, "rows": rows}))
    else:
        print(format_table(rows))
        print(f"target ≤ 2 % for every species: {'pass' if ok else 'FAIL'}")
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    """``python -m kirin_core.data.template [--out PATH] [--overwrite]``: the same as `kirin template build`."""
    p = argparse.ArgumentParser(prog="python -m kirin_core.data.template",
                                description="build models/kirin_quadruped.npz")
    p.add_argument("--out", default=None)
    p.add_argument("--overwrite", action="store_true")
    return cli_build(p.parse_args(argv))
