"""Builder of the shipped licence-clean template ``models/kirin_quadruped.npz`` (DESIGN.md §3), and its evaluation.

One module per job: :mod:`.skeleton` (step 1), :mod:`.base_mesh` on :mod:`.geometry` (2), :mod:`.weights` (3),
:mod:`.registration` (4), :mod:`.shape_space` (5), :mod:`.regressor` (6, keypoints), :mod:`.presets` (7),
:mod:`.builder` (the steps in order), :mod:`.evaluation` (the Chamfer table) and :mod:`.cli`.

Run ``kirin template build [--out PATH] [--overwrite]`` (or ``python -m kirin_core.data.template``); it is
deterministic and takes well under a minute. Method:

1. **Canonical skeleton**: the seven CC0 Quaternius species (:mod:`kirin_core.data.quaternius`) give our 35 rest joints
   through the one bone map; they are normalised to unit body length, averaged and made exactly left/right symmetric.
2. **Procedural base mesh**: an implicit surface — a smooth union of round cones along the canonical bones (radii
   measured on the species meshes: the median distance of each bone's skinned vertices to the bone), flattened
   ellipsoidal ears — polygonised by naive *surface nets* on an x-symmetric grid (≈4k vertices, even, watertight),
   Taubin-smoothed and made exactly mirror-symmetric. Every vertex knows its body part (the primitive it belongs to).
3. **LBS weights** on the base: inverse-distance (power 6) to the bone segments, restricted per body part (a leg can only
   take its own chain and the spine joint it hangs from, torso vertices only take the leg of their side), Laplacian
   smoothed, pruned below 1e-3, and only the dominant leg chain kept per vertex (no cross-leg bleeding).
4. **Registration** onto each species: a skeleton-driven warp (each vertex follows its bones from the canonical to the
   species skeleton, cross-sections scaled by the body-length ratio), then non-rigid ICP (bidirectional closest points
   with normal compatibility, uniform-Laplacian regularisation towards the warped shape with a decreasing stiffness,
   one sparse factorisation per iteration), then mirror-symmetrised. This puts all seven species in correspondence.
5. **Shape space**: ``v_template`` = the mean of the registered species; 6 PCA directions of the species (unit-variance
   β, every species reproduced exactly), ``size`` (+10 % per unit, scaling about the ground point under the root), and
   eleven named proportion modes built by skeleton-driven deformations of the template (front/hind leg length, body
   length, neck length, head size, snout length, tail length, girth, ear size, leg thickness, tail thickness) and
   three target modes that reach a shape at 1 (``ear_length``: a rabbit's ear, ``ear_flap``: an elephant's ear,
   ``trunk``). The ears are refined twice in the base mesh so that these have vertices to work with.
6. **J_regressor**: each joint is a non-negative weighted mean of vertices that surround it (the nearest one of the
   allowed body parts in each of 26 direction cones) that reproduces the template joint (NNLS with a pull towards
   uniform weights), so joints move with shape.
7. **Keypoints** as vertex sets and **presets**: the 7 species, the paper's 23 categories and SMAL's 5 families; those
   without a mesh are composed from species presets, ``size`` and proportion modes (see :data:`.presets.COMPOSED`).
"""
from __future__ import annotations

from .builder import BaseTemplate, assemble, base_template, build, register_species
from .cli import cli_build, cli_eval, main
from .evaluation import chamfer_after_similarity, evaluate, format_table, similarity
from .geometry import sample_surface, surface_nets
from .presets import CATEGORIES, COMPOSED, FAMILIES
from .regressor import KEYPOINTS
from .shape_space import MODES, SIZE_UNIT, SPECIES_DIRS
from .skeleton import mirror_joints, skeleton_warp
from .weights import artist_informed_weights, artist_votes, vote_consensus

__all__ = ["BaseTemplate", "CATEGORIES", "COMPOSED", "FAMILIES", "KEYPOINTS", "MODES", "SIZE_UNIT", "SPECIES_DIRS",
           "artist_informed_weights", "artist_votes", "assemble", "base_template", "build", "chamfer_after_similarity",
           "cli_build", "cli_eval", "evaluate", "format_table", "main", "mirror_joints", "register_species",
           "sample_surface", "similarity", "skeleton_warp", "surface_nets", "vote_consensus"]
