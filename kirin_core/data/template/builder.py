"""The build of the shipped template from the shared Quaternius assets, step by step (deterministic).

:func:`build` = :func:`base_template` (canonical skeleton, base mesh, procedural weights) → :func:`register_species`
(the base on each species) → :func:`assemble` (artist-informed weights, mean shape, shape space, regressor,
keypoints, presets). The steps are public so that experiments (``scripts/artist_consensus.py``) reuse them.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ...body.model import BodyModel, body_length
from ...body.skeleton import NUM_JOINTS
from ...errors import KirinError
from .. import quaternius as qz
from .base_mesh import base_mesh
from .geometry import MIRROR_X, symmetrise
from .presets import presets
from .regressor import joint_regressor, keypoints
from .registration import register
from .shape_space import MODES, SIZE_UNIT, SPECIES_DIRS, proportion_modes, species_directions
from .skeleton import JI, canonical_skeleton, leaf_tails, mirror_joints
from .weights import artist_informed_weights, procedural_weights

Log = Callable[[str], None]


@dataclass
class BaseTemplate:
    """The canonical skeleton (unit body length) and the labelled base mesh around it, with procedural weights."""
    joints: np.ndarray        # (35, 3) canonical rest joints
    offsets: np.ndarray       # (35, 3) leaf-bone offsets
    radii: np.ndarray         # (35,) bone radii
    vertices: np.ndarray      # (V, 3)
    faces: np.ndarray         # (F, 3)
    mirror: np.ndarray        # (V,) each vertex's mirror image
    label: np.ndarray         # (V,) body part of each vertex (skeleton.PARTS)
    tails: np.ndarray         # (35, 3) bone tails
    weights: np.ndarray       # (V, 35) procedural LBS weights


def base_template(assets: list[qz.QuaterniusAsset], log: Log = print) -> BaseTemplate:
    """Steps 1–3: canonical skeleton and radii, the procedural base mesh, its procedural weights."""
    log("canonical skeleton and radii …")
    Jc, off, r = canonical_skeleton(assets)
    log("procedural base mesh (surface nets) …")
    X0, F, mirror, label, Tc = base_mesh(Jc, off, r)
    W = procedural_weights(X0, F, label, Jc, Tc, mirror)
    log(f"  {len(X0)} vertices, {len(F)} faces")
    return BaseTemplate(Jc, off, r, X0, F, mirror, label, Tc, W)


def register_species(base: BaseTemplate, assets: list[qz.QuaterniusAsset],
                     log: Log = print) -> list[tuple[np.ndarray, np.ndarray]]:
    """Step 4: the base registered onto each species in place (metres), with that species' joints."""
    out = []
    for a in assets:
        log(f"registering {a.species} …")
        out.append(register(base.vertices, base.faces, base.weights, base.joints, base.tails, a, base.offsets))
    return out


def assemble(base: BaseTemplate, registered: list[tuple[np.ndarray, np.ndarray]],
             assets: list[qz.QuaterniusAsset], log: Log = print) -> tuple[BodyModel, dict]:
    """Steps 3–7 from the registrations: artist-informed weights, the mean shape, the shape space, the regressor,
    the keypoints and the presets."""
    F, mirror, label, off = base.faces, base.mirror, base.label, base.offsets
    regs, joints, in_place = [], [], []
    for X, Js in registered:
        in_place.append(X)
        X = symmetrise(X, mirror)
        shift = np.array([0.0, Js[JI["root"], 1], 0.0])
        regs.append(X - shift)
        joints.append(mirror_joints(Js - shift))
    regs = np.stack(regs)
    log("skin weights following the artists' segmentation …")
    W = artist_informed_weights(base.weights, F, label, mirror, in_place, assets)
    vt = regs.mean(0)
    Jt = mirror_joints(np.mean(joints, axis=0))
    bl = float(body_length(Jt))
    Tt = leaf_tails(Jt, bl, {j: off[j] for j in range(NUM_JOINTS)})
    pcs, betas = species_directions(regs, vt)
    modes = proportion_modes(vt, W, Jt, Tt, label)
    dirs = [pcs[k] for k in range(SPECIES_DIRS)] + [SIZE_UNIT * vt] + [modes[m] for m in MODES]
    names = [f"species_pc{k + 1}" for k in range(SPECIES_DIRS)] + ["size"] + list(MODES)
    shapedirs = np.stack(dirs, axis=-1)
    shapedirs = 0.5 * (shapedirs + shapedirs[mirror] * MIRROR_X[None, :, None])
    nz = np.zeros(len(names))
    species_beta = {a.species: np.concatenate([betas[i], nz[SPECIES_DIRS:]]) for i, a in enumerate(assets)}
    R = joint_regressor(vt, label, Jt, mirror)
    model = BodyModel(v_template=vt, faces=F, weights=W, J_regressor=R, shapedirs=shapedirs, shape_names=names,
                      name="Kirin quadruped template",
                      source="built by kirin_core.data.template from the CC0 Quaternius animals + procedural geometry",
                      licence="CC0-1.0 (source meshes: Quaternius, CC0 1.0; build code: the project's licence)")
    model.keypoints = keypoints(vt, label, Jt)
    model.presets = presets(model, species_beta)
    info = {"vertices": len(vt), "faces": len(F), "shapes": len(names),
            "registration_fit": {a.species: None for a in assets}}
    return model, info


def build(log: Log = print, species: tuple[str, ...] | None = None) -> tuple[BodyModel, dict]:
    """Build the template from the shared Quaternius assets (deterministic); ``species`` (default all) picks which,
    e.g. all but one for the auto-rig's held-out evaluation (:func:`kirin_core.eval.rig_benchmarks.held_out_benchmark`).
    A preset composed from a species left out uses the mean shape in its place."""
    assets = [qz.load_asset(s) for s in (species or qz.SPECIES)]
    if len(assets) < 3:
        raise KirinError("The template needs at least three of the shared species.")
    base = base_template(assets, log)
    return assemble(base, register_species(base, assets, log), assets, log)
