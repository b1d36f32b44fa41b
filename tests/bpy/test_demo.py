"""`kirin demo` end to end into a temporary folder: a GLB that re-imports with 35 bones, an animation and a skinned
mesh, and a PNG that is a real picture. Uses the shipped template when it exists, else the toy model (tests only)."""
from __future__ import annotations

import argparse
import json
import struct

import bpy
import numpy as np
import pytest

from kirin_addon import demo
from kirin_core.body.model import default_model_path
from kirin_core.errors import KirinError


@pytest.fixture
def demo_model(toy_model):
    if default_model_path().exists():
        return None                      # run_demo loads the shipped template itself
    return toy_model


def test_demo_writes_glb_and_png(tmp_path, demo_model):
    result = demo.run_demo(tmp_path, seconds=1.0, model=demo_model, resolution=(160, 120), samples=4,
                           verbose=False)
    glb, png = result["glb"], result["png"]
    assert glb.exists() and png.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "temporary files left behind"
    # The file itself: glTF 2.0 binary, one skin of 35 joints, 4 influences per vertex, one animation.
    data = glb.read_bytes()
    magic, version, _ = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF" and version == 2
    chunk_len, chunk_type = struct.unpack_from("<I4s", data, 12)
    gltf = json.loads(data[20:20 + chunk_len])
    assert chunk_type == b"JSON"
    assert len(gltf["skins"]) == 1 and len(gltf["skins"][0]["joints"]) == 35
    assert len(gltf["animations"]) == 1
    prims = [p for m in gltf["meshes"] for p in m["primitives"]]
    assert all("JOINTS_0" in p["attributes"] and "JOINTS_1" not in p["attributes"] for p in prims)
    # Fresh scene, re-import the GLB.
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=str(glb))
    arms = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
    assert len(arms) == 1 and len(arms[0].data.bones) == 35
    assert {b.name for b in arms[0].data.bones} == set(demo.blender_io.JOINT_NAMES)
    assert arms[0].animation_data and arms[0].animation_data.action
    keys = max(len(fc.keyframe_points) for fc in demo.blender_io.action_fcurves(arms[0].animation_data.action))
    assert keys > 1
    meshes = [o for o in bpy.context.scene.objects if o.type == "MESH"]
    assert meshes and max(len(m.vertex_groups) for m in meshes) >= 30
    # The picture is not blank.
    img = bpy.data.images.load(str(png))
    px = np.empty(img.size[0] * img.size[1] * img.channels, dtype=np.float32)
    img.pixels.foreach_get(px)
    rgb = px.reshape(-1, img.channels)[:, :3]
    assert tuple(img.size) == (160, 120)
    assert rgb.std() > 0.03


def test_demo_refuses_existing_output(tmp_path, demo_model):
    (tmp_path / demo.GLB_NAME).write_bytes(b"keep me")
    with pytest.raises(KirinError, match="already exists"):
        demo.run_demo(tmp_path, seconds=1.0, model=demo_model, render=False, verbose=False)
    assert (tmp_path / demo.GLB_NAME).read_bytes() == b"keep me"


def test_cli_demo_refuses_bad_seconds(tmp_path):
    with pytest.raises(KirinError, match="seconds"):
        demo.cli_demo(argparse.Namespace(out=str(tmp_path), seconds=0.0, overwrite=False))
