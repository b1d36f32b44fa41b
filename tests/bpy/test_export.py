"""Export: GLB and FBX with the engine presets; the FBX re-imports with 35 bones and the same frames; the GLB passes
the Khronos glTF-Validator with 0 errors and plays in three.js in headless Chromium (screenshot)."""
from __future__ import annotations

import sys
from pathlib import Path

import bpy
import numpy as np
import pytest

from kirin_addon import blender_io, export
from kirin_core.body import rotations as rot

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
import webcheck  # noqa: E402

FPS = 20


def _animal(model, seconds=2.0):
    from kirin_core.motion.walk_cycle import walk_cycle
    verts = model.shaped_vertices("horse")
    joints = model.rest_joints(vertices=verts)
    verts, joints = verts - [0, 0, verts[:, 2].min()], joints - [0, 0, verts[:, 2].min()]
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = FPS, 1.0
    arm, mesh = blender_io.rigged_mesh("Kirin_horse", verts, model.faces, model.weights, joints)
    rot, root = walk_cycle(joints, seconds, fps=FPS)
    action = blender_io.bake_motion(arm, rot, root, fps=FPS, action_name="Kirin_horse_walk")
    return arm, mesh, action, len(rot)


def test_fbx_reimports_with_35_bones_and_same_frames(shipped_template, tmp_path):
    arm, mesh, action, n = _animal(shipped_template)
    path = export.export_fbx(tmp_path / "horse.fbx", objects=[arm, mesh])
    info = export.inspect_fbx(path)
    assert info["bones"] == 35 and info["armatures"] == 1
    assert not any(b.endswith("_end") for b in info["bone_names"])          # no leaf bones
    assert set(info["bone_names"]) == set(blender_io.JOINT_NAMES)
    assert info["frames"] == n and info["meshes"] == 1 and info["vertex_groups"] == 35


@pytest.mark.parametrize("engine", sorted(export.ENGINE_PRESETS))
def test_engine_presets_export_both_formats(engine, shipped_template, tmp_path):
    arm, mesh, action, n = _animal(shipped_template, seconds=1.0)
    action["kirin_loop"] = True
    arm_name = arm.name
    for fmt in ("glb", "fbx"):
        p = export.export_asset(tmp_path / f"a_{engine}", fmt=fmt, engine=engine, objects=[arm, mesh])
        assert p.suffix == f".{fmt}" and p.stat().st_size > 10_000
        assert arm.name == arm_name and action.name == "Kirin_horse_walk"       # temporary renames undone
    info = export.inspect(tmp_path / f"a_{engine}.{export.ENGINE_PRESETS[engine]['format']}")
    assert info["bones"] == 35 and info["frames"] == n
    if engine == "godot":
        assert any(a.endswith("-loop") for a in info["actions"])


def test_export_refuses_overwrite_and_bad_folder(shipped_template, tmp_path):
    arm, mesh, _, _ = _animal(shipped_template, seconds=0.5)
    p = export.export_glb(tmp_path / "x.glb", objects=[arm, mesh])
    with pytest.raises(export.KirinError, match="already exists"):
        export.export_glb(p, objects=[arm, mesh])
    (tmp_path / "file").write_text("x")
    with pytest.raises(export.KirinError, match="not a folder"):
        export.export_fbx(tmp_path / "file" / "y.fbx", objects=[arm, mesh])
    with pytest.raises(export.KirinError, match="Unknown engine"):
        export.export_asset(tmp_path / "z.glb", engine="cryengine", objects=[arm, mesh])


@pytest.fixture
def glb(shipped_template, tmp_path):
    arm, mesh, _, n = _animal(shipped_template)
    return export.export_asset(tmp_path / "horse.glb", engine="threejs", objects=[arm, mesh]), n


def test_glb_passes_khronos_validator(glb):
    why = webcheck.missing()
    if why:
        pytest.skip(why)
    rep = webcheck.validate_glb(glb[0])
    assert rep["errors"] == 0, rep["messages"]
    assert rep["info"]["animationCount"] == 1 and rep["info"]["hasSkins"]


def test_glb_plays_in_threejs_headless_chromium(glb, tmp_path):
    why = webcheck.missing(need_browser=True)
    if why:
        pytest.skip(why)
    res = webcheck.threejs_check(glb[0], screenshot=tmp_path / "threejs.png")
    assert res["ok"], res.get("error")
    assert res["skinned"] == 1 and res["bones"] == 35 and res["animations"] == 1
    assert abs(res["duration"] - (glb[1] - 1) / FPS) <= 1 / FPS + 1e-3 and res["tracks"] >= 35   # ±1 frame: the glTF exporter's sampled end
    assert res["moved"] > 1e-3 and res["maxInfluences"] == 4                  # the clip really plays
    assert res["screenshot"] and Path(res["screenshot"]).stat().st_size > 5_000


def _skinned_positions(path, pose_seed=0):
    """Every vertex of the GLB's skinned mesh placed by its own skin under one random pose of five joints."""
    from kirin_core import gltf
    g = gltf.load_gltf(path)
    mesh, skin = g.mesh(0), g.skins[0]
    rng = np.random.default_rng(pose_seed)
    local = [n.local_matrix for n in g.nodes]
    for n in g.nodes:
        if n.name in ("LLeg1", "RLeg2", "Neck", "Tail3", "Spine2"):
            a = rng.normal(size=3) * 0.4
            local[n.index][:3, :3] = local[n.index][:3, :3] @ rot.axis_angle_to_matrix(a)
    m = g.world_matrices(local)[skin.joints] @ skin.inverse_bind_matrices
    p = np.c_[mesh.positions, np.ones(len(mesh.positions))]
    out = sum(mesh.weights[:, k, None] * np.einsum("vij,vj->vi", m[mesh.joints[:, k]], p) for k in range(4))
    return g, mesh, out[:, :3]


def _ours_and_blenders(tmp_path, monkeypatch, arm, mesh):
    """The same objects exported twice: with Kirin's numpy skin (the add-on's way; it puts the scene back, checked by
    the caller) and with Blender's own exporter skin (the numpy step switched off)."""
    from contextlib import contextmanager
    ours = export.export_glb(tmp_path / "ours.glb", objects=[arm, mesh])

    @contextmanager
    def blenders_own(objects, skinned, deform_only=False):
        yield []
    monkeypatch.setattr(export.export_skin, "skins_written_after", blenders_own)
    return ours, export.export_glb(tmp_path / "theirs.glb", objects=[arm, mesh])


def test_numpy_skin_matches_blenders_own_and_leaves_the_scene_as_it_was(shipped_template, tmp_path, monkeypatch):
    """The skin kirin_core.gltf_skin writes after the export deforms every vertex as the skin Blender's exporter
    writes (same file otherwise), and the temporary attribute and unset modifier are put back."""
    arm, mesh, _, _ = _animal(shipped_template, seconds=0.5)
    ours, theirs = _ours_and_blenders(tmp_path, monkeypatch, arm, mesh)
    assert [m.object for m in mesh.modifiers if m.type == "ARMATURE"] == [arm]
    assert "_KIRIN_VERTEX" not in mesh.data.attributes
    g1, m1, p1 = _skinned_positions(ours)
    g2, m2, p2 = _skinned_positions(theirs)
    assert "_KIRIN_VERTEX" not in g1.doc["meshes"][0]["primitives"][0]["attributes"]
    assert len(g1.skins[0].joints) == len(g2.skins[0].joints) == 35
    size = np.ptp(p2, 0).max()
    assert np.abs(m1.positions - m2.positions).max() < 1e-6
    assert np.abs(p1 - p2).max() < 1e-5 * size
    assert np.abs(p1 - m1.positions).max() > 0.01 * size           # the pose did move the animal
    assert g1.nodes[g1.skinned_mesh_node()].parent == -1
    assert abs(ours.stat().st_size - theirs.stat().st_size) < 0.01 * theirs.stat().st_size


def test_a_vertex_without_weights_rides_a_neutral_bone(shipped_template, tmp_path):
    from kirin_core.gltf_skin import NEUTRAL_BONE
    arm, mesh, _, _ = _animal(shipped_template, seconds=0.5)
    for vg in mesh.vertex_groups:
        vg.remove([0])
    path = export.export_glb(tmp_path / "n.glb", objects=[arm, mesh])
    g, m, posed = _skinned_positions(path)
    names = [g.nodes[j].name for j in g.skins[0].joints]
    assert names[-1] == NEUTRAL_BONE and len(names) == 36
    lone = np.flatnonzero(m.joints[:, 0] == 35)
    assert len(lone) >= 1 and np.allclose(m.weights[lone, 0], 1.0)
    assert np.abs(posed[lone] - m.positions[lone]).max() < 1e-6      # it stays where it was, as in Blender


def test_numpy_skin_on_an_artists_mesh_with_several_materials(tmp_path, monkeypatch):
    """A mesh the template was not built on in the way users bring them: the Quaternius deer, auto-rigged, seven
    materials (seven primitives) and vertex colours — the skin written after the export deforms every primitive as
    Blender's own skin does."""
    from kirin_addon import autorig
    from kirin_addon.import_mesh import import_mesh_file
    from kirin_core.data.quaternius import data_dir
    deer = data_dir() / "Deer.glb"
    if not deer.exists():
        pytest.skip("the shared Quaternius meshes are not here")
    obj = import_mesh_file(deer, strip_rig=True, apply_transform=True)
    arm = autorig.apply_rig(obj, autorig.compute_rig(obj, None, None, "clean"), force=True)
    ours, theirs = _ours_and_blenders(tmp_path, monkeypatch, arm, obj)
    g1, m1, p1 = _skinned_positions(ours)
    _, _, p2 = _skinned_positions(theirs)
    prims = g1.doc["meshes"][0]["primitives"]
    assert len(prims) >= 2 and all({"JOINTS_0", "WEIGHTS_0"} <= set(p["attributes"]) for p in prims)
    assert not any(k.startswith("_") for p in prims for k in p["attributes"])
    assert np.abs(p1 - p2).max() < 1e-5 * np.ptp(p2, 0).max()
