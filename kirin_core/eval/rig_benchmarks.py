"""`kirin eval rig`: how well auto-rigging works, on synthetic ground truth and on the real Quaternius meshes.

Synthetic: the template under random presets and bind poses, re-triangulated to another topology (Loop-subdivided
and/or quadric-decimated to 5k–200k vertices), turned into any of the 24 axis-aligned orientations plus a random yaw,
scaled and shifted. Measured: mean joint error / body length, and whether up and forward were recovered.

Real: each shared species' mesh (its rig ignored), fitted from scratch; compared with the artist's joints through the
one bone map (:mod:`kirin_core.data.quaternius`), dominant-joint agreement with the artist's skin weights by surface
area (at the joint granularity both rigs share, :data:`SHARED_GROUPS`), and cross-leg bleed. The agreement is given
twice: over all groups (``dominant_agreement_pct``), and over the groups the artist's rig has bones for
(``dominant_agreement_resolved_pct``, :func:`resolved_group_map`: the cow's rig has no ear bones and the wolf's ear
bones own almost no skin, so their artists put the ears on the head and our ear groups are compared as the head
there; for the other five rigs both are equal).
"""
from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass

import numpy as np

from ..body.model import BodyModel, body_length, load_body_model, load_default_model
from ..body.rotations import axis_angle_to_matrix, geodesic_angle
from ..body.skeleton import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS
from ..rig.autorig import rig_mesh
from ..rig.fit import FitConfig, axis_rotations
from ..rig.mesh_io import check_mesh
from ..rig.skin_groups import SHARED_GROUPS, group_weights, resolved_group_map, resolved_groups, vertex_areas
from ..rig.skin_transfer import REGION_NAMES, bleed_report, cross_leg_bleed, joint_regions

_BLEED_POSE_JOINTS = ("LLeg1", "LLeg2", "LLeg3", "RLeg1", "RLeg2", "RLeg3", "LLegBack1", "LLegBack2", "LLegBack3",
                      "RLegBack1", "RLegBack2", "RLegBack3", "Neck", "Head", "Tail1", "Tail3")


def retriangulate(vertices: np.ndarray, faces: np.ndarray, target: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Another topology with about ``target`` vertices: Loop subdivision up, quadric decimation down."""
    import fast_simplification
    import trimesh

    v, f = np.asarray(vertices, np.float64), np.asarray(faces, np.int64)
    while len(v) < target:
        v, f = trimesh.remesh.subdivide_loop(v, f, iterations=1)
    if len(v) > 1.05 * target:
        v32, f32 = fast_simplification.simplify(v.astype(np.float32), f.astype(np.int32),
                                                target_reduction=1.0 - target / len(v))
        v, f = v32.astype(np.float64), f32.astype(np.int64)
    return v, f


@dataclass
class SyntheticRow:
    case: int
    preset: str
    vertices: int
    joint_error_pct: float
    orientation_ok: bool
    residual_pct: float
    seconds: float


@dataclass
class RealRow:
    species: str
    joint_error_pct: float
    dominant_agreement_pct: float
    dominant_agreement_resolved_pct: float
    cross_leg_bleed_pct: float
    cross_leg_bleed_paper_pct: float
    leg_belly_bleed_pct: float
    tail_hind_bleed_pct: float
    residual_pct: float
    seconds: float


def synthetic_benchmark(model: BodyModel, cases: int = 12, seed: int = 0,
                        vertex_counts: tuple[int, ...] = (5_000, 20_000, 50_000, 200_000),
                        progress=None) -> list[SyntheticRow]:
    """Rig randomly posed, re-triangulated, re-oriented template instances and compare with the truth."""
    rng = np.random.default_rng(seed)
    names = sorted(model.presets)
    axes = axis_rotations()
    rows = []
    for c in range(cases):
        preset = names[rng.integers(len(names))]
        beta = model.preset(preset) + rng.normal(size=model.num_shapes) * 0.05
        rot = np.broadcast_to(np.eye(3), (NUM_JOINTS, 3, 3)).copy()
        for j in _BLEED_POSE_JOINTS:
            rot[JOINT_INDEX[j]] = axis_angle_to_matrix(rng.normal(size=3) * 0.12)
        verts, joints = model.pose(rot, beta)
        target = int(vertex_counts[c % len(vertex_counts)])
        v2, f2 = retriangulate(verts, model.faces, target, seed=c)
        A = axes[rng.integers(24)] @ axis_angle_to_matrix(np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)]))
        s = float(np.exp(rng.uniform(np.log(0.05), np.log(20.0))))
        t = rng.normal(size=3) * 3.0 * s
        mesh = check_mesh(s * v2 @ A.T + t, f2, f"synthetic case {c}")
        t0 = time.perf_counter()
        rig = rig_mesh(mesh, model)
        dt = time.perf_counter() - t0
        true_joints = s * joints @ A.T + t
        err = np.linalg.norm(rig.fit.joints - true_joints, axis=1).mean() / body_length(true_joints)
        # Up (+Z) and forward (−Y) of the rig frame must land where the truth puts them (within 30°).
        up_ok = float(geodesic_angle(rig.fit.rotation, A)) < np.radians(30.0)
        rows.append(SyntheticRow(c, preset, len(v2), 100 * float(err), bool(up_ok), 100 * rig.fit.residual, dt))
        if progress:
            progress((c + 1) / cases, f"synthetic case {c + 1}/{cases}")
    return rows


def real_benchmark(model: BodyModel, species: tuple[str, ...] | None = None, progress=None) -> list[RealRow]:
    """Rig each shared Quaternius mesh from scratch and compare with the artist's rig."""
    from ..data import quaternius

    rows = []
    species = species or quaternius.SPECIES
    regions = joint_regions()
    for i, sp in enumerate(species):
        asset = quaternius.load_asset(sp)
        mesh = check_mesh(asset.vertices, asset.faces, sp)
        t0 = time.perf_counter()
        rig = rig_mesh(mesh, model)
        dt = time.perf_counter() - t0
        bl = float(body_length(asset.joints))
        jerr = np.linalg.norm(rig.fit.joints - asset.joints, axis=1).mean() / bl
        artist = asset.joint_weights()
        covered = artist.sum(1) > 0.5
        area = vertex_areas(mesh.vertices, mesh.faces) * covered
        ours_g, theirs_g = np.argmax(group_weights(rig.weights), 1), np.argmax(group_weights(artist), 1)
        agree = ours_g == theirs_g
        merge = resolved_group_map(artist[covered], area[covered])
        agree_resolved = merge[ours_g] == merge[theirs_g]
        labels = regions[np.argmax(artist, 1)]
        paper = rig_mesh_weights_paper(rig, model)
        bleed = bleed_report(rig.weights, labels)
        rows.append(RealRow(sp, 100 * float(jerr), 100 * float((area * agree).sum() / area.sum()),
                            100 * float((area * agree_resolved).sum() / area.sum()),
                            100 * bleed["leg_leg"], 100 * cross_leg_bleed(paper, labels),
                            100 * bleed["leg_belly"], 100 * bleed["tail_hind"], 100 * rig.fit.residual, dt))
        if progress:
            progress((i + 1) / len(species), sp)
    return rows


def held_out_benchmark(species: tuple[str, ...] | None = None, progress=None) -> list[RealRow]:
    """:func:`real_benchmark` on meshes the template has never seen: for each species the template is rebuilt from
    the other six (:func:`kirin_core.data.template.build` with ``species=``, ~20 s) and that species' mesh is rigged
    with it. The shipped template is built from all seven animals — its shape space spans their meshes and its skin
    weights follow their artists — so the plain real-mesh rows are in-sample; these rows say how the auto-rig does on
    an animal it was not built from."""
    from ..data import quaternius
    from ..data.template import build

    rows = []
    species = species or quaternius.SPECIES
    for i, sp in enumerate(species):
        model, _ = build(log=lambda m: None, species=tuple(s for s in quaternius.SPECIES if s != sp))
        rows.extend(real_benchmark(model, species=(sp,)))
        if progress:
            progress((i + 1) / len(species), sp)
    return rows


def rig_mesh_weights_paper(rig, model: BodyModel) -> np.ndarray:
    """The paper's plain kNN weights for an already fitted rig (for the bleed comparison)."""
    from ..rig.skin_transfer import knn_weights
    return knn_weights(rig.vertices, rig.fit.vertices, model.weights)


def _table(rows, columns) -> str:
    head = "| " + " | ".join(columns) + " |"
    sep = "|" + "|".join("---" for _ in columns) + "|"
    body = []
    for r in rows:
        d = asdict(r)
        body.append("| " + " | ".join(f"{d[c]:.2f}" if isinstance(d[c], float) else str(d[c]) for c in columns) + " |")
    return "\n".join([head, sep, *body])


def cli_eval(args) -> int:
    """`kirin eval rig [--quick] [--json] [--model PATH] [--held-out] [--suite]`."""
    if getattr(args, "suite", False):          # the robustness suite (eval/rig_suite/) builds its own templates
        from .rig_suite.runner import cli_suite
        return cli_suite(args)
    model = load_body_model(args.model) if getattr(args, "model", None) else load_default_model()
    quick = bool(getattr(args, "quick", False))
    synth = synthetic_benchmark(model, cases=4 if quick else 24,
                                vertex_counts=(5_000, 20_000) if quick else (5_000, 20_000, 50_000, 200_000))
    real = real_benchmark(model, species=("horse", "wolf") if quick else None)
    from .rig_deformation import strain_benchmark
    strain = strain_benchmark(model, species=("horse",) if quick else None)
    held = held_out_benchmark(("horse",) if quick else None) if getattr(args, "held_out", False) else []
    summary = {
        "synthetic_mean_joint_error_pct": float(np.mean([r.joint_error_pct for r in synth])),
        "synthetic_orientation_ok_pct": 100.0 * float(np.mean([r.orientation_ok for r in synth])),
        "real_max_joint_error_pct": float(max(r.joint_error_pct for r in real)),
        "real_min_dominant_agreement_pct": float(min(r.dominant_agreement_pct for r in real)),
        "real_min_dominant_agreement_resolved_pct": float(min(r.dominant_agreement_resolved_pct for r in real)),
        "real_max_cross_leg_bleed_pct": float(max(r.cross_leg_bleed_pct for r in real)),
        "strain_max_ratio": float(max(r.ratio for r in strain)),
    }
    if held:
        summary.update({"held_out_max_joint_error_pct": float(max(r.joint_error_pct for r in held)),
                        "held_out_min_dominant_agreement_resolved_pct":
                            float(min(r.dominant_agreement_resolved_pct for r in held))})
    if getattr(args, "json", False):
        print(json.dumps({"synthetic": [asdict(r) for r in synth], "real": [asdict(r) for r in real],
                          "strain": [asdict(r) for r in strain], "held_out": [asdict(r) for r in held],
                          "summary": summary}, indent=1))
        return 0
    print("Synthetic ground truth (template presets, random bind pose, re-triangulated, re-oriented, rescaled)")
    print(_table(synth, ["case", "preset", "vertices", "joint_error_pct", "orientation_ok", "residual_pct",
                         "seconds"]))
    print()
    print("Real meshes (Quaternius, CC0; artist rigs ignored while fitting)")
    print(_table(real, ["species", "joint_error_pct", "dominant_agreement_pct", "dominant_agreement_resolved_pct",
                        "cross_leg_bleed_pct",
                        "cross_leg_bleed_paper_pct", "leg_belly_bleed_pct", "tail_hind_bleed_pct", "residual_pct",
                        "seconds"]))
    print()
    print("Deformation: 95th-percentile edge strain under the species' own clips, artist rig vs Kirin's auto-rig "
          "(target ratio ≤ 1.5)")
    print(_table(strain, ["species", "clip", "frames", "artist_p95_pct", "kirin_p95_pct", "ratio"]))
    print()
    if held:
        print("Held out: each species rigged with a template built from the other six (the rows above are in-sample)")
        print(_table(held, ["species", "joint_error_pct", "dominant_agreement_pct", "dominant_agreement_resolved_pct",
                            "cross_leg_bleed_pct", "residual_pct", "seconds"]))
        print()
    for k, v in summary.items():
        print(f"{k}: {v:.2f}")
    return 0


__all__ = ["SHARED_GROUPS", "REGION_NAMES", "cli_eval", "group_weights", "held_out_benchmark", "real_benchmark",
           "resolved_group_map", "resolved_groups", "retriangulate", "synthetic_benchmark", "vertex_areas"]
