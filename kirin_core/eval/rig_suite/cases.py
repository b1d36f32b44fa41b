"""The suite's cases in report order: every generator by name (:data:`CASES`), the report families, the
non-quadrupeds, the quick subset, and :func:`generate_cases`, the one way to build a species' cases."""
from __future__ import annotations

from typing import Callable

import numpy as np

from ...errors import KirinError
from .added_geometry import case_antlers, case_horns, case_long_ears, case_mane, case_saddle, case_tusks
from .assets import Case, _Asset, _asset, _case
from .posed import case_pose_gallop, case_pose_grazing, case_pose_head_turned, case_pose_lying
from .scenes import case_base_plate, case_ground_patch, case_two_copies, case_two_species
from .shapes import biped_mesh, bird_mesh, sphere_mesh
from .transformed import case_rotation_scale, case_subdivided_70k, case_subdivided_270k


def case_loo(a: _Asset) -> list[Case]:
    """The plain mesh, rigged with a template built without its species."""
    return [_case(a, "loo", a.vertices, a.faces, np.arange(len(a.vertices)))]


NON_QUADRUPEDS: dict[str, Callable[[], tuple[np.ndarray, np.ndarray]]] = {
    "biped": biped_mesh, "bird": bird_mesh, "sphere": sphere_mesh}


def non_quadruped_cases(names: tuple[str, ...] | None = None) -> list[Case]:
    out = []
    for n in names or tuple(NON_QUADRUPEDS):
        v, f = NON_QUADRUPEDS[n]()
        out.append(Case(n, n, n, v, f, landmarks=None, expect="refuse"))
    return out


# The cases of one species, in report order: group name → generator.
CASES: dict[str, Callable[[_Asset], list[Case]]] = {
    "loo": case_loo,
    "antlers": case_antlers, "horns": case_horns, "tusks": case_tusks, "long_ears": case_long_ears,
    "mane": case_mane, "saddle": case_saddle,
    "pose_gallop": case_pose_gallop, "pose_grazing": case_pose_grazing, "pose_lying": case_pose_lying,
    "pose_head_turned": case_pose_head_turned,
    "rotation_scale": case_rotation_scale,
    "subdivided_70k": case_subdivided_70k, "subdivided_270k": case_subdivided_270k,
    "base_plate": case_base_plate, "ground_patch": case_ground_patch,
    "two_copies": case_two_copies, "two_species": case_two_species,
}


FAMILY = {"loo": "leave-one-species-out", **{k: "added geometry" for k in ("antlers", "horns", "tusks", "long_ears",
                                                                             "mane", "saddle")},
          **{k: "rest pose" for k in ("pose_gallop", "pose_grazing", "pose_sitting", "pose_lying",
                                      "pose_head_turned")},
          "rotation_scale": "orientation & scale", "subdivided_70k": "high-poly", "subdivided_270k": "high-poly",
          "base_plate": "ground", "ground_patch": "ground", "two_copies": "two meshes", "two_species": "two meshes",
          **{k: "non-quadruped" for k in NON_QUADRUPEDS}}


QUICK_SPECIES = ("horse",)
QUICK_CASES = ("loo", "antlers", "rotation_scale", "pose_gallop", "base_plate")
QUICK_NON_QUADRUPEDS = ("sphere",)


def generate_cases(species: str, names: tuple[str, ...] | None = None, quick: bool = False) -> list[Case]:
    """The suite's cases for one species (all of :data:`CASES`, or those named); deterministic. ``quick`` keeps one
    rotation case."""
    a = _asset(species)
    out = []
    for n in names or tuple(CASES):
        if n not in CASES:
            raise KirinError(f"Unknown suite case {n!r}; known: {', '.join(CASES)}.")
        out.extend(case_rotation_scale(a, count=1) if quick and n == "rotation_scale" else CASES[n](a))
    return out
