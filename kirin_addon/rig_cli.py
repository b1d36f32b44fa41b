"""`kirin rig MESH --out RIGGED.glb`: auto-rig a mesh file through Blender (the PyPI bpy module or `blender -b`).

The same steps as the Auto-Rig operator, synchronously: import (NaN/infinite vertices refused from the raw file; the
importer's object transform applied into the imported copy) → join parts → mesh checks (far-apart pieces, no volume)
→ fit + weights (kirin_core) → the verdict (:mod:`kirin_core.rig.verdict`): an unusable rig is refused with one
sentence and nothing is written, unless ``--force`` (then the report says ``"forced": true`` and why) → armature with
the placement in its bones (identity object), vertex groups, modifier (kirin_addon.autorig) → glTF export (atomic,
never overwriting without --overwrite) and a read-back check of the written file.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

from kirin_core import fileio as _fileio
from kirin_core.errors import KirinError

from . import autorig, blender_io
from .export import export_glb, inspect_glb
from .import_mesh import import_mesh_file


FORCE_HINT = "rig it anyway with --force"


def rig_file(mesh_path: str | Path, out: str | Path, overwrite: bool = False, strip_rig: bool = False,
             mode: str = "clean", model=None, verbose: bool = True, force: bool = False, check: bool = False,
             bone_names: str = "smal") -> dict:
    """Rig one mesh file into a rigged GLB; returns a small report (timings, fit quality, warnings, check).

    An unusable rig raises :class:`kirin_core.rig.verdict.RigRefused` (nothing written) unless ``force``. ``check``
    reads the written file back (35 bones, the vertex groups) — only when asked: on a 500k-vertex mesh the read-back
    took longer than rigging (issue 18); a file that fails it is removed again."""
    say = print if verbose else (lambda *a, **k: None)
    _fileio.check_input_file(mesh_path, "mesh")
    out = Path(out)
    if out.suffix.lower() != ".glb":
        raise KirinError(f"--out must name a .glb file, got {out.name}.")
    _fileio.check_writable(out, overwrite)
    t0 = time.perf_counter()
    blender_io.empty_scene()
    obj = import_mesh_file(mesh_path, strip_rig=strip_rig, apply_transform=True)
    t_import = time.perf_counter() - t0
    say(f"kirin rig: {obj.name}: {len(obj.data.vertices):,} vertices, {len(obj.data.polygons):,} faces")

    shown = [-1]

    def progress(fraction: float, message: str) -> None:
        step = int(10 * fraction)
        if verbose and step > shown[0]:
            shown[0] = step
            print(f"  [{'#' * (3 * step):<30}] {100 * fraction:3.0f}% {message}", flush=True)

    rig = autorig.compute_rig(obj, model, progress, mode)
    reason = autorig.refusal(rig, FORCE_HINT)
    arm = autorig.apply_rig(obj, rig, force=force, force_hint=FORCE_HINT)
    warnings = autorig.rig_warnings(rig)
    if reason is not None:
        say(f"  forced: {reason}")
    for w in warnings:
        say(f"  warning: {w}")
    t_rig = time.perf_counter() - t0 - t_import
    t_export = time.perf_counter()
    export_glb(out, overwrite, objects=[arm, obj], bone_names=bone_names)
    t_export = time.perf_counter() - t_export
    info = {}
    if check:
        info = inspect_glb(out)
        if info["bones"] != 35:
            out.unlink(missing_ok=True)
            raise KirinError(f"{out} did not re-import with 35 bones; it was removed.")
    report = {"mesh": str(mesh_path), "out": str(out), "vertices": len(rig.vertices),
              "fit_residual_pct": 100 * rig.fit.residual, "confidence": rig.fit.confidence,
              "forced": reason is not None, "forced_reason": reason,
              "warnings": warnings,
              "timings_s": {"import": t_import, "rig": t_rig, "export": t_export, **rig.timings},
              "checked": bool(check), "bones": info.get("bones"), "vertex_groups": info.get("vertex_groups")}
    say(f"  fit residual {report['fit_residual_pct']:.2f} % of body length, confidence {rig.fit.confidence:.2f}; "
        f"wrote {out} in {time.perf_counter() - t0:.1f} s")
    return report


def cli_rig(args) -> int:
    report = rig_file(args.mesh, args.out, overwrite=args.overwrite, strip_rig=args.strip_rig, mode=args.mode,
                      verbose=not args.json, force=getattr(args, "force", False), check=getattr(args, "check", False),
                      bone_names=getattr(args, "bone_names", "smal"))
    if args.json:
        print(json.dumps(report, indent=1))
    return 0
