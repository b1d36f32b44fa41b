"""The per-rig table of `kirin retarget` (issue 19 §2): mapped bones, paw slip during contact and pose error against
Kirin's own rig for the same take, on the seven Quaternius rigs (their own skeletons), Rigify's horse and wolf
metarigs and the rigs Rigify generates from them (read on their ORG- bones, which `kirin retarget` keys through
the controls: tests/bpy/test_rigify_rig.py measures the deform bones) and the hand-built rig of
tests/test_bone_map.py (other bone counts per chain).

    OMP_NUM_THREADS=1 .venv/bin/python scripts/retarget_table.py [--json]

Takes: Kirin's built-in walk cycle and a synthesised trot (both made on the template horse). Percentages are of the
rig's mean hip-to-paw leg length. "Kirin's own rig" is Kirin's 35-joint skeleton placed on the rig
(``rest_joints_from_rig``) carrying the same foot-locked take: the pose error is how far the rig's mapped bones'
heads are from its joints; the paw slip is measured at the tip of each leg's last bone over the contacts the take
carries (the same measure on Kirin's own template rig is given as the reference row).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from kirin_core.body.model import load_default_model  # noqa: E402
from kirin_core.data.quaternius import data_dir  # noqa: E402
from kirin_core.motion import bone_map as BM  # noqa: E402
from kirin_core.motion.clip import MotionClip  # noqa: E402
from kirin_core.motion.retarget import clip_onto_rig, hip_to_paw_length  # noqa: E402
from kirin_core.motion.walk_cycle import walk_cycle  # noqa: E402


def takes() -> dict[str, MotionClip]:
    model = load_default_model()
    rest = model.rest_joints(model.preset("horse"))
    out = {"walk": MotionClip.from_matrices(20.0, *walk_cycle(rest, 4.0), rest, name="walk")}
    try:
        from kirin_core.data.synth.engine import synthesize
        out["trot"] = synthesize([("trot", 4.0)], rest, category="horse", seed=0).clip
    except Exception as exc:                                   # (the synthesiser's program names may change)
        print(f"(no synthesised trot: {exc})", file=sys.stderr)
    return out


def rigs() -> dict[str, BM.RigSkeleton]:
    out = {}
    for sp in ("Alpaca", "Cow", "Deer", "Horse", "Husky", "ShibaInu", "Wolf"):
        path = data_dir() / f"{sp}.glb"
        if path.is_file():
            out[f"Quaternius {sp}"] = BM.rig_from_gltf(path)
    try:
        import bpy
        import addon_utils
        from kirin_addon.blender_io import empty_scene
        from kirin_addon.retarget_rig import armature_skeleton
        for kind in ("horse", "wolf"):
            empty_scene()
            addon_utils.enable("rigify", default_set=True)
            getattr(bpy.ops.object, f"armature_{kind}_metarig_add")()
            meta = bpy.context.object
            out[f"Rigify {kind} metarig"] = armature_skeleton(meta, f"the Rigify {kind} metarig")
            bpy.ops.pose.rigify_generate()          # the generated control rig: read on its ORG- bones
            gen = next(o for o in bpy.data.objects if o.type == "ARMATURE" and o is not meta)
            out[f"Rigify {kind}, generated (ORG- bones; keyed on its controls)"] = armature_skeleton(
                gen, f"the generated Rigify {kind}")
    except (ImportError, AttributeError) as exc:
        print(f"(no Rigify rigs: {exc})", file=sys.stderr)
    from test_bone_map import hand_rig
    out["hand-built (5/3-bone legs, 4+4 spine/neck, 2-bone tail)"] = hand_rig()[0]
    return out


def main() -> int:
    rows = []
    clips = takes()
    model = load_default_model()
    own = {"Kirin's own template rig": BM.kirin_rig(model.rest_joints(model.preset("horse")))}
    for label, rig in {**own, **rigs()}.items():
        bmap = BM.auto_bone_map(rig)
        for take, clip in clips.items():
            motion = clip_onto_rig(clip, rig, bmap)
            leg = hip_to_paw_length(motion.kirin.rest_joints)
            s_mean, s_max = motion.foot_slip(rig)
            err = motion.pose_errors(rig)
            rows.append({"rig": label, "bones": len(rig.names), "mapped": len(bmap.mapped()),
                         "unmapped": [j for j, b in bmap.joints.items() if not b], "take": take,
                         "contacts": motion.contact_runs(),
                         "slip_mean": round(100 * s_mean / leg, 2), "slip_max": round(100 * s_max / leg, 2),
                         "pose_mean": round(100 * float(err.mean()) / leg, 3),
                         "pose_max": round(100 * float(err.max()) / leg, 3)})
    if "--json" in sys.argv:
        print(json.dumps(rows, indent=2))
        return 0
    print("| rig | bones | Kirin joints mapped | take | contacts | paw slip mean / max (% leg) | "
          "pose error mean / max (% leg) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['rig']} | {r['bones']} | {r['mapped']}/35 | {r['take']} | {r['contacts']} | "
              f"{r['slip_mean']:.2f} / "
              f"{r['slip_max']:.2f} | {r['pose_mean']:.3f} / {r['pose_max']:.3f} |")
    return 0


if __name__ == "__main__":
    status = main()
    sys.stdout.flush()
    if "bpy" in sys.modules:           # bpy's static destructors can hang the exit (see tests/conftest.py)
        import os
        os._exit(status)
    raise SystemExit(status)
