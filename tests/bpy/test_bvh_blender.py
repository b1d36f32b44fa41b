"""Blender's own BVH importer reads Kirin's BVH export with the same joint positions as Kirin's FK.

Kirin writes BVH with Y up and the animal facing +Z (file axes; ``kirin_core.motion.bvh``); Blender's
``bpy.ops.import_anim.bvh`` with its default ``axis_forward='-Z', axis_up='Y'`` must then put every pose-bone head,
in world space, where ``MotionClip.joint_positions`` puts the joint in Kirin's Z-up, −Y-forward frame.
"""
from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from kirin_core.body.skeleton import JOINT_NAMES  # noqa: E402
from kirin_core.motion.bvh import write_bvh  # noqa: E402
from motion_helpers import smooth_clip  # noqa: E402

TOL = 1e-4          # of the body length


@pytest.fixture(autouse=True)
def _empty_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield
    bpy.ops.wm.read_factory_settings(use_empty=True)


@pytest.mark.parametrize("order", ["ZXY", "XYZ"])
def test_blender_bvh_import_matches_kirin_fk(tmp_path, order):
    clip = smooth_clip(31, num_frames=24, fps=20.0, joint_amp=0.8, turn_rate=1.2)
    path = write_bvh(clip, tmp_path / "clip.bvh", euler_order=order)
    assert bpy.ops.import_anim.bvh(filepath=str(path)) == {"FINISHED"}
    arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    assert len(arms) == 1
    arm = arms[0]
    assert {b.name for b in arm.data.bones} == set(JOINT_NAMES)
    scene = bpy.context.scene
    want = clip.joint_positions()
    tol = TOL * clip.body_length()
    for f in (0, 5, 11, 23):
        scene.frame_set(1 + f)                      # BVH frame f lands on scene frame frame_start + f
        ev = arm.evaluated_get(bpy.context.evaluated_depsgraph_get())
        mw = np.array(ev.matrix_world)
        heads = np.array([list(ev.pose.bones[n].head) for n in JOINT_NAMES])
        world = heads @ mw[:3, :3].T + mw[:3, 3]
        err = np.linalg.norm(world - want[f], axis=-1)
        assert err.max() < tol, f"frame {f}: joint {JOINT_NAMES[int(err.argmax())]} off by {err.max():.2e} m"
