"""Reference images for the image condition (DESIGN.md §5.3): the bpy-free plan, and where the files are.

:func:`plan_images` decides, seeded and deterministic, what each image shows: the body (the template under the
category's species preset, or — for categories the shared Quaternius meshes cover — that CC0 mesh in its rest pose),
its coat colour (a per-species palette with a little jitter), the view (azimuth all round, elevation 3–35°, lens),
the light (sun direction and strength, world light) and the background (sky colour and ground colour).
``kirin_addon.render_images`` renders a plan with Cycles CPU at 224×224; :func:`image_paths` lists the images of one
category in a folder (``DIR/<category>/<category>_NNN.png``, the layout the renderer writes, with ``plan.jsonl``).
"""
from __future__ import annotations

import json
import os
import zlib
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..errors import KirinError

# The paper's 23 categories (DESIGN.md §3) — each is a preset of the shipped template.
CATEGORIES: tuple[str, ...] = ("deer", "fox", "horse", "boar", "moose", "bear", "cow", "wolf", "rabbit", "panther",
                               "leopard", "elephant", "tiger", "racoon", "cougar", "goat", "pig", "sheep", "hippo",
                               "rhino", "zebra", "cat", "dog")
# Categories the shared CC0 meshes show (alpaca is no paper category but gets its own).
MESHES: dict[str, tuple[str, ...]] = {"horse": ("horse",), "cow": ("cow",), "deer": ("deer",), "wolf": ("wolf",),
                                      "dog": ("husky", "shiba_inu"), "alpaca": ("alpaca",)}
# Coat palettes (linear-ish RGB, 0–1), a few plausible colours per category.
PALETTES: dict[str, tuple[tuple[float, float, float], ...]] = {
    "deer": ((0.55, 0.34, 0.16), (0.62, 0.42, 0.22), (0.45, 0.30, 0.18)),
    "fox": ((0.80, 0.38, 0.10), (0.70, 0.30, 0.08), (0.55, 0.52, 0.50)),
    "horse": ((0.30, 0.16, 0.07), (0.08, 0.07, 0.06), (0.80, 0.78, 0.74), (0.55, 0.36, 0.18)),
    "boar": ((0.25, 0.20, 0.16), (0.35, 0.28, 0.22)),
    "moose": ((0.22, 0.15, 0.10), (0.30, 0.22, 0.15)),
    "bear": ((0.18, 0.11, 0.06), (0.06, 0.05, 0.05), (0.85, 0.83, 0.78)),
    "cow": ((0.78, 0.74, 0.66), (0.10, 0.09, 0.09), (0.55, 0.30, 0.15)),
    "wolf": ((0.45, 0.43, 0.40), (0.60, 0.58, 0.55), (0.20, 0.19, 0.18)),
    "rabbit": ((0.72, 0.64, 0.54), (0.90, 0.90, 0.88), (0.45, 0.38, 0.30)),
    "panther": ((0.05, 0.05, 0.05), (0.10, 0.09, 0.08)),
    "leopard": ((0.80, 0.60, 0.30), (0.72, 0.55, 0.28)),
    "elephant": ((0.40, 0.40, 0.42), (0.48, 0.45, 0.44)),
    "tiger": ((0.85, 0.45, 0.10), (0.90, 0.88, 0.84)),
    "racoon": ((0.42, 0.40, 0.38), (0.50, 0.47, 0.44)),
    "cougar": ((0.70, 0.52, 0.32), (0.62, 0.46, 0.30)),
    "goat": ((0.85, 0.82, 0.76), (0.40, 0.30, 0.20), (0.15, 0.13, 0.12)),
    "pig": ((0.90, 0.68, 0.62), (0.35, 0.25, 0.22)),
    "sheep": ((0.90, 0.88, 0.82), (0.20, 0.18, 0.16)),
    "hippo": ((0.48, 0.38, 0.42), (0.40, 0.36, 0.38)),
    "rhino": ((0.45, 0.44, 0.42), (0.55, 0.52, 0.50)),
    "zebra": ((0.92, 0.92, 0.90), (0.12, 0.12, 0.12)),
    "cat": ((0.45, 0.45, 0.46), (0.85, 0.55, 0.25), (0.08, 0.08, 0.08), (0.90, 0.88, 0.85)),
    "dog": ((0.62, 0.44, 0.24), (0.55, 0.55, 0.58), (0.10, 0.09, 0.09), (0.85, 0.75, 0.55)),
    "alpaca": ((0.90, 0.84, 0.70), (0.55, 0.40, 0.28), (0.95, 0.95, 0.93)),
}
SKIES = ((0.80, 0.86, 0.95), (0.95, 0.92, 0.85), (0.70, 0.75, 0.80), (0.90, 0.90, 0.90), (0.55, 0.65, 0.80))
GROUNDS = ((0.45, 0.50, 0.30), (0.55, 0.55, 0.52), (0.60, 0.52, 0.40), (0.35, 0.40, 0.25), (0.75, 0.74, 0.70))
SIZE = 224
PLAN_FORMAT = "kirin-image-plan"
PLAN_VERSION = 1


@dataclass(frozen=True)
class ImageSpec:
    category: str
    index: int
    body: str                 # "template" or "mesh"
    species: str              # template preset name, or Quaternius species for a mesh
    coat: tuple[float, float, float]
    azimuth: float            # degrees; 0 = the animal's left side (+X), 90 = its front (−Y)
    elevation: float          # degrees
    lens: float               # mm
    sun_azimuth: float
    sun_elevation: float
    sun_strength: float
    sky: tuple[float, float, float]
    ground: tuple[float, float, float]
    world_strength: float
    size: int = SIZE

    @property
    def filename(self) -> str:
        return f"{self.category}/{self.category}_{self.index:03d}.png"


def _rng(seed: int, category: str, index: int) -> np.random.Generator:
    return np.random.default_rng([seed, zlib.crc32(category.encode()), index])


def plan_image(category: str, index: int, seed: int = 0, mesh_fraction: float = 0.5) -> ImageSpec:
    """The spec of image ``index`` of a category (deterministic in seed, category and index)."""
    if category not in PALETTES:
        raise KirinError(f"Unknown image category {category!r}; known: {', '.join(sorted(PALETTES))}.")
    r = _rng(seed, category, index)
    meshes = MESHES.get(category, ())
    use_mesh = bool(meshes) and (category == "alpaca" or r.random() < mesh_fraction)
    species = str(r.choice(meshes)) if use_mesh else category
    pal = PALETTES[category]
    base = np.asarray(pal[int(r.integers(len(pal)))])
    coat = tuple(float(c) for c in np.clip(base * r.uniform(0.85, 1.15) + r.normal(0, 0.02, 3), 0.01, 1.0))
    return ImageSpec(
        category=category, index=index, body="mesh" if use_mesh else "template", species=species, coat=coat,
        azimuth=float(r.uniform(0, 360)), elevation=float(r.uniform(3, 35)), lens=float(r.uniform(40, 70)),
        sun_azimuth=float(r.uniform(0, 360)), sun_elevation=float(r.uniform(25, 75)),
        sun_strength=float(r.uniform(2.0, 5.0)),
        sky=tuple(float(c) for c in SKIES[int(r.integers(len(SKIES)))]),
        ground=tuple(float(c) for c in GROUNDS[int(r.integers(len(GROUNDS)))]),
        world_strength=float(r.uniform(0.4, 1.0)))


def plan_images(categories: list[str] | tuple[str, ...] | None = None, per_category: int = 2,
                seed: int = 0) -> list[ImageSpec]:
    """Specs of ``per_category`` images for each category (default: the 23 paper categories)."""
    if per_category < 1:
        raise KirinError(f"--per-category must be at least 1 (got {per_category}).")
    cats = CATEGORIES if not categories else tuple(categories)
    return [plan_image(c, k, seed) for c in cats for k in range(per_category)]


def write_plan(specs: list[ImageSpec], path: str | os.PathLike) -> None:
    with open(path, "w", encoding="utf-8") as f:
        f.write(json.dumps({"format": PLAN_FORMAT, "version": PLAN_VERSION}) + "\n")
        for s in specs:
            f.write(json.dumps({**asdict(s), "file": s.filename}) + "\n")


def image_paths(folder: str | os.PathLike, category: str) -> list[Path]:
    """The reference images of one category in a folder written by ``kirin data images`` (sorted; empty if none)."""
    d = Path(folder) / category
    return sorted(d.glob(f"{category}_*.png")) if d.is_dir() else []


def default_folder() -> Path:
    """The small committed set: ``data/images/`` in the repository."""
    return Path(__file__).resolve().parents[2] / "data" / "images"


__all__ = ["CATEGORIES", "ImageSpec", "MESHES", "PALETTES", "default_folder", "image_paths", "plan_image",
           "plan_images", "write_plan"]
