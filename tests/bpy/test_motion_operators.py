"""Generate / Load Motion / takes / Export operators in background mode (synchronous paths) and their bad input."""
from __future__ import annotations

from pathlib import Path

import bpy
import pytest

import kirin_addon
from kirin_addon import blender_io, export, takes

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def rig(shipped_template):
    kirin_addon.register()
    j = shipped_template.rest_joints(None)
    arm, mesh = blender_io.rigged_mesh("Kirin", shipped_template.v_template, shipped_template.faces,
                                       shipped_template.weights, j)
    bpy.context.view_layer.objects.active = arm
    yield arm, mesh
    kirin_addon.unregister()


@pytest.fixture
def walk_file(shipped_template, tmp_path):
    from kirin_core.motion.clip import MotionClip
    from kirin_core.motion.walk_cycle import walk_cycle
    j = shipped_template.rest_joints(None)
    r, t = walk_cycle(j, 1.0, 20)
    return MotionClip.from_matrices(20, r, t, j).save(tmp_path / "walk.npz")


def test_generate_bad_input_and_availability(rig):
    scene = bpy.context.scene
    scene.kirin.prompt = "   "
    with pytest.raises(RuntimeError, match="prompt is empty"):
        bpy.ops.kirin.generate()
    scene.kirin.prompt = "a horse trots"
    scene.kirin.use_image, scene.kirin.image_path = True, "/nonexistent/horse.png"
    with pytest.raises(RuntimeError, match="does not exist"):
        bpy.ops.kirin.generate()
    scene.kirin.use_image = False
    if not (ROOT / "models" / "kirin_denoiser.onnx").exists():
        with pytest.raises(RuntimeError, match="denoiser model .* is missing"):
            bpy.ops.kirin.generate()
        assert not takes.takes_of(rig[0])
    else:
        scene.kirin.seconds, scene.kirin.variations = 2.0, 2
        assert bpy.ops.kirin.generate() == {"FINISHED"}
        assert len(takes.takes_of(rig[0])) == 2


def test_generate_needs_a_rig(rig):
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    bpy.context.collection.objects.link(cam)
    bpy.context.view_layer.objects.active = cam
    with pytest.raises(RuntimeError, match="Select a Kirin rig"):
        bpy.ops.kirin.generate()


def test_load_motion_takes_nla_and_export(rig, walk_file, tmp_path):
    arm, mesh = rig
    assert bpy.ops.kirin.load_motion(filepath=str(walk_file)) == {"FINISHED"}
    assert bpy.ops.kirin.load_motion(filepath=str(walk_file)) == {"FINISHED"}
    names = [a.name for a in takes.takes_of(arm)]
    assert len(names) == 2 and arm.animation_data.action.name == names[1]
    assert bpy.ops.kirin.take_use(action=names[0]) == {"FINISHED"}
    assert arm.animation_data.action.name == names[0]
    assert bpy.ops.kirin.take_push_nla(action=names[1]) == {"FINISHED"}
    assert [t.name for t in arm.animation_data.nla_tracks] == [names[1]]
    assert bpy.ops.kirin.take_delete(action=names[1]) == {"FINISHED"}
    assert [a.name for a in takes.takes_of(arm)] == [names[0]]
    with pytest.raises(RuntimeError, match="no take named"):
        bpy.ops.kirin.take_use(action="nope")
    with pytest.raises(RuntimeError, match="does not exist"):
        bpy.ops.kirin.load_motion(filepath=str(tmp_path / "none.bvh"))
    p = bpy.context.scene.kirin
    p.export_format, p.export_engine, p.export_path = "FBX", "unity", str(tmp_path / "horse.fbx")
    assert bpy.ops.kirin.export() == {"FINISHED"}
    assert export.inspect_fbx(tmp_path / "horse.fbx")["bones"] == 35


def test_export_to_an_unwritable_place(rig, tmp_path):
    (tmp_path / "f").write_text("")
    p = bpy.context.scene.kirin
    p.export_path = str(tmp_path / "f" / "x.glb")
    with pytest.raises(RuntimeError, match="not a folder"):
        bpy.ops.kirin.export()


def test_render_reference_leaves_the_scene_as_before(rig):
    arm, mesh = rig
    scene = bpy.context.scene
    before = (scene.camera, scene.render.engine, scene.render.resolution_x, len(bpy.data.objects),
              len(bpy.data.cameras))
    assert bpy.ops.kirin.render_reference() == {"FINISHED"}
    path = Path(scene.kirin.image_path)
    assert path.is_file() and path.stat().st_size > 1000
    from PIL import Image
    im = Image.open(path)
    assert im.size == (384, 384) and len(set(im.convert("L").getdata())) > 10      # a picture, not a blank
    assert (scene.camera, scene.render.engine, scene.render.resolution_x, len(bpy.data.objects),
            len(bpy.data.cameras)) == before
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    bpy.context.collection.objects.link(cam)
    bpy.context.view_layer.objects.active = cam
    with pytest.raises(RuntimeError, match="Select the animal"):
        bpy.ops.kirin.render_reference()
