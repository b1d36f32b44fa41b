"""`kirin template render`: a picture of the template under species presets, to judge it by eye.

Each preset is rendered as its own small tile (Cycles CPU, rest pose, a three-quarter view from the animal's front
left, ground and sun), the last tile shows the skeleton (35 joints as spheres, bones as cylinders) inside a see-through
body, and the tiles are composed into one labelled grid with Pillow. Written atomically; an existing picture is kept
unless ``--overwrite``.
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import bpy
import numpy as np

from kirin_core import fileio as _fileio
from kirin_core.body import model as _model
from kirin_core.body import skeleton as _sk
from kirin_core.errors import KirinError

from . import blender_io, render_utils


PRESETS = ("horse", "cow", "dog", "cat", "elephant", "rabbit", "hippo", "deer")
SKELETON_PRESET = "horse"
COLOURS = {
    "horse": (0.30, 0.16, 0.07), "cow": (0.78, 0.74, 0.66), "dog": (0.62, 0.44, 0.24), "cat": (0.45, 0.45, 0.46),
    "elephant": (0.40, 0.40, 0.42), "rabbit": (0.72, 0.64, 0.54), "hippo": (0.48, 0.38, 0.42),
    "deer": (0.55, 0.34, 0.16),
}
VIEW = (1.0, -0.5, 0.28)            # from the animal's front left, a little above (it faces −Y, its left is +X)


def _render_tile(model, preset: str | None, path: Path, size, samples: int, skeleton: bool = False) -> float:
    """Render one preset to ``path``; returns its body length in metres."""
    blender_io.empty_scene()
    scene = bpy.context.scene
    render_utils.setup_cycles(scene, *size, samples=samples)
    verts = model.shaped_vertices(preset)
    joints = model.rest_joints(vertices=verts)
    ground = float(verts[:, 2].min())
    verts = verts - [0.0, 0.0, ground]
    joints = joints - [0.0, 0.0, ground]
    length = float(_model.body_length(joints))
    obj = blender_io.mesh_object_from_arrays(preset or "template", verts, model.faces)
    colour = COLOURS.get((preset or "").lower(), (0.5, 0.4, 0.3))
    if skeleton:
        render_utils.assign_material(obj, render_utils.material("body", (0.2, 0.32, 0.5), alpha=0.3))
        render_utils.skeleton_proxies(joints, _sk.PARENTS, radius=0.006 * length, color=(0.95, 0.22, 0.02))
        view = (1.0, -0.12, 0.12)
    else:
        render_utils.assign_material(obj, render_utils.material("coat", colour, roughness=0.7))
        view = VIEW
    centre = verts.mean(0)
    g = render_utils.add_ground(40.0 * length)
    g.location = (centre[0], centre[1], 0.0)
    render_utils.add_sun()
    render_utils.frame_camera(verts, view_dir=view, margin=1.15)
    render_utils.render_to(path, overwrite=True)
    return length


def _font(size: int):
    from PIL import ImageFont
    for name in ("DejaVuSans-Bold.ttf", "/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf", "Arial Bold.ttf"):
        try:
            return ImageFont.truetype(name, size)
        except OSError:
            continue
    try:
        return ImageFont.load_default(size=size)
    except TypeError:
        return ImageFont.load_default()


def render_presets(model, out: str | Path, overwrite: bool = False, presets=PRESETS, tile=(320, 240),
                   samples: int = 16, columns: int = 3, skeleton_preset: str | None = SKELETON_PRESET,
                   verbose: bool = True) -> Path:
    """Render the grid picture; presets missing from the model are reported and left out."""
    from PIL import Image, ImageDraw

    say = print if verbose else (lambda *a, **k: None)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    _fileio.check_writable(out, overwrite)
    known = {k.lower(): k for k in model.presets}
    use = [known[p.lower()] for p in presets if p.lower() in known]
    missing = [p for p in presets if p.lower() not in known]
    if missing:
        say(f"kirin template render: the model has no preset(s) {', '.join(missing)}; they are left out.")
    if not use:
        raise KirinError("None of the requested presets exist in this body model.")
    jobs = [(p, False) for p in use]
    if skeleton_preset and skeleton_preset.lower() in known:
        jobs.append((known[skeleton_preset.lower()], True))
    t0 = time.perf_counter()
    tiles = []
    with tempfile.TemporaryDirectory(prefix="kirin_presets_") as tmp:
        for i, (preset, skel) in enumerate(jobs):
            path = Path(tmp) / f"tile_{i}.png"
            length = _render_tile(model, preset, path, tile, samples, skeleton=skel)
            label = f"{preset}: skeleton" if skel else preset
            tiles.append((Image.open(path).convert("RGB"), label, length))
            say(f"  {label:18s} body length {length:.2f} m")
        rows = -(-len(tiles) // columns)
        w, h = tile
        bar, foot = 30, 24
        sheet = Image.new("RGB", (columns * w, rows * (h + bar) + foot), (255, 255, 255))
        draw = ImageDraw.Draw(sheet)
        big, small = _font(19), _font(12)
        for k, (im, label, length) in enumerate(tiles):
            x, y = (k % columns) * w, (k // columns) * (h + bar)
            draw.text((x + 8, y + 5), label, fill=(20, 20, 20), font=big)
            sub = "35 joints, 34 bones" if label.endswith("skeleton") else f"{length:.2f} m jaw to tail base"
            draw.text((x + w - 8 - draw.textlength(sub, font=small), y + 11), sub, fill=(90, 90, 90), font=small)
            sheet.paste(im, (x, y + bar))
        caption = (f"{model.name}: {model.num_vertices} vertices, {model.num_shapes} shape directions, "
                   f"{len(model.presets)} presets; rest pose; skeleton = the 35 SMAL joints")
        draw.text((8, rows * (h + bar) + 5), caption, fill=(40, 40, 40), font=small)
        with _fileio.atomic_path(out, overwrite=overwrite) as tmp_out:
            sheet.save(tmp_out, format="PNG")
    blender_io.empty_scene()
    say(f"kirin template render: wrote {out} ({len(tiles)} tiles, {time.perf_counter() - t0:.0f} s)")
    return out


def cli_render(args) -> int:
    path = getattr(args, "model", None)
    out = Path(getattr(args, "out", "docs/template_presets.png"))
    if out.exists() and not getattr(args, "overwrite", False):
        raise KirinError(f"{out} already exists; pass --overwrite to replace it.")
    model = _model.load_body_model(path) if path else _model.load_default_model()
    render_presets(model, getattr(args, "out", "docs/template_presets.png"),
                   overwrite=bool(getattr(args, "overwrite", False)))
    return 0
