"""Step 7 of the build: the named shape presets — the 7 species, the paper's 23 categories and SMAL's 5 families.

Those without a mesh are composed from species presets, ``size`` and proportion modes (:data:`COMPOSED`).
"""
from __future__ import annotations

import numpy as np

from ...body.model import BodyModel, body_length
from .shape_space import SIZE_UNIT
from .skeleton import JI

# Presets composed for animals without a mesh: base species (weights), withers height (m), proportion modes.
COMPOSED: dict[str, tuple[dict[str, float], float, dict[str, float]]] = {
    "fox": ({"shiba_inu": 0.6, "wolf": 0.4}, 0.40, {"tail_length": 1.6, "snout_length": 1.0, "ear_size": 1.0,
                                                    "girth": -0.8, "front_leg_length": -0.5, "hind_leg_length": -0.5}),
    "boar": ({"cow": 0.6, "husky": 0.4}, 0.90, {"front_leg_length": -1.5, "hind_leg_length": -1.5, "girth": 1.0,
                                                "snout_length": 1.5, "head_size": 1.0, "tail_length": -2.0,
                                                "ear_size": -0.5, "neck_length": -1.5}),
    "moose": ({"deer": 0.5, "horse": 0.5}, 1.90, {"head_size": 1.0, "snout_length": 1.5, "front_leg_length": 1.0,
                                                 "hind_leg_length": 0.8, "tail_length": -2.5, "ear_size": 1.0}),
    "bear": ({"husky": 0.5, "cow": 0.5}, 1.10, {"girth": 2.0, "leg_thickness": 2.0, "front_leg_length": -1.0,
                                               "hind_leg_length": -1.0, "tail_length": -3.0, "ear_size": -1.5,
                                               "head_size": 0.5, "neck_length": -1.0}),
    "rabbit": ({"shiba_inu": 0.3}, 0.22, {"ear_length": 1.3, "front_leg_length": -1.6, "leg_thickness": 1.0,
                                         "tail_length": -3.3, "tail_thickness": 1.5, "snout_length": -2.0,
                                         "body_length": -1.2, "neck_length": -1.5, "girth": 1.0, "head_size": 0.3}),
    "panther": ({"wolf": 1.0}, 0.70, {"front_leg_length": -1.2, "hind_leg_length": -1.2, "body_length": 1.0,
                                     "tail_length": 2.5, "snout_length": -2.0, "ear_size": -1.5, "head_size": 0.3,
                                     "leg_thickness": 1.0, "girth": 0.3, "tail_thickness": -1.5}),
    "elephant": ({"cow": 1.0}, 3.00, {"front_leg_length": 1.5, "hind_leg_length": 1.2, "leg_thickness": 4.0,
                                     "girth": 1.5, "ear_flap": 1.0, "trunk": 1.0, "head_size": 1.5,
                                     "tail_length": -1.0, "tail_thickness": -1.0, "neck_length": -2.0}),
    "racoon": ({"shiba_inu": 1.0}, 0.30, {"front_leg_length": -1.0, "hind_leg_length": -0.8, "girth": 0.8,
                                         "tail_length": 1.0, "snout_length": -1.0, "ear_size": -0.5}),
    "goat": ({"deer": 0.6, "alpaca": 0.4}, 0.75, {"girth": 0.5, "neck_length": -1.0, "tail_length": -1.5,
                                                 "front_leg_length": -0.5, "hind_leg_length": -0.5}),
    "pig": ({"cow": 1.0}, 0.80, {"front_leg_length": -2.0, "hind_leg_length": -2.0, "girth": 1.2,
                                "snout_length": 1.2, "neck_length": -2.0, "tail_length": -1.5, "ear_size": 0.5}),
    "sheep": ({"alpaca": 0.5, "cow": 0.5}, 0.80, {"girth": 1.5, "front_leg_length": -1.0, "hind_leg_length": -1.0,
                                                 "neck_length": -1.5, "tail_length": -1.0, "ear_size": 0.5}),
    "hippo": ({"cow": 1.0}, 1.50, {"front_leg_length": -2.5, "hind_leg_length": -2.5, "girth": 3.0,
                                  "leg_thickness": 3.0, "head_size": 1.5, "snout_length": 1.0, "tail_length": -2.5,
                                  "ear_size": -2.5, "neck_length": -2.5, "body_length": 0.5}),
    "rhino": ({"cow": 1.0}, 1.70, {"front_leg_length": -1.2, "hind_leg_length": -1.2, "girth": 1.8,
                                  "leg_thickness": 2.0, "head_size": 1.0, "snout_length": 1.0, "tail_length": -1.5,
                                  "ear_size": -1.0, "neck_length": -1.5}),
    "zebra": ({"horse": 1.0}, 1.35, {"girth": 0.3, "neck_length": -0.3}),
    "tiger": ({"wolf": 1.0}, 1.00, {"front_leg_length": -1.2, "hind_leg_length": -1.2, "body_length": 1.2,
                                   "tail_length": 2.0, "snout_length": -2.0, "ear_size": -2.0, "head_size": 0.6,
                                   "leg_thickness": 1.5, "girth": 0.8, "tail_thickness": -1.5}),
    "leopard": ({"wolf": 1.0}, 0.65, {"front_leg_length": -1.2, "hind_leg_length": -1.2, "body_length": 1.0,
                                     "tail_length": 2.5, "snout_length": -2.0, "ear_size": -1.8, "head_size": 0.3,
                                     "leg_thickness": 0.8, "girth": 0.2, "tail_thickness": -1.5}),
    "cougar": ({"wolf": 1.0}, 0.70, {"front_leg_length": -1.0, "hind_leg_length": -0.8, "body_length": 1.0,
                                    "tail_length": 2.5, "snout_length": -2.0, "ear_size": -1.5, "head_size": 0.2,
                                    "leg_thickness": 0.8, "tail_thickness": -1.5}),
    "cat": ({"husky": 0.3, "wolf": 0.2}, 0.25, {"front_leg_length": -0.8, "hind_leg_length": -0.6,
                                                "body_length": 0.6, "tail_length": 1.5, "tail_thickness": -2.5,
                                                "snout_length": -2.0, "ear_size": -0.3, "girth": -0.5,
                                                "neck_length": -2.0}),
    "dog": ({"husky": 0.4, "shiba_inu": 0.3, "wolf": 0.3}, 0.55, {}),
}
FAMILIES: dict[str, str] = {"cats": "leopard", "dogs": "dog", "horses": "horse", "cows": "cow", "hippos": "hippo"}
CATEGORIES = ("deer", "fox", "horse", "boar", "moose", "bear", "cow", "wolf", "rabbit", "panther", "leopard",
              "elephant", "tiger", "racoon", "cougar", "goat", "pig", "sheep", "hippo", "rhino", "zebra", "cat", "dog")


def withers_height(model: BodyModel, beta: np.ndarray) -> float:
    """Height of the shaped template over its lowest vertex at the withers (m)."""
    v = model.shaped_vertices(beta)
    J = model.rest_joints(vertices=v)
    near = np.abs(v[:, 1] - J[JI["spine3"], 1]) < 0.05 * body_length(J)
    return float(v[near, 2].max() - v[:, 2].min())


def presets(model: BodyModel, species_beta: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The species' β, the composed :data:`COMPOSED` animals scaled to their withers heights, SMAL's families."""
    names = model.shape_names
    size = names.index("size")
    out = {k: v.copy() for k, v in species_beta.items()}

    def scaled(beta, height):
        k = height / withers_height(model, beta)
        b = beta * k
        b[size] = k * (1 + SIZE_UNIT * beta[size]) / SIZE_UNIT - 1 / SIZE_UNIT
        return b

    mean = np.zeros(len(names))
    for name, (mix, height, modes) in COMPOSED.items():
        b = sum(w * species_beta.get(s, mean) for s, w in mix.items())
        for m, val in modes.items():
            b[names.index(m)] += val
        out[name] = scaled(b, height)
    for fam, src in FAMILIES.items():
        out[fam] = out[src].copy() if src in out else scaled(mean.copy(), 1.0)
    out["cats"] = scaled(out["leopard"] * 0.5 + out["cat"] * 0.5, 0.45)
    return out
