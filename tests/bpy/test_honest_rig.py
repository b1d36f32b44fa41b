"""Issue 18, "honest outcome" and "bad input", through the real entry points with the PyPI bpy module:

* `kirin rig` refuses an unusable rig (a ball) with one sentence and writes nothing; ``--force`` writes it and the
  JSON report says ``"forced": true`` and why; an animal modelled in centimetres gets the size warning;
* batch fails that job with the sentence, a forced job is written, the other jobs go on;
* the Auto-Rig operator leaves the mesh untouched, stores the reason for the Asset panel (box + Rig Anyway), and
  Rig Anyway rigs it (clearing the reason);
* the placement goes into the bones: armature (and imported mesh) objects are identity, the GLB's armature node has
  no rotation or scale, and a baked motion deforms the mesh exactly like the core's ``RigResult.animate`` on a mesh
  imported scaled ×3 and rotated;
* NaN/infinite vertices (OBJ, PLY, STL, FBX — Blender's importers would zero them), two animals far apart and a flat
  sheet are refused by `kirin rig` with one sentence and no file.
"""
from __future__ import annotations

import json
import os
import re
import struct
import subprocess
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest

import kirin_addon
from kirin_addon import autorig, blender_io, export, panels
from kirin_addon.import_mesh import IMPORTERS, import_mesh_file
from kirin_addon import cli
from kirin_core.body.rotations import axis_angle_to_matrix, geodesic_angle
from kirin_core.errors import KirinError

ROOT = Path(__file__).resolve().parents[2]
TOL = 1e-4


def _write(path: Path, verts, faces) -> Path:
    """A plain OBJ file (trimesh is not imported here: with scipy.optimize loaded, the bpy module hangs at exit after
    a glTF export)."""
    v = np.asarray(verts, float)
    f = np.asarray(faces, int) + 1
    path.write_text("".join(f"v {a!r} {b!r} {c!r}\n" for a, b, c in v) + "".join(f"f {a} {b} {c}\n" for a, b, c in f))
    return path


def _ball(rings: int = 24, segments: int = 48):
    """A closed UV sphere of radius 1: (vertices, triangles)."""
    th = np.linspace(0.0, np.pi, rings + 1)[1:-1]
    ph = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(th, ph, indexing="ij")
    v = np.concatenate([[[0, 0, 1.0]], np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1)
                        .reshape(-1, 3), [[0, 0, -1.0]]])
    ring = lambda i, j: 1 + i * segments + j % segments                          # noqa: E731
    f = [(0, ring(0, j), ring(0, j + 1)) for j in range(segments)]
    for i in range(rings - 2):
        for j in range(segments):
            f += [(ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)), (ring(i, j), ring(i + 1, j + 1), ring(i, j + 1))]
    last = len(v) - 1
    f += [(ring(rings - 2, j + 1), ring(rings - 2, j), last) for j in range(segments)]
    return v, np.array(f)


@pytest.fixture(scope="module")
def files(tmp_path_factory, shipped_template):
    d = tmp_path_factory.mktemp("honest")
    ball_v, ball_f = _ball()
    m = shipped_template
    wolf = m.shaped_vertices("wolf")
    size = float(np.ptp(wolf, 0).max())
    xs = np.linspace(0.0, 2.0, 21)
    gx, gy = np.meshgrid(xs, xs[:11])
    grid = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], 1)
    quads = [(i * 21 + j, i * 21 + j + 1, (i + 1) * 21 + j + 1, (i + 1) * 21 + j) for i in range(10) for j in range(20)]
    tris = [t for a, b, c, e in quads for t in ((a, b, c), (a, c, e))]
    return {
        "dir": d,
        "ball": _write(d / "ball.obj", ball_v, ball_f),
        "wolf_cm": _write(d / "wolf_cm.obj", 100.0 * wolf, m.faces),
        "two": _write(d / "two_wolves.obj", np.concatenate([wolf, wolf + [0.0, 2.5 * size, 0.0]]),
                      np.concatenate([m.faces, m.faces + len(wolf)])),
        "sheet": _write(d / "sheet.obj", grid, tris),
    }


def _json_tail(text: str) -> dict:
    return json.loads(text[text.index("\n{") + 1:] if not text.startswith("{") else text)


def _glb_nodes(path: Path) -> dict:
    data = path.read_bytes()
    n = struct.unpack_from("<I", data, 12)[0]
    return json.loads(data[20:20 + n])


def _assert_identity_nodes(path: Path, arm_name: str) -> None:
    doc = _glb_nodes(path)
    by_name = {nd.get("name"): nd for nd in doc["nodes"]}
    arm = by_name[arm_name]
    assert "matrix" not in arm
    np.testing.assert_allclose(arm.get("rotation", [0, 0, 0, 1]), [0, 0, 0, 1], atol=1e-6)
    np.testing.assert_allclose(arm.get("scale", [1, 1, 1]), [1, 1, 1], atol=1e-6)
    np.testing.assert_allclose(arm.get("translation", [0, 0, 0]), [0, 0, 0], atol=1e-6)
    # no joint node (the root bone included) carries a scale: the fit's s went into the bone positions
    for j in doc["skins"][0]["joints"]:
        np.testing.assert_allclose(doc["nodes"][j].get("scale", [1, 1, 1]), [1, 1, 1], atol=1e-5)
    for nd in doc["nodes"]:
        if "mesh" in nd and "skin" in nd:
            assert not any(k in nd for k in ("matrix", "rotation", "scale", "translation")), nd


# ---- kirin rig ------------------------------------------------------------------------------------------------------
def test_kirin_rig_refuses_an_unusable_rig_and_force_writes_it(files, tmp_path, capsys):
    out = tmp_path / "ball.glb"
    assert cli.main(["rig", str(files["ball"]), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("kirin: The fit does not look like a quadruped (confidence 0.")
    assert err.endswith("check the mesh is one standing four-legged animal, or rig it anyway with --force.")
    assert list(tmp_path.iterdir()) == []                                    # nothing written, no partial file
    assert cli.main(["rig", str(files["ball"]), "--out", str(out), "--force", "--json", "--check"]) == 0
    report = _json_tail(capsys.readouterr().out)
    assert report["forced"] is True and report["forced_reason"].startswith("The fit does not look like a quadruped")
    assert out.exists() and report["bones"] == 35
    _assert_identity_nodes(out, "ball_rig")


def test_kirin_rig_warns_about_an_implausible_size(files, tmp_path, capsys):
    out = tmp_path / "wolf.glb"
    assert cli.main(["rig", str(files["wolf_cm"]), "--out", str(out), "--json", "--bone-names", "unreal"]) == 0
    report = _json_tail(capsys.readouterr().out)
    assert report["forced"] is False and report["forced_reason"] is None
    size = [w for w in report["warnings"] if "implausibly large" in w]
    assert len(size) == 1 and "scaled by 0.01 (centimetres to metres), it is" in size[0], report["warnings"]
    _assert_identity_nodes(out, "wolf_cm_rig")
    # (the same run with --bone-names unreal: side-suffixed joints in the file, the map beside it)
    from kirin_core.body.skeleton import styled_joint_names
    doc = _glb_nodes(out)
    joints = {doc["nodes"][j]["name"] for j in doc["skins"][0]["joints"]}
    assert joints == set(styled_joint_names("unreal")) and "HindFoot_r" in joints
    assert json.loads(out.with_suffix(".bonemap.json").read_text())["bones"]["RFootBack"] == "HindFoot_r"


@pytest.mark.parametrize("name,msg", [("two", r"is 2 separate pieces lying far apart"),
                                      ("sheet", r"is flat, a single sheet with no volume")])
def test_kirin_rig_refuses_far_apart_parts_and_sheets(files, name, msg, tmp_path, capsys):
    out = tmp_path / "x.glb"
    assert cli.main(["rig", str(files[name]), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("kirin: ") and re.search(msg, err), err
    assert list(tmp_path.iterdir()) == []


def _nan_files(d: Path) -> list[Path]:
    (d / "nan.obj").write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nv 0 0 1\nv 1 1 1\nf 1 2 3\nf 1 2 4\nf 2 3 5\nf 1 4 5\n")
    (d / "inf.ply").write_text("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                               "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n"
                               "0 0 0\n1 0 0\n0 inf 0\n0 0 1\n3 0 1 2\n3 0 1 3\n")
    with open(d / "nan.stl", "wb") as f:
        tris = [((0, 0, 0), (1, 0, 0), (float("nan"), 1, 0)), ((0, 0, 0), (1, 0, 0), (0, 0, 1))]
        f.write(b"\0" * 80 + struct.pack("<I", len(tris)))
        for t in tris:
            f.write(struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *v) for v in t) + b"\0\0")
    # FBX: written by Blender itself from a mesh holding a NaN coordinate
    bpy.ops.wm.read_factory_settings(use_empty=True)
    me = bpy.data.meshes.new("nan")
    me.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)], [], [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)])
    me.vertices[2].co = (float("nan"), 1.0, 0.0)
    ob = bpy.data.objects.new("nan", me)
    bpy.context.scene.collection.objects.link(ob)
    bpy.ops.export_scene.fbx(filepath=str(d / "nan.fbx"))
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return [d / "nan.obj", d / "inf.ply", d / "nan.stl", d / "nan.fbx"]


def test_nan_and_infinite_vertices_are_refused_before_the_import(tmp_path, capsys):
    src = tmp_path / "in"
    src.mkdir()
    for path in _nan_files(src):
        # Blender's importer alone would zero the coordinate and import a finite-looking mesh
        IMPORTERS[path.suffix](str(path))
        co = np.concatenate([np.array([v.co for v in o.data.vertices]) for o in bpy.data.objects if o.type == "MESH"])
        assert np.all(np.isfinite(co)), path.name
        bpy.ops.wm.read_factory_settings(use_empty=True)
        with pytest.raises(KirinError, match=rf"^{path.name} has NaN or infinite vertex coordinates \(1 vertex\); "
                                             "fix or delete"):
            import_mesh_file(path)
        assert len(bpy.data.objects) == 0 and len(bpy.data.meshes) == 0          # nothing imported
        out = tmp_path / f"{path.stem}_{path.suffix[1:]}.glb"
        assert cli.main(["rig", str(path), "--out", str(out)]) == 2
        assert "NaN or infinite vertex coordinates" in capsys.readouterr().err
        assert not out.exists()


# ---- the placement goes into the bones ------------------------------------------------------------------------------
def test_placement_in_the_bones_identity_objects_and_core_parity(shipped_template, tmp_path):
    model = shipped_template
    rng = np.random.default_rng(3)
    bind = np.broadcast_to(np.eye(3), (35, 3, 3)).copy()
    for j in (7, 8, 11, 12, 17, 18, 21, 22, 15, 25):
        bind[j] = axis_angle_to_matrix(rng.normal(size=3) * 0.1)
    verts, _ = model.pose(bind, model.preset("wolf"))
    rot = axis_angle_to_matrix(np.array([0.4, -0.3, 1.9]))
    path = _write(tmp_path / "wolf_x3.obj", 3.0 * verts @ rot.T + [2.0, -1.0, 0.7], model.faces)

    obj = import_mesh_file(path, apply_transform=True)          # what `kirin rig` and batch do
    assert np.allclose(np.array(obj.matrix_world), np.eye(4))   # (the OBJ importer's 90° is in the copy's data)
    arm, rig = autorig.rig_object(obj, model)
    s, R, _ = blender_io.similarity_parts(rig.placement)
    assert abs(s - 3.0) > 1.0 and float(geodesic_angle(R, np.eye(3))) > 0.5      # s ≠ 1, R ≠ I
    assert np.allclose(np.array(arm.matrix_world), np.eye(4)) and np.allclose(np.array(obj.matrix_world), np.eye(4))
    assert obj.parent == arm
    bl = rig.fit.body_length
    # the bind pose (frame with no keys) is the mesh as given
    assert np.abs(blender_io.evaluated_vertices(obj) - rig.vertices).max() < TOL * bl
    T = 4
    motion = np.broadcast_to(np.eye(3), (T, 35, 3, 3)).copy()
    for t in range(T):
        for j in (0, 1, 7, 8, 9, 15, 16, 17, 18, 19, 25, 26):
            motion[t, j] = axis_angle_to_matrix(rng.normal(size=3) * 0.4)
    trans = rng.normal(size=(T, 3)) * 0.1
    blender_io.bake_motion(arm, motion, trans, fps=bpy.context.scene.render.fps)
    expect = rig.animate(motion, trans)
    for t in range(T):
        err = np.abs(blender_io.evaluated_vertices(obj, 1 + t) - expect[t]).max() / bl
        assert err < TOL, (t, err)
    # no root keys: the root stays where the core's zero root translation puts it
    arm.animation_data.action = None
    blender_io.bake_motion(arm, motion[:2], None, fps=bpy.context.scene.render.fps, action_name="no_root")
    assert np.abs(blender_io.evaluated_vertices(obj, 2) - rig.animate(motion[1:2])[0]).max() < TOL * bl
    out = export.export_glb(tmp_path / "wolf.glb", objects=[arm, obj])
    _assert_identity_nodes(out, arm.name)


def test_bake_keeps_world_motion_when_the_mesh_object_keeps_its_transform(shipped_template):
    """The add-on path: the user's mesh object has a rotation and scale of its own; it is kept (not applied into the
    user's data), the armature is identity, and Blender still shows the core's deformation."""
    from mathutils import Matrix
    model = shipped_template
    obj = blender_io.mesh_object_from_arrays("Dog", model.shaped_vertices("husky"), model.faces)
    m = np.eye(4)
    m[:3, :3] = axis_angle_to_matrix(np.array([0.0, 0.0, 2.2])) * 0.4
    m[:3, 3] = [0.3, 0.1, 0.0]
    obj.matrix_world = Matrix(m.tolist())
    local = np.array([v.co for v in obj.data.vertices])
    arm, rig = autorig.rig_object(obj, model)
    assert np.allclose(np.array(arm.matrix_world), np.eye(4))
    assert np.allclose(np.array(obj.matrix_world), m, atol=1e-6)                # the user's transform kept
    np.testing.assert_array_equal(np.array([v.co for v in obj.data.vertices]), local)
    motion = np.broadcast_to(np.eye(3), (2, 35, 3, 3)).copy()
    motion[:, 7] = axis_angle_to_matrix(np.array([0.5, 0.0, 0.0]))
    trans = np.array([[0.0, 0.0, 0.0], [0.2, -0.3, 0.05]])
    blender_io.bake_motion(arm, motion, trans, fps=bpy.context.scene.render.fps)
    err = np.abs(blender_io.evaluated_vertices(obj, 2) - rig.animate(motion, trans)[1]).max() / rig.fit.body_length
    assert err < TOL


# ---- the Auto-Rig operator ------------------------------------------------------------------------------------------
@pytest.fixture
def addon():
    kirin_addon.register()
    yield
    kirin_addon.unregister()


class _Layout:
    """A minimal stand-in for UILayout recording labels and operator buttons (with the properties set on them)."""

    def __init__(self, log):
        self.log = log
        self.use_property_split = self.use_property_decorate = self.alert = self.enabled = False
        self.scale_y = 1.0

    def _sub(self, *a, **k):
        return _Layout(self.log)

    row = column = box = _sub

    def separator(self, **k):
        pass

    def label(self, text="", icon="NONE", **k):
        self.log.append(("label", text, icon))

    def prop(self, *a, **k):
        pass

    def operator(self, idname, text="", **k):
        props = type("Props", (), {})()
        self.log.append(("operator", idname, text, props))
        return props


def _asset_panel(context) -> list:
    log = []
    fake = type("P", (), {})()
    fake.layout = _Layout(log)
    panels.KIRIN_PT_asset.draw(fake, context)
    return log


def test_operator_refuses_keeps_the_mesh_untouched_and_rig_anyway_rigs(addon):
    obj = blender_io.mesh_object_from_arrays("Ball", *_ball())
    bpy.context.view_layer.objects.active = obj
    local = np.array([v.co for v in obj.data.vertices])
    with pytest.raises(RuntimeError, match=r"Not rigged: The fit does not look like a quadruped"):
        bpy.ops.kirin.auto_rig()
    assert len(bpy.data.armatures) == 0 and len(obj.vertex_groups) == 0 and len(obj.modifiers) == 0
    assert obj.parent is None and np.allclose(np.array(obj.matrix_world), np.eye(4))
    np.testing.assert_array_equal(np.array([v.co for v in obj.data.vertices]), local)
    reason = obj.kirin_rig_refusal
    assert reason.startswith("The fit does not look like a quadruped") and reason.endswith("press Rig Anyway to rig "
                                                                                            "it as it is.")
    log = _asset_panel(bpy.context)
    lines = [e[1] for e in log if e[0] == "label"]
    assert ("label", "Not rigged", "ERROR") in log
    start = lines.index("Not rigged") + 1
    shown = " ".join(lines[start:start + 12])
    assert reason in shown and all(len(x) < 60 for x in lines[start:start + 12])      # the sentence, wrapped
    anyway = [e for e in log if e[0] == "operator" and e[2] == "Rig Anyway"]
    assert len(anyway) == 1 and anyway[0][1] == "kirin.auto_rig" and anyway[0][3].force is True
    # Rig Anyway: rigged, the reason cleared, the armature remembers why it was forced
    assert bpy.ops.kirin.auto_rig(force=True) == {"FINISHED"}
    arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    assert len(arms) == 1 and obj.parent == arms[0] and len(obj.vertex_groups) == 35
    assert obj.kirin_rig_refusal == "" and arms[0]["kirin_forced"] == reason
    bpy.context.view_layer.objects.active = obj
    assert not any(e[0] == "label" and e[1] == "Not rigged" for e in _asset_panel(bpy.context))


# ---- batch ----------------------------------------------------------------------------------------------------------
def test_batch_fails_the_unusable_job_alone_and_forces_on_request(files, tmp_path, shipped_template):
    from kirin_core.motion.clip import MotionClip
    from kirin_core.motion.walk_cycle import walk_cycle
    d = files["dir"]
    j = shipped_template.rest_joints(shipped_template.preset("dog"))
    r, t = walk_cycle(j, 1.0, 20)
    MotionClip.from_matrices(20, r, t, j, name="walk").save(d / "walk.npz")
    lines = [{"id": "ball", "mesh": "ball.obj", "motions": ["walk.npz"]},
             {"id": "ball_forced", "mesh": "ball.obj", "motions": ["walk.npz"], "force": True},
             {"id": "horse", "preset": "horse", "motions": ["walk.npz"]},
             {"id": "badforce", "preset": "horse", "motions": ["walk.npz"], "force": "yes"}]
    (d / "jobs.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-m", "kirin_addon.batch", "--jobs", str(d / "jobs.jsonl"), "--out", str(out)],
                       capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 1, r.stdout[-3000:] + r.stderr[-3000:]
    rep = {x["id"]: x for x in json.loads((out / "report.json").read_text())["jobs"]}
    assert rep["ball"]["status"] == "failed" and rep["ball"]["outputs"] == []
    assert rep["ball"]["error"].startswith("The fit does not look like a quadruped")
    assert '"force": true' in rep["ball"]["error"] and not (out / "ball").exists()
    assert rep["ball_forced"]["status"] == "ok" and rep["ball_forced"]["forced"] is True
    assert rep["ball_forced"]["forced_reason"].startswith("The fit does not look like a quadruped")
    assert all(Path(p).exists() for p in rep["ball_forced"]["outputs"])
    assert rep["horse"]["status"] == "ok"
    assert rep["badforce"]["status"] == "failed" and '"force" must be true or false' in rep["badforce"]["error"]


def test_import_keeps_the_placement_a_parent_node_gives(tmp_path):
    """A glTF whose mesh sits under a scaled, rotated root node (as many marketplace files do): the imported mesh
    keeps its world placement when the node is dropped, and `kirin rig`'s import bakes it into the copy's data."""
    bpy.ops.mesh.primitive_cube_add()
    cube = bpy.context.object
    root = bpy.data.objects.new("Root", None)
    bpy.context.scene.collection.objects.link(root)
    root.scale, root.rotation_euler, root.location = (2.0, 2.0, 2.0), (0.5, 0.0, 0.2), (1.0, 0.0, 0.0)
    cube.parent = root
    bpy.context.view_layer.update()
    world = np.array([tuple(cube.matrix_world @ v.co) for v in cube.data.vertices])
    path = tmp_path / "parented.glb"
    bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLB")
    for apply in (False, True):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        obj = import_mesh_file(path, apply_transform=apply)
        got = np.array([tuple(obj.matrix_world @ v.co) for v in obj.data.vertices])
        assert obj.parent is None and len(bpy.data.objects) == 1
        dist = np.linalg.norm(got[:, None] - world[None], axis=-1).min(1)          # (the importer may reorder)
        assert dist.max() < 1e-5, (apply, dist.max())
        if apply:
            assert np.allclose(np.array(obj.matrix_world), np.eye(4))
