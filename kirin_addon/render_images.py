"""`kirin data images`: reference images for the image condition, rendered with Cycles CPU (bpy).

Each :class:`kirin_core.data.images.ImageSpec` becomes one 224×224 PNG: the template under the category's preset or a
shared Quaternius mesh (rest pose, stood on the ground), a coat material of the spec's colour, a ground plane and sky
colour, one sun from the spec's direction, a camera at the spec's azimuth/elevation/lens framing the animal. The plan
(``plan.jsonl``) is written beside the images; existing images are kept unless ``--overwrite`` (so a run resumes).
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import bpy
import numpy as np

from kirin_core.body import model as _model
from kirin_core.data import images as _images
from kirin_core.errors import KirinError

from . import blender_io, render_utils


def _body(spec, model):
    from kirin_core.data.quaternius import load_asset
    if spec.body == "mesh":
        asset = load_asset(spec.species)
        return asset.vertices, asset.faces
    verts = model.shaped_vertices(spec.species)
    verts = verts - [0.0, 0.0, float(verts[:, 2].min())]
    return verts, model.faces


def render_image(spec, path: Path, model=None, samples: int = 8, overwrite: bool = False) -> Path:
    """Render one spec to ``path`` (PNG, ``spec.size`` square)."""
    model = model or _model.load_default_model()
    blender_io.empty_scene()
    scene = bpy.context.scene
    render_utils.setup_cycles(scene, spec.size, spec.size, samples=samples)
    bg = scene.world.node_tree.nodes.get("Background")
    bg.inputs["Color"].default_value = (*spec.sky, 1.0)
    bg.inputs["Strength"].default_value = spec.world_strength
    verts, faces = _body(spec, model)
    obj = blender_io.mesh_object_from_arrays(spec.species, verts, faces)
    render_utils.assign_material(obj, render_utils.material("coat", spec.coat, roughness=0.75))
    length = float(np.ptp(verts[:, 1]))
    g = render_utils.add_ground(60.0 * length, color=spec.ground)
    centre = verts.mean(0)
    g.location = (centre[0], centre[1], 0.0)
    az, el = math.radians(spec.sun_azimuth), math.radians(spec.sun_elevation)
    render_utils.add_sun(direction=(-math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), -math.sin(el)),
                         strength=spec.sun_strength)
    a, e = math.radians(spec.azimuth), math.radians(spec.elevation)
    view = (math.cos(e) * math.cos(a), -math.cos(e) * math.sin(a), math.sin(e))
    render_utils.frame_camera(verts, view_dir=view, margin=1.15, lens=spec.lens)
    return render_utils.render_to(path, overwrite=overwrite)


def render_plan(specs, out: str | Path, samples: int = 8, overwrite: bool = False, progress: bool = True) -> list[Path]:
    """Render every spec under ``out`` (``<category>/<category>_NNN.png``), skipping files that exist."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _images.write_plan(specs, out / "plan.jsonl")
    model = _model.load_default_model()
    paths = []
    t0 = time.time()
    for k, spec in enumerate(specs):
        p = out / spec.filename
        p.parent.mkdir(parents=True, exist_ok=True)
        if p.exists() and not overwrite:
            paths.append(p)
            continue
        render_image(spec, p, model, samples=samples, overwrite=overwrite)
        paths.append(p)
        if progress:
            print(f"[{k + 1}/{len(specs)}] {p} ({time.time() - t0:.0f} s)", flush=True)
    return paths


def cli_images(args) -> int:
    specs = _images.plan_images(args.categories, args.per_category, args.seed)
    render_plan(specs, args.out, samples=args.samples, overwrite=args.overwrite)
    print(f"wrote {len(specs)} images under {args.out}")
    return 0
