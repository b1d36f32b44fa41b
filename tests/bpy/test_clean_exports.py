"""Clean exports (issue 19 §1), each read back from the file itself: an imported rig leaves nothing behind (no stale
actions, armature data or empty importer collections, and the Import operator does not crash); every GLB passes the
Khronos validator with 0 errors and 0 warnings and its clips start at t = 0; every FBX names its takes as the takes
(Godot's loop suffix kept), starts them at 0, keeps ≤ 4 weights per vertex and has the GLB's frame count; the Unity
FBX has no rotation on any node and re-imports to the same animal."""
from __future__ import annotations

import json
import struct
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest

from kirin_addon import blender_io, export, takes
from kirin_addon.import_mesh import import_mesh_file

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
import webcheck  # noqa: E402

QUATERNIUS = ROOT.parent / "shared" / "data" / "quaternius"
CLIP_FPS, SCENE_FPS = 20, 30          # a 20 fps clip in a 30 fps scene: the case whose frame counts disagreed


def _animal(model, seconds: float = 2.0, loop_take: bool = True):
    """A template horse with two takes (a walk, looped, and a still stand) baked at 30 fps from 20 fps clips."""
    from kirin_core.motion.walk_cycle import walk_cycle
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = SCENE_FPS, 1.0
    verts = model.shaped_vertices("horse")
    joints = model.rest_joints(vertices=verts)
    verts, joints = verts - [0, 0, verts[:, 2].min()], joints - [0, 0, verts[:, 2].min()]
    arm, mesh = blender_io.rigged_mesh("Horse", verts, model.faces, model.weights, joints)
    rot, root = walk_cycle(joints, seconds, fps=CLIP_FPS)
    stand = blender_io.bake_motion(arm, np.repeat(rot[:1], 15, 0), root[:1].repeat(15, 0), fps=CLIP_FPS,
                                   action_name="Horse_stand")
    walk = blender_io.bake_motion(arm, rot, root, fps=CLIP_FPS, action_name="Horse_walk")
    for action, loop in ((stand, False), (walk, loop_take)):
        action["kirin_take"], action["kirin_armature"], action["kirin_loop"] = True, arm.name, loop
    takes.use_take(arm, walk)
    return arm, mesh, len(rot)


def _glb_json(path: Path) -> dict:
    data = Path(path).read_bytes()
    length, kind = struct.unpack_from("<II", data, 12)
    assert kind == 0x4E4F534A
    return json.loads(data[20:20 + length])


def _fbx_raw(path: Path) -> dict:
    """Takes (name → (start, stop) in seconds) and each Model node's type and Lcl Rotation, from the file's bytes
    (Blender's own FBX parser, not its importer)."""
    from io_scene_fbx import parse_fbx
    root, _ = parse_fbx.parse(str(path))
    out = {"takes": {}, "models": {}}
    ticks = 46186158000
    for elem in root.elems:
        if elem.id == b"Takes":
            for take in (e for e in elem.elems if e.id == b"Take"):
                local = next(e for e in take.elems if e.id == b"LocalTime")
                out["takes"][take.props[0].decode()] = (local.props[0] / ticks, local.props[1] / ticks)
        if elem.id == b"Objects":
            for model in (e for e in elem.elems if e.id == b"Model"):
                name = model.props[1].split(b"\x00")[0].decode()
                rot = [0.0, 0.0, 0.0]
                for props in (e for e in model.elems if e.id == b"Properties70"):
                    for p in props.elems:
                        if p.props and p.props[0] == b"Lcl Rotation":
                            rot = list(p.props[4:7])
                out["models"][name] = (model.props[2].decode(), rot)
    return out


def _write_rigged_glb(model, path: Path, extra_actions: int = 3) -> Path:
    """A rigged GLB that carries clips of its own (what an artist's marketplace file brings)."""
    arm, mesh, _ = _animal(model, seconds=1.0)
    for k in range(extra_actions):
        a = blender_io.bake_motion(arm, np.repeat(np.eye(3)[None, None], 2, 0).repeat(35, 1), fps=CLIP_FPS,
                                   action_name=f"Old_{k}")
        a.use_fake_user = True
    return export.export_glb(path, objects=[arm, mesh], overwrite=True)


def test_imported_rig_leaves_no_actions_armatures_or_empty_collections(shipped_template, tmp_path):
    src = _write_rigged_glb(shipped_template, tmp_path / "rigged.glb")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    obj = import_mesh_file(src, strip_rig=True)
    assert [o.name for o in bpy.data.objects] == [obj.name]
    assert len(bpy.data.actions) == 0 and len(bpy.data.armatures) == 0
    assert [c.name for c in bpy.data.collections if not c.all_objects] == []
    assert len(obj.vertex_groups) == 0 and not any(m.type == "ARMATURE" for m in obj.modifiers)
    # refused (not stripped): nothing at all is left, and the advice is the caller's own wording
    bpy.ops.wm.read_factory_settings(use_empty=True)
    with pytest.raises(export.KirinError, match="tick the box"):
        import_mesh_file(src, rig_hint="tick the box")
    assert len(bpy.data.objects) == len(bpy.data.actions) == len(bpy.data.collections) == 0


def test_import_operator_replaces_a_files_rig(shipped_template, tmp_path):
    """The add-on's Import with "Replace File's Rig" on rigged GLBs (it crashed on select_set of a removed object)."""
    import kirin_addon
    files = sorted(QUATERNIUS.glob("*.glb"))[:3] or [_write_rigged_glb(shipped_template, tmp_path / "r.glb")]
    kirin_addon.register()
    try:
        for path in files:
            bpy.ops.wm.read_factory_settings(use_empty=True)
            assert bpy.ops.kirin.import_mesh(filepath=str(path), strip_rig=True) == {"FINISHED"}
            assert [o.type for o in bpy.data.objects] == ["MESH"] and len(bpy.data.actions) == 0, path.name
            assert bpy.context.view_layer.objects.active == bpy.data.objects[0]
            with pytest.raises(RuntimeError, match="Replace File's Rig"):
                bpy.ops.kirin.import_mesh(filepath=str(path), strip_rig=False)
    finally:
        kirin_addon.unregister()


@pytest.mark.parametrize("engine", [None, *sorted(export.ENGINE_PRESETS)])
def test_glb_has_no_validator_warnings_and_clips_from_zero(engine, shipped_template, tmp_path):
    why = webcheck.missing()
    if why:
        pytest.skip(why)
    arm, mesh, _ = _animal(shipped_template, seconds=1.0)
    path = export.export_asset(tmp_path / "h.glb", fmt="glb", engine=engine, objects=[arm, mesh])
    rep = webcheck.validate_glb(path)
    assert rep["errors"] == 0 and rep["warnings"] == 0, rep["messages"]
    gltf = _glb_json(path)
    names = sorted(a["name"] for a in gltf["animations"])
    assert names == (["Horse_stand", "Horse_walk-loop"] if engine == "godot" else ["Horse_stand", "Horse_walk"])
    starts = [gltf["accessors"][s["input"]]["min"][0] for a in gltf["animations"] for s in a["samplers"]]
    assert max(starts) < 1e-6
    skinned = [i for i, n in enumerate(gltf["nodes"]) if "skin" in n]
    roots = set(gltf["scenes"][0]["nodes"])
    assert skinned and all(i in roots for i in skinned)             # skinned meshes are root nodes
    assert arm.name in bpy.data.objects and mesh.parent == arm      # the scene is as it was


@pytest.mark.parametrize("engine", [None, *sorted(export.ENGINE_PRESETS)])
def test_fbx_takes_named_from_zero_four_weights_same_frames_as_glb(engine, shipped_template, tmp_path):
    arm, mesh, _ = _animal(shipped_template)
    weights_before = blender_io.vertex_group_weights(mesh)
    assert (weights_before > 0).sum(1).max() > 4                    # the template's skin has more than 4 somewhere
    fbx = export.export_asset(tmp_path / "h.fbx", fmt="fbx", engine=engine, objects=[arm, mesh])
    glb = export.export_asset(tmp_path / "h.glb", fmt="glb", engine=engine, objects=[arm, mesh])
    np.testing.assert_array_equal(blender_io.vertex_group_weights(mesh), weights_before)   # artist's weights kept
    assert mesh.data.name == "Horse" and len(bpy.data.meshes) == 1 and len(bpy.data.armatures) == 1
    raw = _fbx_raw(fbx)
    walk = "Horse_walk-loop" if engine == "godot" else "Horse_walk"
    assert sorted(raw["takes"]) == sorted(["Horse_stand", walk])
    walk_action = bpy.data.actions["Horse_walk"]
    lo, hi = walk_action.frame_range
    assert raw["takes"][walk][0] == 0.0
    assert raw["takes"][walk][1] == pytest.approx((hi - lo) / SCENE_FPS, abs=1e-6)
    if engine == "unity":       # the axis change is in the data: no rotation on any node of the file
        rots = {n: r for n, (kind, r) in raw["models"].items() if kind in ("Null", "Mesh")}
        assert rots and all(np.abs(r).max() < 1e-3 for r in rots.values()), rots
    info_glb = export.inspect_glb(glb)
    info = export.inspect_fbx(fbx)
    skinned = [o for o in bpy.data.objects if o.type == "MESH" and len(o.vertex_groups)]
    assert max(sum(1 for g in v.groups if g.weight > 0) for v in skinned[0].data.vertices) <= 4
    sums = blender_io.vertex_group_weights(skinned[0]).sum(1)
    np.testing.assert_allclose(sums, 1.0, atol=1e-4)                  # renormalised
    assert info["frames"] == info_glb["frames"] == int(hi - lo) + 1


def test_unity_fbx_reimports_to_the_same_animal(shipped_template, tmp_path):
    """The bones' baked axis change is right: the re-imported mesh, posed by the take, is where ours is."""
    arm, mesh, _ = _animal(shipped_template)
    frame = 12
    ours = blender_io.evaluated_vertices(mesh, frame)
    height = np.ptp(ours[:, 2])
    path = export.export_asset(tmp_path / "u.fbx", engine="unity", objects=[arm, mesh])
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.fps = SCENE_FPS
    bpy.ops.import_scene.fbx(filepath=str(path), use_anim=True, automatic_bone_orientation=False)
    back = [o for o in bpy.data.objects if o.type == "MESH" and len(o.vertex_groups)][0]
    arm_back = [o for o in bpy.data.objects if o.type == "ARMATURE"][0]
    takes.use_take(arm_back, next(a for a in bpy.data.actions if a.name.endswith("|Horse_walk")))
    theirs = blender_io.evaluated_vertices(back, frame)
    # (4 weights instead of up to 11: a few mm on a 1.5 m horse)
    assert np.abs(theirs - ours).max() / height < 0.02


def test_bake_keys_whole_frames_first_and_last_kept(shipped_template):
    arm, _, n = _animal(shipped_template)
    action = bpy.data.actions["Horse_walk"]
    frames = np.array([k.co[0] for k in blender_io.action_fcurves(action)[0].keyframe_points])
    np.testing.assert_array_equal(frames, np.round(frames))
    assert len(frames) == int(np.floor((n - 1) * SCENE_FPS / CLIP_FPS + 0.5)) + 1 and frames[0] == 1   # half up


@pytest.mark.parametrize("style", ["blender", "unreal"])
def test_side_suffixed_bone_names_with_a_bone_map(style, shipped_template, tmp_path):
    from kirin_core.body.skeleton import JOINT_NAMES, styled_joint_names
    arm, mesh, _ = _animal(shipped_template, seconds=1.0)
    paths_before = sorted(fc.data_path for a in bpy.data.actions for fc in blender_io.action_fcurves(a))
    names = styled_joint_names(style)
    glb = export.export_asset(tmp_path / "s.glb", engine="threejs", objects=[arm, mesh], bone_names=style)
    fbx = export.export_asset(tmp_path / "s.fbx", engine="unreal", objects=[arm, mesh], bone_names=style)
    # the scene is back as it was: SMAL names on bones, groups and every take's paths
    assert {b.name for b in arm.data.bones} == set(JOINT_NAMES)
    assert {g.name for g in mesh.vertex_groups} == set(JOINT_NAMES)
    assert sorted(fc.data_path for a in bpy.data.actions for fc in blender_io.action_fcurves(a)) == paths_before
    for path in (glb, fbx):
        bone_map = json.loads(path.with_suffix(".bonemap.json").read_text())["bones"]
        assert bone_map == dict(zip(JOINT_NAMES, names))
        info = export.inspect(path)
        assert set(info["bone_names"]) == set(names)
        skinned = [o for o in bpy.data.objects if o.type == "MESH" and len(o.vertex_groups)][0]
        assert {g.name for g in skinned.vertex_groups} == set(names)
        arm_back = [o for o in bpy.data.objects if o.type == "ARMATURE"][0]
        for action in bpy.data.actions:          # every take still drives the renamed bones
            bones = {fc.data_path.split('"')[1] for fc in blender_io.action_fcurves(action)
                     if fc.data_path.startswith("pose.bones")}
            assert bones and bones <= set(arm_back.data.bones.keys()), action.name
    if style == "blender":                        # Blender's own mirror understands them
        assert bpy.utils.flip_name("FrontLeg1.L") == "FrontLeg1.R" and "FrontLeg1.L" in names
    gltf = _glb_json(glb)
    nodes = {n.get("name") for n in gltf["nodes"]}
    assert set(names) <= nodes
    why = webcheck.missing()
    if not why:
        rep = webcheck.validate_glb(glb)
        assert rep["errors"] == 0 and rep["warnings"] == 0, rep["messages"]


def test_unknown_bone_name_style_writes_nothing(shipped_template, tmp_path):
    arm, mesh, _ = _animal(shipped_template, seconds=0.5)
    with pytest.raises(export.KirinError, match="bone-name style"):
        export.export_asset(tmp_path / "x.glb", objects=[arm, mesh], bone_names="maya")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("variant", ["root_motion", "in_place"])
def test_ground_bone_carries_the_travel_and_the_scene_is_left_as_it_was(variant, shipped_template, tmp_path):
    arm, mesh, _ = _animal(shipped_template)
    frame = 40
    ours = blender_io.evaluated_vertices(mesh, frame)
    first = blender_io.evaluated_vertices(mesh, 1)
    keys_before = {a.name: [tuple(k.co) for fc in blender_io.action_fcurves(a) for k in fc.keyframe_points]
                   for a in bpy.data.actions}
    glb = export.export_asset(tmp_path / "g.glb", engine="unity", objects=[arm, mesh], ground=variant)
    fbx = export.export_asset(tmp_path / "g.fbx", engine="unreal", objects=[arm, mesh], ground=variant)
    assert "ground" not in arm.data.bones and arm.data.bones["root"].parent is None
    assert {a.name: [tuple(k.co) for fc in blender_io.action_fcurves(a) for k in fc.keyframe_points]
            for a in bpy.data.actions} == keys_before
    np.testing.assert_allclose(blender_io.evaluated_vertices(mesh, frame), ours, atol=1e-6)
    travel = np.linalg.norm(ours.mean(0)[:2] - first.mean(0)[:2])
    assert travel > 0.5                                               # the walk really travels
    for path in (glb, fbx):
        export.inspect(path)
        arm_back = [o for o in bpy.data.objects if o.type == "ARMATURE"][0]
        bones = arm_back.data.bones
        assert bones["root"].parent.name == "ground" and bones["ground"].parent is None
        assert abs((arm_back.matrix_world @ bones["ground"].head_local)[2]) < 1e-4     # on the floor
        takes.use_take(arm_back, next(a for a in bpy.data.actions if a.name.endswith("Horse_walk")))
        back = [o for o in bpy.data.objects if o.type == "MESH" and len(o.vertex_groups)][0]
        f0 = int(min(a.frame_range[0] for a in bpy.data.actions))
        fps_back = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base   # (the importer's scene)
        theirs = blender_io.evaluated_vertices(back, f0 + (frame - 1) * fps_back / SCENE_FPS)
        ground_moved = np.linalg.norm(np.array(arm_back.pose.bones["ground"].location))
        if variant == "root_motion":               # same animal in the same place, the travel on the ground bone
            assert np.abs(theirs - ours).max() / np.ptp(ours[:, 2]) < 0.02, path.suffix
            assert ground_moved > 0.5 * travel
        else:                                      # stays over its first spot; the ground does not move
            assert np.linalg.norm(theirs.mean(0)[:2] - first.mean(0)[:2]) < 0.25 * travel, path.suffix
            assert ground_moved < 1e-4


def test_threejs_plays_the_ground_bone_and_side_named_glb(shipped_template, tmp_path):
    why = webcheck.missing(need_browser=True)
    if why:
        pytest.skip(why)
    arm, mesh, _ = _animal(shipped_template)
    bpy.data.actions.remove(bpy.data.actions["Horse_stand"])          # (the page plays the first clip)
    path = export.export_asset(tmp_path / "g.glb", engine="threejs", objects=[arm, mesh], bone_names="blender",
                               ground="root_motion")
    res = webcheck.threejs_check(path)
    assert res["ok"], res.get("error")
    assert res["skinned"] == 1 and res["bones"] == 36 and res["animations"] == 1 and res["maxInfluences"] == 4
    assert res["moved"] > 1e-3
