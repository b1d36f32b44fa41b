"""What Blender shows equals what kirin_core computes (DESIGN.md §7).

An armature built by ``blender_io.build_armature`` carries the 35 SMAL bones with the right parents and rest frames
equal to ``bone_frames.bone_rest_frames``; a mesh skinned through vertex groups + an Armature modifier and posed by
``bake_motion`` with random local rotations and root translations deforms, in the depsgraph, exactly like
``BodyModel.pose`` (linear blend skinning) — to 1e-4 of the body length at every keyed frame and between keys
where both interpolate the same (static poses).
"""
from __future__ import annotations

import bpy
import numpy as np
import pytest

from kirin_addon import blender_io
from kirin_core.body.bone_frames import bone_rest_frames
from kirin_core.body.model import body_length
from kirin_core.body.rotations import random_rotations
from kirin_core.body.skeleton import JOINT_NAMES, PARENTS

TOL = 1e-4          # of the body length


@pytest.fixture(params=["toy", "template"])
def body(request, toy_model):
    if request.param == "toy":
        return toy_model, "dog"
    model = request.getfixturevalue("shipped_template")
    return model, ("horse" if "horse" in {k.lower() for k in model.presets} else None)


def _rig(model, preset):
    verts = model.shaped_vertices(preset)
    joints = model.rest_joints(vertices=verts)
    arm, mesh = blender_io.rigged_mesh("Animal", verts, model.faces, model.weights, joints)
    return arm, mesh, joints


def test_armature_matches_core_convention(body):
    model, preset = body
    arm, mesh, joints = _rig(model, preset)
    bones = arm.data.bones
    assert len(bones) == 35 and {b.name for b in bones} == set(JOINT_NAMES)   # Blender stores them depth-first
    for j, name in enumerate(JOINT_NAMES):
        parent = bones[name].parent
        assert (parent.name if parent else None) == (JOINT_NAMES[PARENTS[j]] if PARENTS[j] >= 0 else None)
    frames, heads, tails = bone_rest_frames(joints)
    for j, name in enumerate(JOINT_NAMES):
        m = np.array(bones[name].matrix_local)
        np.testing.assert_allclose(m[:3, :3], frames[j], atol=1e-5)
        np.testing.assert_allclose(m[:3, 3], heads[j], atol=1e-5)
        np.testing.assert_allclose(np.array(bones[name].tail_local), tails[j], atol=1e-5)
    assert all(pb.rotation_mode == "QUATERNION" for pb in arm.pose.bones)
    # Skinning set-up: one group per joint holding the weights, an Armature modifier, parented.
    assert [vg.name for vg in mesh.vertex_groups] == list(JOINT_NAMES)
    w = blender_io.vertex_group_weights(mesh)
    np.testing.assert_allclose(w, np.where(model.weights > 1e-6, model.weights, 0.0), atol=1e-6)
    mods = [m for m in mesh.modifiers if m.type == "ARMATURE"]
    assert len(mods) == 1 and mods[0].object == arm and mods[0].use_vertex_groups
    assert mesh.parent == arm


def test_depsgraph_equals_core_lbs(body):
    model, preset = body
    arm, mesh, joints = _rig(model, preset)
    rng = np.random.default_rng(7)
    n = 5
    rotmats = random_rotations((n, len(JOINT_NAMES)), rng, max_angle=1.2)
    rotmats[0] = np.eye(3)                                  # frame 1: the rest pose
    scale = float(body_length(joints))
    root = rng.normal(scale=0.3 * scale, size=(n, 3))
    root[0] = 0.0
    bpy.context.scene.render.fps = 20
    action = blender_io.bake_motion(arm, rotmats, root, fps=20, action_name="random")
    fcurves = blender_io.action_fcurves(action)
    assert len(fcurves) == 35 * 4 + 3
    assert all(len(fc.keyframe_points) == n for fc in fcurves)
    assert all(k.interpolation == "LINEAR" for fc in fcurves for k in fc.keyframe_points)
    expected, _ = model.pose(rotmats, preset, root)
    for t in range(n):
        got = blender_io.evaluated_vertices(mesh, 1 + t)
        err = float(np.abs(got - expected[t]).max()) / scale
        assert err < TOL, f"frame {1 + t}: Blender differs from kirin_core LBS by {err:.2e} of the body length"


def test_scene_fps_differs_from_motion_fps(toy_model):
    """Keys land at the right times when the scene runs at another fps than the motion."""
    verts = toy_model.shaped_vertices()
    joints = toy_model.rest_joints()
    arm, mesh = blender_io.rigged_mesh("Animal", verts, toy_model.faces, toy_model.weights, joints)
    bpy.context.scene.render.fps = 40
    rng = np.random.default_rng(3)
    rotmats = random_rotations((3, 35), rng, max_angle=0.8)
    blender_io.bake_motion(arm, rotmats, None, fps=20)
    expected, _ = toy_model.pose(rotmats)
    scale = float(body_length(joints))
    for t, frame in enumerate((1, 3, 5)):
        err = np.abs(blender_io.evaluated_vertices(mesh, frame) - expected[t]).max() / scale
        assert err < TOL


def test_vertex_group_methods_agree(toy_model):
    verts = toy_model.shaped_vertices()
    out = {}
    for method in ("naive", "batched", "attribute"):
        obj = blender_io.mesh_object_from_arrays(f"m_{method}", verts, toy_model.faces)
        blender_io.write_vertex_groups(obj, toy_model.weights, method=method)
        out[method] = blender_io.vertex_group_weights(obj)
    np.testing.assert_allclose(out["attribute"], out["naive"], atol=1e-7)
    np.testing.assert_allclose(out["batched"], out["naive"], atol=1e-7)


def test_bad_input_is_one_sentence(toy_model):
    from kirin_core.errors import KirinError
    with pytest.raises(KirinError, match="rest joints"):
        blender_io.build_armature("bad", np.zeros((34, 3)))
    arm = blender_io.build_armature("ok", toy_model.rest_joints())
    with pytest.raises(KirinError, match="rotations"):
        blender_io.bake_motion(arm, np.zeros((4, 35, 3)))
    mesh = blender_io.mesh_object_from_arrays("m", toy_model.v_template, toy_model.faces)
    with pytest.raises(KirinError, match="do not fit"):
        blender_io.write_vertex_groups(mesh, np.ones((3, 35)))


def test_addon_registers_and_adds_template(toy_model, monkeypatch):
    import kirin_addon
    import kirin_core.body.model
    monkeypatch.setattr(kirin_core.body.model, "load_default_model", lambda: toy_model)
    kirin_addon.register()
    try:
        assert bpy.context.scene.kirin.preset == "horse"
        assert bpy.ops.kirin.add_template(preset="cat") == {"FINISHED"}
        arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
        assert len(arms) == 1 and len(arms[0].data.bones) == 35
        meshes = [o for o in bpy.data.objects if o.type == "MESH"]
        assert len(meshes) == 1 and meshes[0].parent == arms[0] and len(meshes[0].vertex_groups) == 35
    finally:
        kirin_addon.unregister()
    assert not hasattr(bpy.types.Scene, "kirin")


def test_continuous_quaternions_keep_neighbours_in_one_hemisphere():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(50, 35, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    q[::3] *= -1                                          # sign flips a loop would undo one key at a time
    out = blender_io.continuous_quaternions(q)
    ref = q.copy()
    for t in range(1, len(ref)):                          # the step-by-step rule
        flip = np.sum(ref[t] * ref[t - 1], axis=-1) < 0
        ref[t][flip] *= -1
    np.testing.assert_allclose(out, ref)
    assert (np.sum(out[1:] * out[:-1], axis=-1) >= 0).all()
    np.testing.assert_allclose(np.abs(out), np.abs(q))     # the same rotations
