"""blender -b -P tests/real/export_check.py -- OUT_FOLDER: the installed extension's exports in the real Blender
(4.3: legacy, unslotted actions): a template horse with two takes at 30 fps from 20 fps clips, written as GLB
(three.js preset, Blender bone names, ground bone) and FBX (Unity preset, ground bone in place), each re-imported
here into an empty scene; prints one KIRIN_RESULT JSON line."""
import importlib
import json
import sys
from pathlib import Path

import bpy

out = Path(sys.argv[sys.argv.index("--") + 1])
res = {"blender": bpy.app.version_string}
try:
    io = importlib.import_module("bl_ext.user_default.kirin.blender_io")
    export = importlib.import_module("bl_ext.user_default.kirin.export")
    import numpy as np
    model = importlib.import_module("kirin_core.body.model").load_default_model()
    walk_cycle = importlib.import_module("kirin_core.motion.walk_cycle").walk_cycle

    def scene():
        io.empty_scene(fps=30)                # (keeps the preferences: the extension stays enabled)
        verts = model.shaped_vertices("horse")
        joints = model.rest_joints(vertices=verts)
        verts, joints = verts - [0, 0, verts[:, 2].min()], joints - [0, 0, verts[:, 2].min()]
        arm, mesh = io.rigged_mesh("Horse", verts, model.faces, model.weights, joints)
        rot, root = walk_cycle(joints, 2.0, fps=20)
        for name, r, t in (("Horse_stand", rot[:10], root[:1].repeat(10, 0)), ("Horse_walk", rot, root)):
            a = io.bake_motion(arm, r, t, fps=20, action_name=name)
            a["kirin_take"], a["kirin_armature"] = True, arm.name
        return arm, mesh

    def read_back(path):
        info = export.inspect(path)
        arm = [o for o in bpy.data.objects if o.type == "ARMATURE"][0]
        skinned = [o for o in bpy.data.objects if o.type == "MESH" and len(o.vertex_groups)][0]
        return {"bones": info["bones"], "actions": sorted(info["actions"]), "frames": info["frames"],
                "root_parent": arm.data.bones["root"].parent.name if arm.data.bones["root"].parent else None,
                "has_side_names": "FrontLeg1.L" in arm.data.bones,
                "max_weights": max(sum(1 for g in v.groups if g.weight > 0) for v in skinned.data.vertices)}

    arm, mesh = scene()
    glb = export.export_asset(out / "horse.glb", engine="threejs", objects=[arm, mesh], overwrite=True,
                              bone_names="blender", ground="root_motion")
    res["scene_kept"] = "ground" not in arm.data.bones and "LLeg1" in arm.data.bones
    res["glb"] = read_back(glb)
    import struct
    data = glb.read_bytes()
    doc = json.loads(data[20:20 + struct.unpack_from("<I", data, 12)[0]])
    res["glb"]["animations"] = sorted(a["name"] for a in doc["animations"])  # (4.3's importer adds the object name)
    arm, mesh = scene()
    fbx = export.export_asset(out / "horse.fbx", engine="unity", objects=[arm, mesh], overwrite=True,
                              ground="in_place")
    res["fbx"] = read_back(fbx)
except Exception as exc:  # noqa: BLE001 — reported to the test
    import traceback
    res["error"] = f"{type(exc).__name__}: {exc}\n{traceback.format_exc()[-1500:]}"
print("KIRIN_RESULT " + json.dumps(res))
