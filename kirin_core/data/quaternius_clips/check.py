"""The retarget check (``kirin data check-quaternius``): foot and head path agreement of the artist bones and our
FK per species and clip, on both skeletons, the stance-foot skating, and the table that prints them."""
from __future__ import annotations

import json
import os

import numpy as np

from ...body.skeleton import JOINT_INDEX
from ..quaternius import SPECIES
from .asset_source import CHECK_POINTS, FEET, SourceMotion, _AssetSource, body_scale
from .retargeting import _template_joints, retarget

# ---- the check -----------------------------------------------------------------------------------------------
def check_source(src: SourceMotion) -> dict:
    """Path agreement of one sampled clip: artist bone world heads vs our FK, on both skeletons.

    ``asset``: our FK on the asset's own rest joints vs the artist heads (same units), error in % of the leg length.
    ``template``: both paths taken relative to their rest root and divided by their own leg length (scale
    normalisation); ``tmpl_*_path`` compares the paths' shapes (each point's time mean removed: how it moves), and
    ``tmpl_offset`` the raw normalised distance (includes the asset/preset proportion difference: where it is).
    Also the stance-foot skating (median horizontal speed of feet on the ground, % leg length per s) of the source and
    of the result: a retarget that adds no skating has ``skate_out`` ≈ ``skate_src``."""
    from ...body.kinematics import forward_kinematics
    out: dict = {"species": src.species, "clip": src.clip, "frames": int(src.positions.shape[0]),
                 "looped": src.looped, "cycles": src.cycles, "speed_m_s": round(src.speed, 4)}
    ref = np.stack([src.bone_heads[b] for b in CHECK_POINTS.values()], axis=1)       # (T, 5, 3)
    idx = [JOINT_INDEX[j] for j in CHECK_POINTS]
    leg_src = body_scale(src.rest_positions)
    pct = lambda e: round(100 * float(e), 3)                                          # noqa: E731
    local, root_t, rj, _ = retarget(src, None)
    _, pos = forward_kinematics(local, rj, root_t)
    err = np.linalg.norm(pos[:, idx] - ref, axis=-1) / leg_src
    out.update(asset_feet_mean_pct=pct(err[:, :4].mean()), asset_feet_max_pct=pct(err[:, :4].max()),
               asset_head_mean_pct=pct(err[:, 4].mean()), asset_head_max_pct=pct(err[:, 4].max()),
               skate_src_pct_s=pct(_skating(src.positions, src.fps) / leg_src),
               skate_out_pct_s=pct(_skating(pos, src.fps) / leg_src))
    rest_tmpl, _ = _template_joints(src.species)
    local, root_t, rj, _ = retarget(src, rest_tmpl)
    _, pos = forward_kinematics(local, rj, root_t)
    a = (ref - src.rest_positions[0]) / leg_src
    b = (pos[:, idx] - rj[0]) / body_scale(rj)
    raw = np.linalg.norm(a - b, axis=-1)
    path = np.linalg.norm((a - a.mean(0)) - (b - b.mean(0)), axis=-1)
    out.update(tmpl_feet_path_mean_pct=pct(path[:, :4].mean()), tmpl_feet_path_max_pct=pct(path[:, :4].max()),
               tmpl_head_path_mean_pct=pct(path[:, 4].mean()), tmpl_offset_mean_pct=pct(raw.mean()))
    return out


def _skating(pos: np.ndarray, fps: float) -> float:
    """Median horizontal speed of feet within 3 % of the leg length of their lowest height (m/s)."""
    leg = body_scale(pos[0])
    sp = []
    for f in FEET:
        p = pos[:, JOINT_INDEX[f]]
        v = np.linalg.norm(np.diff(p[:, :2], axis=0), axis=-1) * fps
        low = (p[1:, 2] < p[:, 2].min() + 0.03 * leg) & (p[:-1, 2] < p[:, 2].min() + 0.03 * leg)
        sp.append(v[low])
    s = np.concatenate(sp)
    return float(np.median(s)) if s.size else 0.0


def check_retarget(species: str | list[str] | None = None, clips: list[str] | None = None,
                   folder: str | os.PathLike | None = None) -> list[dict]:
    """One row per species × clip of :func:`check_source`."""
    names = SPECIES if species is None else ([species] if isinstance(species, str) else list(species))
    rows = []
    for sp in names:
        a = _AssetSource(sp, folder)
        for name in a.clip_names:
            if clips is None or name in clips:
                rows.append(check_source(a.sample(name)))
    return rows


def format_table(rows: list[dict]) -> str:
    """Markdown table of :func:`check_retarget` rows (errors in % of the leg length, hip to foot)."""
    cols = [("species", "species"), ("clip", "clip"), ("frames", "T"), ("cycles", "cyc"),
            ("asset_feet_mean_pct", "feet mean"), ("asset_feet_max_pct", "feet max"),
            ("asset_head_mean_pct", "head mean"), ("asset_head_max_pct", "head max"),
            ("tmpl_feet_path_mean_pct", "tmpl feet path"), ("tmpl_head_path_mean_pct", "tmpl head path"),
            ("tmpl_offset_mean_pct", "tmpl offset"), ("skate_src_pct_s", "skate src/s"),
            ("skate_out_pct_s", "skate out/s")]
    lines = ["| " + " | ".join(c[1] for c in cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(str(r[c[0]]) for c in cols) + " |")
    if rows:
        m = lambda k: float(np.mean([r[k] for r in rows]))                          # noqa: E731
        lines.append(f"\n{len(rows)} clips. Errors in % of the leg length (hip to foot). Asset skeleton: feet mean "
                     f"{m('asset_feet_mean_pct'):.2f} %, worst {max(r['asset_feet_max_pct'] for r in rows):.2f} %; "
                     f"head mean {m('asset_head_mean_pct'):.2f} %. Template skeleton, path shape after scale "
                     f"normalisation: feet {m('tmpl_feet_path_mean_pct'):.2f} %, head "
                     f"{m('tmpl_head_path_mean_pct'):.2f} %.")
    return "\n".join(lines)


def cli_check(args) -> int:
    rows = check_retarget(getattr(args, "species", None) or None)
    if getattr(args, "json", False):
        print(json.dumps(rows, indent=1))
    else:
        print(format_table(rows))
    return 0
