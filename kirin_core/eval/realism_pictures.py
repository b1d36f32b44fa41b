"""Pictures for the realism evaluation: gait diagrams (footfall bars per limb, Hildebrand's way) of measured clips
beside the reference pattern, and a side-view strip of one stride. Pillow only."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..fileio import atomic_path
from . import reference as ref
from .realism import ANALYSIS_FPS, LIMBS, analyse, contacts

_BAR = (40, 60, 110)
_REF = (190, 120, 60)
_ROW_H, _GAP, _LABEL_W, _PLOT_W = 11, 3, 64, 360


def _clip_contacts(clip):
    from ..motion.resample import resample
    c = resample(clip, ANALYSIS_FPS) if clip.fps < ANALYSIS_FPS else clip
    pos = c.joint_positions()
    root = pos[:, 0, :2]
    speed = np.linalg.norm(np.gradient(root, 1.0 / c.fps, axis=0), axis=-1) if len(root) > 1 else np.zeros(1)
    return contacts(pos, c.fps, clip.body_length(), speed), c.fps


def gait_diagrams(items: list[tuple[str, object, str, str]], out: str | os.PathLike, title: str = "",
                  strides: float = 2.0, overwrite: bool = True) -> Path:
    """One panel per (label, clip, gait, footfall pattern): four footfall bars over ``strides`` strides from a
    left-hind touch-down, with the reference pattern (at the gait's literature duty-factor mid-band) in orange."""
    from PIL import Image, ImageDraw
    panel_h = 2 * (4 * (_ROW_H + _GAP)) + 26
    img = Image.new("RGB", (_LABEL_W + _PLOT_W + 10, 22 + panel_h * len(items)), (255, 255, 255))
    dr = ImageDraw.Draw(img)
    dr.text((4, 4), f"gait diagrams: {title} (blue: measured; orange: reference pattern, Hildebrand)", fill=(0, 0, 0))
    for i, (label, clip, gait, pat) in enumerate(items):
        y0 = 22 + i * panel_h
        cont, fps = _clip_contacts(clip)
        m = analyse(clip)
        dr.text((4, y0), f"{label}: {m.gait}, duty {m.duty():.2f}" if m.strides else f"{label}: no strides",
                fill=(0, 0, 0))
        if m.strides:
            s = m.strides[0]
            a = int(round(s.start * fps))
            b = min(cont.shape[1], a + int(round(strides * s.period * fps)))
        else:
            a, b = 0, min(cont.shape[1], int(2 * fps))
        span = max(b - a, 1)
        for k in range(4):
            y = y0 + 14 + k * (_ROW_H + _GAP)
            dr.text((4, y - 1), LIMBS[k], fill=(60, 60, 60))
            c = cont[k, a:b]
            for run_start in np.flatnonzero(np.diff(np.concatenate([[0], c.astype(int)])) == 1):
                run_end = run_start + (np.argmin(c[run_start:]) if not c[run_start:].all() else len(c) - run_start)
                x0 = _LABEL_W + int(run_start / span * _PLOT_W)
                x1 = _LABEL_W + int(run_end / span * _PLOT_W)
                dr.rectangle([x0, y, max(x1, x0 + 1), y + _ROW_H], fill=_BAR)
        if pat in ref.FOOTFALL:
            band = ref.DUTY_FACTOR.get(gait)
            duty = 0.5 * (band.lo + band.hi) if band else 0.5
            for k in range(4):
                y = y0 + 14 + (4 + k) * (_ROW_H + _GAP) + 4
                dr.text((4, y - 1), LIMBS[k] + " ref", fill=(150, 100, 50))
                for n in range(int(np.ceil(strides)) + 1):
                    start = ref.FOOTFALL[pat][k] + n - 1
                    for lo, hi in ((start, start + duty),):
                        lo_c, hi_c = max(lo, 0.0), min(hi, strides)
                        if hi_c > lo_c:
                            dr.rectangle([_LABEL_W + int(lo_c / strides * _PLOT_W), y,
                                          _LABEL_W + int(hi_c / strides * _PLOT_W), y + _ROW_H], fill=_REF)
    with atomic_path(out, overwrite) as tmp:
        img.save(tmp, format="PNG", optimize=True)
    return Path(out)


def stride_strip(clip, out: str | os.PathLike, frames: int = 8, overwrite: bool = True) -> Path:
    """A side view (from the animal's left) of one stride: ``frames`` skeleton pictures in a row."""
    from ..motion.picture import View, contact_sheet
    m = analyse(clip)
    if m.strides:
        s = m.strides[len(m.strides) // 2]
        a = int(round(s.start * clip.fps))
        b = min(clip.num_frames, a + max(int(round(s.period * clip.fps)) + 1, 2))
    else:
        a, b = 0, clip.num_frames
    part = clip.copy(rotations=clip.rotations[a:b], root_translation=clip.root_translation[a:b])
    return contact_sheet(part, out, n=frames, overwrite=overwrite, mode="skeleton", tile=(150, 120),
                         view=View(azimuth=0.0, elevation=5.0, width=150, height=120),
                         caption=f"one stride ({m.gait}), side view")


__all__ = ["gait_diagrams", "stride_strip"]
