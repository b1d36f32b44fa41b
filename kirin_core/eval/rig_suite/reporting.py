"""The suite's report: per-perturbation summaries, the overall figures against the issue's targets, the markdown
tables and the JSON (NaN → null)."""
from __future__ import annotations

import json
from dataclasses import asdict

import numpy as np

from ...rig.verdict import REFUSE_CONFIDENCE
from .cases import FAMILY
from .scoring import SuiteRow


# The targets, printed beside the measured values.
TARGETS = {"orientation_right_pct": 100.0, "mean_joint_error_pct": 4.0, "max_joint_error_pct": 8.0,
           "min_agreement_pct": 85.0, "max_bleed_pct": 0.5}


def _finite(xs) -> list[float]:
    return [float(x) for x in xs if x is not None and np.isfinite(x)]


def summarise(rows: list[SuiteRow]) -> list[dict]:
    """One dict per perturbation (in report order): counts, means and worst cases."""
    order = {n: i for i, n in enumerate(list(FAMILY))}
    groups: dict[str, list[SuiteRow]] = {}
    for r in sorted(rows, key=lambda r: order.get(r.perturbation, len(order))):
        groups.setdefault(r.perturbation, []).append(r)
    out = []
    for name, rs in groups.items():
        oriented = [r for r in rs if r.orientation_ok is not None]
        je = [(r.joint_error_pct, r.case) for r in rs if np.isfinite(r.joint_error_pct)]
        ag, bl = _finite(r.agreement_pct for r in rs), _finite(r.bleed_pct for r in rs)
        worst = max(je) if je else (float("nan"), "")
        out.append({
            "family": FAMILY.get(name, ""), "perturbation": name, "cases": len(rs),
            "expect": rs[0].expect,
            "orientation_right_pct": 100 * float(np.mean([r.orientation_ok for r in oriented])) if oriented else None,
            "mean_joint_error_pct": float(np.mean([e for e, _ in je])) if je else None,
            "worst_joint_error_pct": worst[0] if je else None, "worst_case": worst[1],
            "mean_agreement_pct": float(np.mean(ag)) if ag else None,
            "min_agreement_pct": float(np.min(ag)) if ag else None,
            "mean_bleed_pct": float(np.mean(bl)) if bl else None,
            "max_bleed_pct": float(np.max(bl)) if bl else None,
            "mean_confidence": float(np.mean([r.confidence for r in rs])),
            "refused": int(sum(r.refused for r in rs)),
            "mean_seconds": float(np.mean([r.seconds for r in rs])),
        })
    return out


def overall(rows: list[SuiteRow]) -> dict:
    """The issue's targets measured over the whole suite."""
    quad = [r for r in rows if r.expect != "refuse"]
    one = [r for r in quad if r.expect == "rig"]
    je = _finite(r.joint_error_pct for r in one)
    ag = _finite(r.agreement_pct for r in one)
    bl = _finite(r.bleed_pct for r in one)
    fl = [(r.floor_worst_pct, r.floor_median_pct, r.case) for r in one if np.isfinite(r.floor_worst_pct)]
    oriented = [r for r in one if r.orientation_ok is not None]
    loo = [r for r in rows if r.perturbation == "loo"]
    nq = [r for r in rows if r.expect == "refuse"]
    return {
        "quadruped_cases": len(one),
        "orientation_right_pct": 100 * float(np.mean([r.orientation_ok for r in oriented])) if oriented else None,
        "mean_joint_error_pct": float(np.mean(je)) if je else None,
        "max_joint_error_pct": float(np.max(je)) if je else None,
        "cases_over_8pct": int(sum(e > 8.0 for e in je)),
        "loo_max_joint_error_pct": max(_finite(r.joint_error_pct for r in loo), default=None),
        "min_agreement_pct": float(np.min(ag)) if ag else None,
        "mean_agreement_pct": float(np.mean(ag)) if ag else None,
        "max_bleed_pct": float(np.max(bl)) if bl else None,
        "floor_cases": len(fl),
        "floor_worst_pct": min(fl)[0] if fl else None, "floor_worst_case": min(fl)[2] if fl else "",
        "floor_max_median_pct": max(abs(m) for _, m, _ in fl) if fl else None,
        "floor_within_1pct": int(sum(w > -1.0 and abs(m) < 1.0 for w, m, _ in fl)),
        "quadrupeds_refused": int(sum(r.refused for r in one)),
        # Silent failures: accepted although the skeleton is wrong (orientation, or joint error over 8 %) — and the
        # converse, refused although the rig is within the 8 % with the right orientation.
        "accepted_but_wrong": [r.case for r in quad if not r.refused and _bad(r)],
        "refused_but_right": [r.case for r in one if r.refused and not _bad(r)],
        "non_quadrupeds_refused": f"{sum(r.refused for r in nq)}/{len(nq)}",
        "refuse_confidence": REFUSE_CONFIDENCE,
    }


def _bad(r: SuiteRow) -> bool:
    return r.orientation_ok is False or not (r.joint_error_pct <= 8.0)


def _f(x, fmt: str = "{:.1f}") -> str:
    return "—" if x is None or (isinstance(x, float) and not np.isfinite(x)) else fmt.format(x)


def format_markdown(rows: list[SuiteRow], detail: bool = True) -> str:
    """The suite as markdown: a table per perturbation (means and worst case), the targets, and the per-case rows."""
    lines = ["| family | perturbation | cases | orientation right | joint error mean % | worst % (case) | "
             "agreement mean % (min) | bleed mean % (max) | confidence mean | refused | s / case |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in summarise(rows):
        worst = f"{_f(s['worst_joint_error_pct'])} ({s['worst_case'].split('/')[0]})" \
            if s["worst_joint_error_pct"] is not None else "—"
        agree = f"{_f(s['mean_agreement_pct'])} ({_f(s['min_agreement_pct'])})" \
            if s["mean_agreement_pct"] is not None else "—"
        bleed = f"{_f(s['mean_bleed_pct'], '{:.2f}')} ({_f(s['max_bleed_pct'], '{:.2f}')})" \
            if s["mean_bleed_pct"] is not None else "—"
        orient = _f(s["orientation_right_pct"], "{:.0f} %")
        refused = f"{s['refused']}/{s['cases']}" + (" (must be all)" if s["expect"] == "refuse" else "")
        lines.append(f"| {s['family']} | {s['perturbation']} | {s['cases']} | {orient} | "
                     f"{_f(s['mean_joint_error_pct'])} | {worst} | {agree} | {bleed} | "
                     f"{_f(s['mean_confidence'], '{:.2f}')} | {refused} | {_f(s['mean_seconds'])} |")
    o = overall(rows)
    lines += ["", "Over all single-animal quadruped cases, against the issue's targets:", "",
              "| measure | suite | target |", "|---|---|---|",
              f"| orientation right | {_f(o['orientation_right_pct'], '{:.0f} %')} | 100 % |",
              f"| mean joint error | {_f(o['mean_joint_error_pct'])} % | ≤ 4 % |",
              f"| worst joint error | {_f(o['max_joint_error_pct'])} % ({o['cases_over_8pct']} cases over 8 %) | "
              "≤ 8 % |",
              f"| leave-one-species-out, worst species | {_f(o['loo_max_joint_error_pct'])} % | ≤ 4 % |",
              f"| dominant-joint agreement, min (mean) | {_f(o['min_agreement_pct'])} % "
              f"({_f(o['mean_agreement_pct'])} %) | ≥ 85 % |",
              f"| cross-leg bleed, max | {_f(o['max_bleed_pct'], '{:.2f}')} % | ≤ 0.5 % |",
              f"| floor, 10-s walk on every rigged case: within 1 % of height (median frame, deepest frame) | "
              f"{o['floor_within_1pct']}/{o['floor_cases']}; deepest {_f(o['floor_worst_pct'], '{:.2f}')} % "
              f"({o['floor_worst_case']}), largest median offset {_f(o['floor_max_median_pct'], '{:.2f}')} % | "
              "all |",
              f"| quadrupeds refused (confidence < {REFUSE_CONFIDENCE:.2f} or not-a-quadruped) | "
              f"{o['quadrupeds_refused']}/{o['quadruped_cases']} | 0 |",
              f"| non-quadrupeds refused | {o['non_quadrupeds_refused']} | all |",
              f"| accepted although wrong (orientation, or joint error > 8 %) | {len(o['accepted_but_wrong'])} "
              f"{_cases(o['accepted_but_wrong'])} | 0 |",
              f"| refused although right (≤ 8 %, oriented) | {len(o['refused_but_right'])}/"
              f"{o['quadruped_cases']} | 0 |"]
    if detail:
        lines += ["", "Per case:", "",
                  "| case | template | vertices | orient (up°/fwd°) | joint error % | agreement % | bleed % | "
                  "floor % (median / deepest) | confidence | outcome | s | note |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in rows:
            orient = "—" if r.orientation_ok is None else \
                f"{'ok' if r.orientation_ok else '**wrong**'} ({r.up_error_deg:.0f}/{r.forward_error_deg:.0f})"
            note = r.note + (f" {r.error}" if r.outcome == "refused (error)" else "")
            floor = "—" if not np.isfinite(r.floor_median_pct) else \
                f"{r.floor_median_pct:+.2f} / {r.floor_worst_pct:+.2f}"
            lines.append(f"| {r.case} | {r.template} | {r.vertices:,} | {orient} | {_f(r.joint_error_pct)} | "
                         f"{_f(r.agreement_pct)} | {_f(r.bleed_pct, '{:.2f}')} | {floor} | {r.confidence:.2f} | "
                         f"{r.outcome} | {r.seconds:.1f} | {note} |")
    return "\n".join(lines)


def _cases(names: list[str]) -> str:
    return f"({', '.join(names)})" if names else ""


def _clean(x):
    if isinstance(x, float) and not np.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_clean(v) for v in x]
    return x


def to_json(rows: list[SuiteRow]) -> str:
    """Rows, per-perturbation summary and the overall figures as JSON (NaN → null)."""
    return json.dumps(_clean({"refuse_confidence": REFUSE_CONFIDENCE, "targets": TARGETS,
                              "overall": overall(rows), "summary": summarise(rows),
                              "rows": [asdict(r) for r in rows]}), indent=1)
