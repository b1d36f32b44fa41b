"""Pictures of motion clips without Blender: a small numpy + Pillow software renderer (``kirin data render``).

A clip (our ``.npz`` or a BVH) is drawn as the shipped template skinned by linear blend skinning (the species preset
or the clip's β) or as its skeleton, from a camera at a given azimuth/elevation that follows the root horizontally
(smoothed), over a ground grid fixed in the world (so travel shows as the grid sliding by), with a soft drop shadow
and the root's path on the ground. Faces are drawn back to front (painter's algorithm) with Lambert shading at 2×
resolution and downsampled, which for the 3,944-vertex template takes ~0.1 s a frame on one core — far faster than
Cycles, and needs no bpy, so the pictures can be made anywhere. Outputs: an animated GIF, or a contact sheet (N frames
in a row, evenly spaced in time, each labelled with its time, the caption under them).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..body.skeleton import JOINT_INDEX, PARENTS
from ..errors import KirinError
from ..fileio import atomic_path
from .clip import MotionClip

COAT = {"horse": (0.55, 0.36, 0.22), "cow": (0.85, 0.82, 0.78), "deer": (0.66, 0.46, 0.28),
        "alpaca": (0.90, 0.84, 0.70), "dog": (0.55, 0.55, 0.58), "husky": (0.55, 0.55, 0.58),
        "shiba_inu": (0.80, 0.50, 0.25), "wolf": (0.50, 0.47, 0.42)}
DEFAULT_COAT = (0.62, 0.52, 0.42)
_SKY = (236, 240, 244)
_GROUND = (214, 210, 200)
_GRID = (180, 176, 166)
_SHADOW = (168, 164, 154)
_PATH = (200, 70, 60)


@dataclass
class View:
    azimuth: float = 35.0      # degrees; 0 looks at the animal's left side (+X), 90 from its front (−Y)
    elevation: float = 18.0    # degrees above the horizon
    width: int = 320
    height: int = 240
    extent: float | None = None  # metres across the image width (default: 2.6 body lengths)


def _basis(view: View) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    az, el = np.deg2rad(view.azimuth), np.deg2rad(view.elevation)
    # direction from the scene towards the camera
    to_cam = np.array([np.cos(el) * np.cos(az), -np.cos(el) * np.sin(az), np.sin(el)])
    right = np.cross(np.array([0.0, 0.0, 1.0]), to_cam)
    right /= np.linalg.norm(right)
    up = np.cross(to_cam, right)
    return right, up, to_cam


def template_motion(clip: MotionClip, preset: str | None = None, model=None) -> tuple[np.ndarray, np.ndarray,
                                                                                      np.ndarray]:
    """Skinned template vertices (T, V, 3), faces and joints (T, 35, 3) for a clip: the clip's β when it has one,
    else ``preset`` (default: the clip's category when it names a preset, else "dog"); the root path is scaled by
    the leg-length ratio of template to clip skeleton and the whole clip is stood on the ground."""
    from ..body.model import load_default_model
    from .retarget import leg_length_ratio
    import numpy as _np
    model = model or load_default_model()
    if clip.beta is not None and clip.beta.shape[0] == model.num_shapes and preset is None:
        beta = clip.beta
    else:
        name = preset or (clip.category if clip.category in model.presets else "dog")
        beta = model.preset(name)
    rest = model.rest_joints(beta)
    s = leg_length_ratio(rest, clip.rest_joints, _np.arange(35))
    verts, joints = model.pose(clip.rotation_matrices(), beta, s * clip.root_translation)
    dz = -verts[..., 2].min()
    verts[..., 2] += dz
    joints[..., 2] += dz
    return verts, model.faces, joints


def _camera_centres(root: np.ndarray, fps: float) -> np.ndarray:
    """Horizontal camera targets following the root, smoothed over ~1 s (so gait bob does not shake the view)."""
    k = max(1, int(round(fps)))
    pad = np.pad(root[:, :2], ((k, k), (0, 0)), mode="edge")
    ker = np.ones(2 * k + 1) / (2 * k + 1)
    sm = np.stack([np.convolve(pad[:, c], ker, mode="valid") for c in range(2)], axis=1)
    return sm


class Renderer:
    def __init__(self, view: View, body_length: float, supersample: int = 2):
        self.view, self.ss = view, supersample
        self.right, self.up, self.to_cam = _basis(view)
        self.extent = view.extent or 2.6 * body_length
        self.scale = view.width * supersample / self.extent
        self.bl = body_length
        light = np.array([0.4, -0.5, 0.8])
        self.light = light / np.linalg.norm(light)

    def project(self, p: np.ndarray, centre: np.ndarray) -> np.ndarray:
        """(..., 3) world points → (..., 2) pixel coordinates (2× image) around a centre point."""
        d = p - centre
        w, h = self.view.width * self.ss, self.view.height * self.ss
        x = w / 2 + self.scale * (d @ self.right)
        y = h * 0.62 - self.scale * (d @ self.up)
        return np.stack([x, y], axis=-1)

    def frame(self, centre: np.ndarray, verts: np.ndarray | None = None, faces: np.ndarray | None = None,
              joints: np.ndarray | None = None, colour=DEFAULT_COAT, path: np.ndarray | None = None):
        from PIL import Image, ImageDraw
        w, h = self.view.width * self.ss, self.view.height * self.ss
        img = Image.new("RGB", (w, h), _SKY)
        dr = ImageDraw.Draw(img)
        c3 = np.array([centre[0], centre[1], 0.0])
        # ground: a big quad, then grid lines fixed in the world
        half = self.extent * 1.6
        quad = np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]]) + c3
        dr.polygon([tuple(q) for q in self.project(quad, c3)], fill=_GROUND)
        step = _grid_step(self.bl)
        g0 = np.floor((c3[:2] - half) / step) * step
        for k in range(int(2 * half / step) + 2):
            for axis in (0, 1):
                a = np.array([g0[0], g0[1], 0.0])
                b = a.copy()
                a[axis] = b[axis] = g0[axis] + k * step
                b[1 - axis] += 2 * half + step
                pa, pb = self.project(np.stack([a, b]), c3)
                dr.line([tuple(pa), tuple(pb)], fill=_GRID, width=self.ss)
        if path is not None and len(path) > 1:
            pp = self.project(np.column_stack([path[:, :2], np.zeros(len(path))]), c3)
            dr.line([tuple(q) for q in pp], fill=_PATH, width=2 * self.ss)
        if verts is not None:
            self._mesh(dr, verts, faces, c3, colour)
        if joints is not None:
            self._skeleton(dr, joints, c3, verts is None)
        return img.resize((self.view.width, self.view.height), Image.LANCZOS)

    def _mesh(self, dr, verts, faces, c3, colour):
        # shadow: vertices dropped straight onto the ground
        flat = verts.copy()
        flat[:, 2] = 0.0
        sp = self.project(flat, c3)
        tri = sp[faces]
        for t in tri[:: 1]:
            dr.polygon([tuple(t[0]), tuple(t[1]), tuple(t[2])], fill=_SHADOW)
        p2 = self.project(verts, c3)
        v = verts[faces]
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        facing = n @ self.to_cam
        # the template's winding may be either way: shade two-sided, cull nothing, sort by depth
        depth = v.mean(1) @ self.to_cam
        lam = np.abs(n @ self.light)
        shade = 0.35 + 0.65 * lam
        base = np.asarray(colour) * 255
        cols = np.clip(shade[:, None] * base[None], 0, 255).astype(int)
        order = np.argsort(depth)
        tri = p2[faces]
        del facing
        for f in order:
            t = tri[f]
            c = tuple(cols[f])
            dr.polygon([tuple(t[0]), tuple(t[1]), tuple(t[2])], fill=c, outline=c)

    def _skeleton(self, dr, joints, c3, alone: bool):
        p = self.project(joints, c3)
        depth = joints @ self.to_cam
        wid = (3 if alone else 2) * self.ss
        bones = sorted(range(1, 35), key=lambda j: depth[j] + depth[PARENTS[j]])
        for j in bones:
            a, b = p[PARENTS[j]], p[j]
            name_side = _side(j)
            col = {"L": (40, 110, 200), "R": (200, 80, 40)}.get(name_side, (40, 40, 40))
            dr.line([tuple(a), tuple(b)], fill=col, width=wid)
        r = (2.5 if alone else 1.5) * self.ss
        for j in range(35):
            x, y = p[j]
            dr.ellipse([x - r, y - r, x + r, y + r], fill=(20, 20, 20))


def _side(j: int) -> str:
    from ..body.skeleton import JOINT_NAMES
    n = JOINT_NAMES[j]
    if n.startswith("L") and n != "Leg":
        return "L" if n[1:2].isupper() or n.startswith("LLeg") or n.startswith("LFoot") or n == "LEar" else ""
    if n.startswith("R"):
        return "R"
    return ""


def _grid_step(bl: float) -> float:
    for s in (0.1, 0.25, 0.5, 1.0, 2.0):
        if s >= 0.3 * bl:
            return s
    return 2.0


def load_any_clip(path: str | os.PathLike) -> MotionClip:
    """A MotionClip from our ``.npz`` or a BVH with Kirin's joint names."""
    p = Path(path)
    if not p.is_file():
        raise KirinError(f"The clip file {p} does not exist.")
    if p.suffix.lower() == ".bvh":
        from .bvh import import_bvh
        return import_bvh(p)
    from .clip import load_clip
    return load_clip(p)


def render_frames(clip: MotionClip, frames: np.ndarray, mode: str = "mesh", preset: str | None = None,
                  view: View | None = None, colour=None, show_path: bool = True) -> list:
    """PIL images of the given frame indices."""
    if mode not in ("mesh", "skeleton", "both"):
        raise KirinError(f"Unknown render mode {mode!r}; use mesh, skeleton or both.")
    view = view or View()
    if mode == "skeleton":
        joints = clip.joint_positions()
        verts = faces = None
        bl = clip.body_length()
        colour = colour or DEFAULT_COAT
    else:
        verts, faces, joints = template_motion(clip, preset)
        from ..body.model import body_length
        bl = float(body_length(joints[0]))
        key = preset or clip.category or ""
        if colour is None:
            colour = next((v for k, v in COAT.items() if k in (clip.name + " " + key).lower()), DEFAULT_COAT)
    root = joints[:, JOINT_INDEX["root"]]
    centres = _camera_centres(root, clip.fps)
    r = Renderer(view, bl)
    out = []
    for t in frames:
        out.append(r.frame(centres[t], None if verts is None else verts[t], faces,
                           joints[t] if mode != "mesh" else None, colour,
                           root[: t + 1] if show_path else None))
    return out


def render_gif(clip: MotionClip, out: str | os.PathLike, fps: float = 10.0, overwrite: bool = False,
               max_seconds: float | None = 6.0, **kw) -> Path:
    """An animated GIF of the clip at ``fps`` (frames taken from the clip at that rate)."""
    n = clip.num_frames if max_seconds is None else min(clip.num_frames, int(max_seconds * clip.fps) + 1)
    idx = np.unique(np.round(np.arange(0, n, clip.fps / fps)).astype(int).clip(0, n - 1))
    imgs = render_frames(clip, idx, **kw)
    pal = [im.convert("P", palette=1, colors=128) for im in imgs]      # 1 = Image.ADAPTIVE
    with atomic_path(out, overwrite) as tmp:
        pal[0].save(tmp, format="GIF", save_all=True, append_images=pal[1:], duration=int(round(1000 / fps)), loop=0,
                    optimize=True)
    return Path(out)


def contact_sheet(clip: MotionClip, out: str | os.PathLike, n: int = 8, overwrite: bool = False,
                  tile: tuple[int, int] = (200, 160), caption: str | None = None, **kw) -> Path:
    """N frames evenly spaced over the clip in a row, each labelled with its time, the caption underneath."""
    from PIL import Image, ImageDraw
    if n < 1:
        raise KirinError("A contact sheet needs at least one frame.")
    idx = np.unique(np.linspace(0, clip.num_frames - 1, n).round().astype(int))
    view = kw.pop("view", None) or View(width=tile[0], height=tile[1])
    imgs = render_frames(clip, idx, view=view, **kw)
    label_h = 18
    sheet = Image.new("RGB", (tile[0] * len(imgs), tile[1] + label_h), (255, 255, 255))
    dr = ImageDraw.Draw(sheet)
    for k, (t, im) in enumerate(zip(idx, imgs)):
        sheet.paste(im, (k * tile[0], 0))
        ImageDraw.Draw(sheet).text((k * tile[0] + 4, 3), f"{t / clip.fps:.1f} s", fill=(30, 30, 30))
    text = caption if caption is not None else (clip.captions[1] if len(clip.captions) > 1 else
                                                 (clip.captions[0] if clip.captions else clip.name))
    dr.text((4, tile[1] + 3), f"{clip.name}: {text}"[:200], fill=(20, 20, 20))
    with atomic_path(out, overwrite) as tmp:
        sheet.save(tmp, format="PNG", optimize=True)
    return Path(out)


def cli_render(args) -> int:
    """``kirin data render CLIP --out FILE.gif|FILE.png``; CLIP is a clip .npz, a BVH, or ``quaternius:SPECIES:CLIP``."""
    src = str(args.clip)
    if src.startswith("quaternius:"):
        parts = src.split(":")
        if len(parts) != 3:
            raise KirinError("Name a Quaternius clip as quaternius:SPECIES:CLIP, e.g. quaternius:horse:Gallop.")
        from ..data.quaternius_clips import quaternius_clips
        clip = next(quaternius_clips(parts[1], clips=[parts[2]], skeleton="template"), None)
        if clip is None:
            raise KirinError(f"The {parts[1]} asset has no clip {parts[2]!r}.")
    else:
        clip = load_any_clip(src)
    w, h = (int(v) for v in str(args.size).lower().split("x"))
    view = View(azimuth=args.azimuth, elevation=args.elevation, width=w, height=h)
    out = Path(args.out)
    kw = dict(mode=args.mode, preset=args.preset)
    if out.suffix.lower() == ".gif":
        render_gif(clip, out, fps=args.fps, overwrite=args.overwrite, view=view, max_seconds=args.seconds, **kw)
    elif out.suffix.lower() == ".png":
        contact_sheet(clip, out, n=args.frames, overwrite=args.overwrite, tile=(w, h), view=view, **kw)
    else:
        raise KirinError(f"The output {out} must end in .gif (animation) or .png (contact sheet).")
    print(f"wrote {out}")
    return 0


__all__ = ["View", "contact_sheet", "load_any_clip", "render_frames", "render_gif", "template_motion"]
