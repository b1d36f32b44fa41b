"""Rigging one case and measuring it (:func:`evaluate_case` → :class:`SuiteRow`): orientation of the body's own
frame, joint error, dominant-joint agreement with the artist's skin, cross-leg bleed, the floor under a walk, and
the refusal rule the entry points apply."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ...body.model import BodyModel
from ...body.skeleton import JOINT_INDEX as JI
from ...errors import KirinError
from ...rig.autorig import rig_mesh
from ...rig.mesh_io import check_mesh
from ...rig.skin_groups import group_weights, resolved_group_map, vertex_areas
from ...rig.skin_transfer import bleed_report, joint_regions
from ...rig.verdict import unusable_reason   # the one refusal rule (issue 18 §3, DESIGN.md §12)
from .assets import Case, _asset


def refusal_reason(rig) -> str | None:
    """Why the entry points would refuse this rig (None: usable): :func:`kirin_core.rig.verdict.unusable_reason`."""
    return unusable_reason(rig)


FLOOR_SECONDS = 10.0        # the walk each rigged case is animated with for the floor measure (issue 18 §4)


def floor_contact(rig, case: "Case") -> tuple[float, float]:
    """How the rigged case keeps to its floor under a 10-s synthesised walk foot-locked on its own skeleton: the
    median and the worst (most negative) height of the deformed animal's lowest point above the floor it stood on,
    % of its height (the floor: the lowest of the animal's own vertices along the rig's up; added geometry such as a
    base plate is not the animal)."""
    from ...data.synth.engine import synthesize
    from ...data.synth.program import Segment
    from ...motion.retarget import clip_onto_skeleton
    up = rig.placement[:3, 2] / np.linalg.norm(rig.placement[:3, 2])
    own = case.source >= 0 if case.source is not None else np.ones(len(case.vertices), bool)
    h = np.asarray(case.vertices, np.float64)[own] @ up
    floor, height = float(h.min()), float(np.ptp(h))
    clip = synthesize([Segment("walk", FLOOR_SECONDS, speed=0.5)], rig.rest_joints, category="dog", seed=0).clip
    rot, root = clip_onto_skeleton(clip, rig.rest_joints, lock=True)
    low = (rig.animate(rot[::4], root[::4])[:, own] @ up).min(axis=1)
    rel = 100 * (low - floor) / max(height, 1e-12)
    return float(np.median(rel)), float(rel.min())


ORIENTATION_TOLERANCE_DEG = 30.0


@dataclass
class SuiteRow:
    species: str
    perturbation: str
    case: str
    template: str               # which species the template was built without
    vertices: int
    expect: str
    refused: bool
    confidence: float
    orientation_ok: bool | None
    up_error_deg: float
    forward_error_deg: float
    joint_error_pct: float
    agreement_pct: float        # dominant-joint agreement over the groups the artist rig resolves (area-weighted)
    agreement_all_pct: float    # over all groups
    bleed_pct: float            # cross-leg bleed, % of the animal's vertices
    seconds: float
    outcome: str = ""
    note: str = ""
    error: str = ""
    warnings: list[str] = field(default_factory=list)
    floor_median_pct: float = float("nan")   # a 10-s walk: the lowest point's height above the floor, % of height
    floor_worst_pct: float = float("nan")    # ... its most negative frame (into the floor)


def body_frame(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(forward, up) unit vectors of a 35-joint skeleton's trunk: forward from the hips to the shoulders, up from the
    four paws to the leg tops, made perpendicular to forward. Kirin's rest frame gives (−Y, +Z)."""
    J = np.asarray(joints)
    hips = J[[JI["LLegBack1"], JI["RLegBack1"]]].mean(0)
    shoulders = J[[JI["LLeg1"], JI["RLeg1"]]].mean(0)
    feet = J[[JI["LFoot"], JI["RFoot"], JI["LFootBack"], JI["RFootBack"]]].mean(0)
    f = shoulders - hips
    f = f / max(np.linalg.norm(f), 1e-30)
    u = 0.5 * (hips + shoulders) - feet
    u = u - np.dot(u, f) * f
    return f, u / max(np.linalg.norm(u), 1e-30)


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(float(np.clip(np.dot(a, b), -1.0, 1.0))))


def evaluate_case(case: Case, model: BodyModel, template: str = "") -> SuiteRow:
    """Rig one case with ``model`` and measure it against its landmarks and the artist's skin."""
    nan = float("nan")
    t0 = time.perf_counter()
    try:
        mesh = check_mesh(case.vertices, case.faces, case.name)
        rig = rig_mesh(mesh, model)
    except KirinError as exc:
        return SuiteRow(case.species, case.perturbation, case.name, template, len(case.vertices), case.expect, True,
                        0.0, None, nan, nan, nan, nan, nan, nan, time.perf_counter() - t0, outcome="refused (error)",
                        note=case.note, error=str(exc))
    dt = time.perf_counter() - t0
    conf = float(rig.fit.confidence)
    reason = refusal_reason(rig)
    refused = reason is not None
    ok, up_err, fwd_err, jerr = None, nan, nan, nan
    agree, agree_all, bleed = nan, nan, nan
    outcome = "refused" if refused else "rigged"
    if case.landmarks is not None:
        bl = case.body_length
        jerr = 100 * float(np.linalg.norm(rig.fit.joints - case.landmarks, axis=1).mean() / bl)
        f_fit, u_fit = body_frame(rig.fit.joints)
        f_true, u_true = body_frame(case.landmarks)
        up_err, fwd_err = _angle(u_fit, u_true), _angle(f_fit, f_true)
        ok = bool(up_err < ORIENTATION_TOLERANCE_DEG and fwd_err < ORIENTATION_TOLERANCE_DEG)
        if case.other_landmarks is not None:
            e2 = 100 * float(np.linalg.norm(rig.fit.joints - case.other_landmarks, axis=1).mean() / bl)
            which = ("the first (largest) animal" if jerr < min(e2, 15.0) else
                     "the other animal" if e2 < min(jerr, 15.0) else "both at once (straddled)")
            outcome = ("refused" if refused else "rigged") + f"; fit on {which} ({jerr:.1f} % / {e2:.1f} %)"
    if case.source is not None and case.landmarks is not None:
        a = _asset(case.species)
        idx = np.flatnonzero(case.source >= 0)
        artist = a.weights35[case.source[idx]]
        ours = np.asarray(rig.weights[idx], np.float64)
        covered = artist.sum(1) > 0.5
        area = vertex_areas(case.vertices, np.asarray(case.faces, np.int64))[idx] * covered
        ours_g, theirs_g = np.argmax(group_weights(ours), 1), np.argmax(group_weights(artist), 1)
        merge = resolved_group_map(artist[covered], area[covered])
        agree_all = 100 * float((area * (ours_g == theirs_g)).sum() / area.sum())
        agree = 100 * float((area * (merge[ours_g] == merge[theirs_g])).sum() / area.sum())
        labels = joint_regions()[np.argmax(artist, 1)]
        bleed = 100 * bleed_report(ours, labels)["leg_leg"]
    floor_med, floor_worst = floor_contact(rig, case) if (ok and not refused and case.other_landmarks is None) \
        else (nan, nan)
    return SuiteRow(case.species, case.perturbation, case.name, template, len(case.vertices), case.expect, refused,
                    conf, ok, up_err, fwd_err, jerr, agree, agree_all, bleed, dt, outcome=outcome, note=case.note,
                    error=reason or "", warnings=list(rig.warnings), floor_median_pct=floor_med,
                    floor_worst_pct=floor_worst)
