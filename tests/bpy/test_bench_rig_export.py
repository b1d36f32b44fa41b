"""`kirin bench rig`'s export comparison (kirin_addon.bench_rig.time_export): a rigged template mesh exported as GLB
with Kirin's skin writer and with Blender's, both files written and read back skinned, the ratio measured. (The
stand-in for Blender's path once took fewer arguments than the real one and the whole bench failed.)"""
from __future__ import annotations

import numpy as np


def test_time_export_writes_both_files(shipped_template, tmp_path):
    from kirin_addon import autorig, bench_rig
    from kirin_core.gltf import load_gltf
    from kirin_core.pipeline import template_asset
    from kirin_core.rig.mesh_io import check_mesh
    asset = template_asset("wolf", shipped_template)
    import bpy
    me = bpy.data.meshes.new("wolf")
    me.from_pydata(asset.vertices.tolist(), [], asset.faces.tolist())
    obj = bpy.data.objects.new("wolf", me)
    bpy.context.scene.collection.objects.link(obj)
    rig = autorig.compute_rig_from_mesh(check_mesh(asset.vertices, asset.faces, "wolf"), shipped_template)
    arm = autorig.apply_rig(obj, rig)
    res = bench_rig.time_export(obj, arm, tmp_path, repeats=1)
    assert res["numpy_skin_s"] > 0 and res["blender_skin_s"] > 0 and np.isfinite(res["ratio"])
    for name in ("ours.glb", "theirs.glb"):
        g = load_gltf(tmp_path / name)
        assert g.skins, name
