"""`kirin retarget`: Kirin takes and foreign animation on the user's own rig (its bones, rest pose and skin kept),
checked by reading the written file back into Blender; Rigify's quadruped metarigs; bad input (one sentence, exit 2,
nothing written)."""
from __future__ import annotations

import json

import bpy
import numpy as np
import pytest

from kirin_addon import retarget_rig as RR
from kirin_addon import cli
from kirin_core.data.quaternius import data_dir
from kirin_core.motion import bone_map as BM
from kirin_core.motion.clip import MotionClip
from kirin_core.motion.retarget import clip_onto_rig, hip_to_paw_length
from kirin_core.motion.walk_cycle import walk_cycle
from bpy_rigs import chain_armature, rigify_metarig  # noqa: E402

needs_quaternius = pytest.mark.skipif(not (data_dir() / "Horse.glb").is_file(), reason="shared Quaternius data missing")
FPS = 20


@pytest.fixture(scope="module")
def walk_npz(tmp_path_factory):
    from kirin_core.body.model import load_default_model
    model = load_default_model()
    rest = model.rest_joints(model.preset("horse"))
    path = tmp_path_factory.mktemp("clips") / "walk.npz"
    MotionClip.from_matrices(FPS, *walk_cycle(rest, 3.0), rest, name="walk").save(path)
    return path


def _reimport(path):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.fps = FPS
    return RR.import_rig_file(path)


def _scale(rig) -> float:
    return float(np.linalg.norm(rig.heads.max(0) - rig.heads.min(0)))


@needs_quaternius
@pytest.mark.parametrize("species", ["Horse", "Wolf"])
def test_kirin_clip_onto_quaternius_rig(species, walk_npz, tmp_path, capsys):
    target = data_dir() / f"{species}.glb"
    out = tmp_path / f"{species}.glb"
    assert cli.main(["retarget", str(walk_npz), "--onto", str(target), "--out", str(out), "--json"]) == 0
    report = _report(capsys)
    assert report["takes"][0]["foot_slip_mean_pct"] < 1.0 and report["takes"][0]["pose_error_max_pct"] < 1.0
    mpath = tmp_path / f"{species}.bonemap.json"
    assert out.is_file() and mpath.is_file()
    # the rig as the file had it: bone names, rest heads, skin (vertex groups)
    arm0 = _reimport(target)
    rig0 = RR.armature_skeleton(arm0, "before")
    groups0 = sorted(g.name for m in RR.skinned_meshes(arm0) for g in m.vertex_groups)
    bmap = BM.read_bone_map(mpath, rig0)
    motion = clip_onto_rig(MotionClip.from_matrices(FPS, *_clip_arrays(walk_npz)), rig0, bmap)
    arm = _reimport(out)
    rig = RR.armature_skeleton(arm, "after")
    assert rig.names == rig0.names
    assert np.abs(rig.heads - rig0.heads).max() < 1e-5 * _scale(rig0)
    assert sorted(g.name for m in RR.skinned_meshes(arm) for g in m.vertex_groups) == groups0
    assert [a.name for a in bpy.data.actions] == ["walk"]                  # only the retargeted take
    # what Blender plays is what the core computed (bone heads and rotations, every frame)
    (name, fps, g_rot, g_pos), = RR.sample_actions(arm)
    n = motion.heads.shape[0]
    assert name == "walk" and fps == FPS and len(g_pos) == n
    assert np.abs(g_pos - motion.heads).max() < 1e-4 * _scale(rig0)
    rest_rot = np.array(arm.matrix_world)[:3, :3] @ RR.rest_matrices(arm)[:, :3, :3]
    assert np.abs(g_rot - motion.rotations @ rest_rot).max() < 1e-3


@needs_quaternius
def test_bvh_source_is_read_by_the_one_motion_reader(walk_npz, tmp_path, capsys):
    from kirin_core.motion.bvh import write_bvh
    from kirin_core.motion.clip import load_clip
    from kirin_core.pipeline import load_motion
    bvh = tmp_path / "trot_take.bvh"
    write_bvh(load_clip(walk_npz), bvh)
    clips = RR.load_source_clips(bvh)
    ref = load_motion(bvh)
    assert len(clips) == 1 and clips[0].num_frames == ref.num_frames
    np.testing.assert_allclose(clips[0].rotations, ref.rotations)
    out = tmp_path / "horse.glb"
    assert cli.main(["retarget", str(bvh), "--onto", str(data_dir() / "Horse.glb"), "--out", str(out), "--json"]) == 0
    assert _report(capsys)["takes"][0]["foot_slip_mean_pct"] < 1.0
    _reimport(out)
    assert [a.name for a in bpy.data.actions] == [clips[0].name or "trot_take"]


def _report(capsys) -> dict:
    text = capsys.readouterr().out                # (Blender's importers print to stdout too; the JSON comes last)
    return json.loads(text[text.rindex("\n{\n") + 1:] if "\n{\n" in text else text)


def _clip_arrays(path):
    from kirin_core.motion.clip import load_clip
    c = load_clip(path)
    return c.rotation_matrices(), c.root_translation, c.rest_joints


@needs_quaternius
def test_edited_map_is_used(walk_npz, tmp_path):
    target = data_dir() / "Horse.glb"
    out = tmp_path / "h.glb"
    assert cli.main(["retarget", str(walk_npz), "--onto", str(target), "--out", str(out)]) == 0
    data = json.loads((tmp_path / "h.bonemap.json").read_text())
    assert data["joints"]["LLeg1"] == "FrontUpperLeg.L" and data["source"] == "auto"
    data["joints"]["Tail7"] = None
    edited = tmp_path / "edited.json"
    edited.write_text(json.dumps(data))
    assert cli.main(["retarget", str(walk_npz), "--onto", str(target), "--out", str(out), "--map", str(edited),
                     "--overwrite"]) == 0
    again = json.loads((tmp_path / "h.bonemap.json").read_text())
    assert again["joints"]["Tail7"] is None and again["source"] == "file"


@needs_quaternius
def test_animated_glb_onto_another_rig_as_fbx(tmp_path, capsys):
    """Foreign animation in: the husky's own Walk (its skeleton, read with the automatic map) onto the horse rig."""
    out = tmp_path / "horse_walk.fbx"
    assert cli.main(["retarget", str(data_dir() / "Husky.glb"), "--take", "Walk", "--onto",
                     str(data_dir() / "Horse.glb"), "--out", str(out), "--json"]) == 0
    report = _report(capsys)
    assert [t["take"] for t in report["takes"]] == ["Walk"]
    assert report["takes"][0]["pose_error_max_pct"] < 1.0
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.fbx(filepath=str(out), use_anim=True, ignore_leaf_bones=False)
    arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    assert len(arms) == 1 and len(arms[0].data.bones) == 50
    assert any(a.name.endswith("Walk") for a in bpy.data.actions)


RIGIFY_EXPECTED = {
    "horse": {"root": "spine.002", "spine3": "spine.005", "LLeg1": "upper_arm.L", "LLeg2": "forefoot.L",
              "LLeg3": "f_toe.L", "LFoot": "f_hoof.L", "LLegBack1": "thigh.L", "LLegBack2": "lower_leg.L",
              "LLegBack3": "hind_foot.L", "LFootBack": "r_toe.L", "Head": "head", "Mouth": "jaw", "LEar": "ear.L",
              "REar": "ear.R", "Tail1": "tail.001", "Tail7": "tail.005", "RLeg1": "upper_arm.R"},
    "wolf": {"root": "spine.005", "spine3": "spine.008", "LLeg1": "front_thigh.L", "LLeg2": "front_shin.L",
             "LLeg3": "front_foot.L", "LFoot": "front_toe.L", "LLegBack1": "thigh.L", "LLegBack2": "shin.L",
             "LLegBack3": "foot.L", "LFootBack": "toe.L", "Head": "spine.011", "Mouth": "jaw", "LEar": "ear.L",
             "Tail1": "spine.003", "Tail7": "spine", "RFootBack": "toe.R"},
}


@pytest.mark.parametrize("kind", ["horse", "wolf"])
def test_rigify_quadruped_metarig(kind, walk_npz):
    """Blender's bundled Rigify animal metarigs (the names mean nothing to the map: the wolf's tail is 'spine')."""
    arm = rigify_metarig(kind)
    rig = RR.armature_skeleton(arm, f"the Rigify {kind}")
    bmap = BM.auto_bone_map(rig)
    for joint, bone in RIGIFY_EXPECTED[kind].items():
        assert bmap.joints[joint] == bone, joint
    motion = clip_onto_rig(MotionClip.from_matrices(FPS, *_clip_arrays(walk_npz)), rig, bmap)
    leg = hip_to_paw_length(motion.kirin.rest_joints)
    assert motion.foot_slip(rig)[0] / leg < 0.01 and motion.pose_errors(rig).max() / leg < 0.01
    bpy.context.scene.render.fps = FPS
    RR.bake_rig_motion(arm, motion, rig, "walk")
    (_, _, g_rot, g_pos), = RR.sample_actions(arm)
    assert np.abs(g_pos - motion.heads).max() < 1e-4 * _scale(rig)


def test_bake_keeps_each_bones_rotation_mode(walk_npz):
    """A studio rig's bones keep their rotation modes (Euler of any order, axis-angle): the keys are written in each
    bone's own mode and play the same motion as quaternions would."""
    import mathutils
    from kirin_addon.blender_io import action_fcurves
    from kirin_core.body.rotations import quat_to_blender_euler, random_rotations, matrix_to_quat
    q = matrix_to_quat(random_rotations((20,), np.random.default_rng(0)))
    for order in ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"):             # the maths against Blender's own
        e = quat_to_blender_euler(q, order)
        back = np.array([list(mathutils.Euler(v, order).to_quaternion()) for v in e])
        assert np.abs(np.abs(np.sum(back * q, -1)) - 1).max() < 1e-6          # (mathutils is float32)
    arm = rigify_metarig("wolf")
    modes = ["XYZ", "ZXY", "AXIS_ANGLE", "YZX", "QUATERNION"]
    for i, pb in enumerate(arm.pose.bones):
        pb.rotation_mode = modes[i % len(modes)]
    rig = RR.armature_skeleton(arm, "the Rigify wolf")
    motion = clip_onto_rig(MotionClip.from_matrices(FPS, *_clip_arrays(walk_npz)), rig, BM.auto_bone_map(rig))
    bpy.context.scene.render.fps = FPS
    action = RR.bake_rig_motion(arm, motion, rig, "walk")
    assert [pb.rotation_mode for pb in arm.pose.bones] == [modes[i % len(modes)] for i in range(len(arm.pose.bones))]
    paths = {fc.data_path.rsplit(".", 1)[1] for fc in action_fcurves(action, arm)}
    assert {"rotation_euler", "rotation_axis_angle", "rotation_quaternion"} <= paths
    (_, _, g_rot, g_pos), = RR.sample_actions(arm)
    assert np.abs(g_pos - motion.heads).max() < 1e-4 * _scale(rig)
    rest_rot = np.array(arm.matrix_world)[:3, :3] @ RR.rest_matrices(arm)[:, :3, :3]
    assert np.abs(g_rot - motion.rotations @ rest_rot).max() < 1e-3


def _export_armature(path):
    bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLB", export_animations=False)


def _refused(argv, capsys, *paths, match=""):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("kirin: ") and match in err, err
    for p in paths:
        assert not p.exists()
    return err


@needs_quaternius
def test_bad_input_one_sentence_nothing_written(walk_npz, tmp_path, capsys):
    horse = data_dir() / "Horse.glb"
    out = tmp_path / "o.glb"
    mp = tmp_path / "o.bonemap.json"
    # a target that is not a quadruped (Rigify's human metarig)
    rigify_metarig("human")
    human = tmp_path / "human.glb"
    _export_armature(human)
    _refused(["retarget", str(walk_npz), "--onto", str(human), "--out", str(out)], capsys, out, mp, match="biped")
    # a target whose legs cannot be found (a chain of bones)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    chain_armature(9)
    chain = tmp_path / "chain.glb"
    _export_armature(chain)
    _refused(["retarget", str(walk_npz), "--onto", str(chain), "--out", str(out)], capsys, out, mp,
             match="legs cannot be found")
    # a source without animation (a rigged file with no actions)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    rigify_metarig("wolf")
    still = tmp_path / "still.glb"
    _export_armature(still)
    _refused(["retarget", str(still), "--onto", str(horse), "--out", str(out)], capsys, out, mp,
             match="no animation")
    # a map that cannot cover the legs
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"root": "Back", "LLeg1": "FrontUpperLeg.L"}))
    _refused(["retarget", str(walk_npz), "--onto", str(horse), "--out", str(out), "--map", str(bad)], capsys, out,
             mp, match="does not cover the legs")
    # a target without an armature, an unknown format, an existing output
    _refused(["retarget", str(walk_npz), "--onto", str(walk_npz), "--out", str(out)], capsys, out, mp,
             match="not a rigged")
    _refused(["retarget", str(walk_npz), "--onto", str(horse), "--out", str(tmp_path / "o.obj")], capsys, out, mp,
             match=".glb or .fbx")
    out.write_bytes(b"keep")
    assert cli.main(["retarget", str(walk_npz), "--onto", str(horse), "--out", str(out)]) == 2
    assert "already exists" in capsys.readouterr().err and out.read_bytes() == b"keep" and not mp.exists()
