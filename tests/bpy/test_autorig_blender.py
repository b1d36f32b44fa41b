"""Auto-rig inside Blender: a posed, re-oriented template instance is rigged by the add-on; what Blender shows equals
the core's LBS of the fitted rig (1e-4 of body length), the user's mesh is not moved, and bad targets are refused."""
from __future__ import annotations

import bpy
import numpy as np
import pytest
from mathutils import Matrix

from kirin_addon import autorig, blender_io
from kirin_core.body.rotations import axis_angle_to_matrix
from kirin_core.errors import KirinError

TOL = 1e-4


def _asset(model, rng):
    beta = model.preset("wolf") if "wolf" in model.presets else np.zeros(model.num_shapes)
    bind = np.broadcast_to(np.eye(3), (35, 3, 3)).copy()
    for j in (7, 8, 11, 12, 17, 18, 21, 22, 15, 25):
        bind[j] = axis_angle_to_matrix(rng.normal(size=3) * 0.1)
    verts, _ = model.pose(bind, beta)
    obj = blender_io.mesh_object_from_arrays("Wolf", verts, model.faces)
    # The object sits rotated (lying on its side) and moved; its local data stays as given.
    m = np.eye(4)
    m[:3, :3] = axis_angle_to_matrix(np.array([np.pi / 2, 0.0, 0.3])) * 1.7
    m[:3, 3] = [1.0, 2.0, 0.5]
    obj.matrix_world = Matrix(m.tolist())
    return obj


def test_autorig_parity_with_core(shipped_template):
    rng = np.random.default_rng(0)
    obj = _asset(shipped_template, rng)
    local_before = np.array([v.co for v in obj.data.vertices])
    world_before = blender_io.evaluated_vertices(obj)
    arm, rig = autorig.rig_object(obj, shipped_template)
    assert arm.type == "ARMATURE" and len(arm.data.bones) == 35
    assert rig.fit.residual < 0.03 and not rig.warnings
    # Nothing moved: local data untouched, world placement unchanged in the bind pose.
    np.testing.assert_array_equal(np.array([v.co for v in obj.data.vertices]), local_before)
    bl = rig.fit.body_length
    assert np.abs(blender_io.evaluated_vertices(obj, 1) - world_before).max() < TOL * bl
    # A motion baked on the rig deforms in Blender exactly like the core's LBS of the rig.
    T = 4
    motion = np.broadcast_to(np.eye(3), (T, 35, 3, 3)).copy()
    for t in range(T):
        for j in (1, 7, 8, 9, 15, 16, 17, 18, 19, 25, 26):
            motion[t, j] = axis_angle_to_matrix(rng.normal(size=3) * 0.4)
    trans = rng.normal(size=(T, 3)) * 0.1
    blender_io.bake_motion(arm, motion, trans, fps=bpy.context.scene.render.fps)
    expect = rig.animate(motion, trans)
    for t in range(T):
        got = blender_io.evaluated_vertices(obj, 1 + t)
        err = np.abs(got - expect[t]).max() / bl
        assert err < TOL, (t, err)


def test_autorig_refuses_bad_targets(shipped_template):
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    bpy.context.scene.collection.objects.link(cam)
    with pytest.raises(KirinError, match="not a mesh"):
        autorig.check_rig_target(cam)
    with pytest.raises(KirinError, match="Select a mesh"):
        autorig.check_rig_target(None)
    obj = _asset(shipped_template, np.random.default_rng(1))
    obj.modifiers.new("Armature", "ARMATURE")
    with pytest.raises(KirinError, match="already rigged"):
        autorig.rig_object(obj, shipped_template)
    assert len(bpy.data.armatures) == 0 and len(obj.vertex_groups) == 0


def test_apply_rig_failure_leaves_scene_unchanged(shipped_template, monkeypatch):
    obj = _asset(shipped_template, np.random.default_rng(2))
    obj.vertex_groups.new(name="UserGroup")
    rig = autorig.compute_rig(obj, shipped_template)

    def boom(*a, **k):
        raise KirinError("simulated failure")
    monkeypatch.setattr(blender_io, "skin_to_armature", boom)
    with pytest.raises(KirinError, match="simulated"):
        autorig.apply_rig(obj, rig)
    assert [g.name for g in obj.vertex_groups] == ["UserGroup"]
    assert len(bpy.data.armatures) == 0 and obj.parent is None and not obj.modifiers
