"""`kirin eval rig --suite`: the auto-rig's robustness suite (issue 18 §1), measured on licence-clean meshes only.

Every case is generated here, procedurally and deterministically, from the seven shared CC0 Quaternius meshes
(:func:`kirin_core.data.quaternius.load_asset`), and every quadruped case is rigged with a template that was **not**
built from the species under test (:func:`loo_template`: :func:`kirin_core.data.template.build` on the other six,
~20 s, cached in memory for the run and optionally on disk under ``.cache/`` — never committed). The landmarks are the
artist rig's 35 joints (``asset.joints``, through the one bone map), carried through the same perturbation.

Cases (one function each, :data:`CASES` in the order of the report):

- ``loo``: the plain mesh (leave-one-species-out);
- added geometry, merged into the mesh as extra triangles and placed from the artist rig of that asset:
  ``antlers`` (branching tapered tubes from the crown), ``horns``, ``tusks``, ``long_ears``, ``mane`` (a fin along
  the top of the neck), ``saddle`` (a slab on the back and a girth strap around the torso);
- rest poses from the animal's own clips, the asset's mesh skinned with its own artist skin
  (:func:`kirin_core.body.skinning.linear_blend_skinning`) at one frame of its own animation, the landmarks posed by
  the same frame (:mod:`kirin_core.data.quaternius_clips`): ``pose_gallop`` (the most extended frame of Gallop),
  ``pose_grazing`` (Eating, the mouth lowest), ``pose_lying`` (the last frame of Death; the files have no sit clip),
  ``pose_head_turned`` (the frame of the standing clips with the head turned farthest sideways);
- ``rotation_scale``: any axis, any angle, and a body length from 1 cm to 100 m (three per species, one per decade
  band), landmarks transformed the same way;
- ``subdivided_70k`` / ``subdivided_270k``: Loop-subdivided (smoothed) to ~60–80k and ~250–280k vertices the way
  image-to-3D meshes come (the 270k case on two species only, to keep the suite to minutes);
- ``base_plate`` (a slab under the paws), ``ground_patch`` (a large, slightly uneven sheet under the paws);
- ``two_copies`` (the animal and a displaced copy), ``two_species`` (the animal and a smaller other species beside it):
  expected refused or the largest rigged — the row says what happened;
- non-quadrupeds that must be refused: ``biped`` (capsule body, two legs, two arms, head), ``bird`` (body, wings, two
  thin legs, beak), ``sphere``.

Measured per case (:class:`SuiteRow`): orientation right (the fitted skeleton's up and forward within 30° of the
artist skeleton's, :func:`body_frame` — the synthetic benchmark's 30° rule on the body's own axes, so a posed body
counts by its own trunk), joint error % of body length, dominant-joint agreement with the artist's skin (cases whose
vertices map 1:1 or by nearest vertex to the asset's; over the animal's own vertices, area-weighted, groups as in
:func:`~kirin_core.eval.rig_benchmarks.resolved_group_map`), cross-leg bleed (% of the animal's vertices), time,
confidence, and refused: what the entry points refuse (:func:`refusal_reason`: the fit's confidence below
:data:`REFUSE_CONFIDENCE` or its "does not look like a quadruped"), or an error raised.

The package, by job: building the cases — :mod:`.assets` (the case type, the loaded species), :mod:`.shapes`
(procedural geometry), :mod:`.added_geometry`, :mod:`.posed`, :mod:`.transformed`, :mod:`.scenes` (the generators)
and :mod:`.cases` (their registry, :func:`generate_cases`); :mod:`.templates` (the leave-one-species-out templates);
:mod:`.scoring` (:func:`evaluate_case`, :class:`SuiteRow`); :mod:`.reporting` (summaries, markdown, JSON);
:mod:`.runner` (:func:`run_suite`, :func:`cli_suite`). The public names are re-exported here.
"""
from __future__ import annotations

from ...rig.verdict import REFUSE_CONFIDENCE
from .assets import Case
from .cases import CASES, NON_QUADRUPEDS, generate_cases, non_quadruped_cases
from .posed import posed_asset
from .reporting import format_markdown, summarise, to_json
from .runner import cli_suite, run_suite
from .scoring import SuiteRow, body_frame, evaluate_case
from .templates import loo_template, template_without

__all__ = ["CASES", "Case", "NON_QUADRUPEDS", "REFUSE_CONFIDENCE", "SuiteRow", "body_frame", "cli_suite",
           "evaluate_case", "format_markdown", "generate_cases", "loo_template", "non_quadruped_cases",
           "posed_asset", "run_suite", "summarise", "template_without", "to_json"]
