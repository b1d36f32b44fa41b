"""The Auto-Rig operator in background mode (synchronous path): on the selection, on an imported file, and its
bad-input reports."""
from __future__ import annotations

import bpy
import numpy as np
import pytest

import kirin_addon
from kirin_addon import blender_io


@pytest.fixture
def addon():
    kirin_addon.register()
    yield
    kirin_addon.unregister()


def test_operator_rigs_the_active_mesh(addon, shipped_template):
    verts = shipped_template.shaped_vertices("husky")
    obj = blender_io.mesh_object_from_arrays("Dog", verts, shipped_template.faces)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.kirin.auto_rig() == {"FINISHED"}
    arm = bpy.context.view_layer.objects.active
    assert arm.type == "ARMATURE" and len(arm.data.bones) == 35
    assert obj.parent == arm and any(m.type == "ARMATURE" for m in obj.modifiers)
    assert len([g for g in obj.vertex_groups]) == 35


def test_operator_imports_and_rigs_a_file(addon):
    path = "../shared/data/quaternius/Wolf.glb"
    import os
    if not os.path.exists(path):
        pytest.skip("shared data missing")
    with pytest.raises(RuntimeError, match="already rigged"):
        bpy.ops.kirin.auto_rig(filepath=os.path.abspath(path))
    n_objects = len(bpy.data.objects)
    assert n_objects == 0
    assert bpy.ops.kirin.auto_rig(filepath=os.path.abspath(path), strip_rig=True) == {"FINISHED"}
    arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    assert len(arms) == 1 and arms[0]["kirin_rig_residual"] < 0.03


def test_operator_reports_bad_selection(addon):
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    bpy.context.scene.collection.objects.link(cam)
    bpy.context.view_layer.objects.active = cam
    with pytest.raises(RuntimeError, match="not a mesh"):
        bpy.ops.kirin.auto_rig()
    assert len(bpy.data.armatures) == 0
