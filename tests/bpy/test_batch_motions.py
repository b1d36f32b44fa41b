"""Batch ``motions`` beyond our clips: an animated GLB (a shared Quaternius rig's own skeleton and takes, read with
the automatic bone map, one take per animation, ``file.glb#Take`` picks; the same takes as an FBX) beside a Kirin
clip onto the shipped template; the exported GLBs hold only the asset and its retargeted takes (nothing of the source file); bad motion
files (no armature, no animation, not a quadruped, unreadable, a missing take, not a motion file) fail their job
alone in one sentence with nothing written, while the good jobs of the same batch succeed; a re-run skips them."""
from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
from pathlib import Path

import bpy
import pytest

from kirin_core.data.quaternius import data_dir

ROOT = Path(__file__).resolve().parents[2]
WOLF = data_dir() / "Wolf.glb"
pytestmark = pytest.mark.skipif(not WOLF.is_file(), reason="shared Quaternius data missing")
FPS = 30


def _glb_json(path: Path) -> dict:
    data = Path(path).read_bytes()
    length, kind = struct.unpack_from("<II", data, 12)
    assert data[:4] == b"glTF" and kind == 0x4E4F534A
    return json.loads(data[20:20 + length])


def _with_only(src: Path, dst: Path, keep: tuple[str, ...]) -> None:
    """A copy of a GLB that holds only the animations named in ``keep`` (a small two-take library file)."""
    data = src.read_bytes()
    length = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + length])
    doc["animations"] = [a for a in doc["animations"] if a["name"] in keep]
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    rest = data[20 + length:]
    dst.write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(text) + len(rest))
                    + struct.pack("<II", len(text), 0x4E4F534A) + text + rest)


def _export(path: Path, animations: bool) -> None:
    bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLB", export_animations=animations)
    bpy.ops.wm.read_factory_settings(use_empty=True)


@pytest.fixture(scope="module")
def jobs(tmp_path_factory, shipped_template):
    from kirin_core.motion.clip import MotionClip
    from kirin_core.motion.walk_cycle import walk_cycle
    d = tmp_path_factory.mktemp("batch_motions")
    rest = shipped_template.rest_joints(shipped_template.preset("dog"))
    MotionClip.from_matrices(FPS, *walk_cycle(rest, 1.0, FPS), rest, name="walk").save(d / "walk.npz")
    _with_only(WOLF, d / "wolf2.glb", ("Walk", "Gallop"))
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.fps = FPS
    bpy.ops.import_scene.gltf(filepath=str(d / "wolf2.glb"))         # the same two takes as an FBX library file
    bpy.ops.export_scene.fbx(filepath=str(d / "wolf2.fbx"), bake_anim=True, bake_anim_use_all_actions=True,
                             bake_anim_use_nla_strips=False)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_cube_add()                    # a static mesh: no armature, no animation
    _export(d / "cube.glb", False)
    bpy.ops.object.armature_add()                        # a rig without any animation
    _export(d / "still.glb", False)
    bpy.ops.object.armature_add()                        # one animated bone: not a quadruped
    pb = bpy.context.object.pose.bones[0]
    pb.rotation_mode = "XYZ"
    pb.keyframe_insert("rotation_euler", frame=1)
    pb.rotation_euler = (0.5, 0.0, 0.0)
    pb.keyframe_insert("rotation_euler", frame=10)
    _export(d / "stick.glb", True)
    (d / "junk.glb").write_bytes(b"glTF" + os.urandom(200))
    (d / "walk.txt").write_text("not a motion\n")
    lines = [{"id": "horse", "preset": "horse", "motions": [f"{WOLF}#Walk", "walk.npz"]},
             {"id": "lib", "preset": "dog", "motions": ["wolf2.glb"], "formats": ["glb"]},
             {"id": "fbx", "preset": "dog", "motions": ["wolf2.fbx#Walk"]},
             {"id": "cube", "preset": "horse", "motions": ["walk.npz", "cube.glb"]},
             {"id": "still", "preset": "horse", "motions": ["still.glb"]},
             {"id": "stick", "preset": "horse", "motions": ["stick.glb"]},
             {"id": "junk", "preset": "horse", "motions": ["junk.glb"]},
             {"id": "trot", "preset": "horse", "motions": [f"{WOLF}#Walk,Trot"]},
             {"id": "txt", "preset": "horse", "motions": ["walk.txt"]},
             {"id": "hash", "preset": "horse", "motions": ["walk.npz#Walk"]}]
    (d / "jobs.jsonl").write_text("".join(json.dumps(j) + "\n" for j in lines))
    return d


def _batch(d: Path, out: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "kirin_addon.batch", "--jobs", str(d / "jobs.jsonl"), "--out",
                           str(out)], capture_output=True, text=True, env=env, timeout=900)


def _duration(doc: dict, anim: dict) -> float:
    return max(doc["accessors"][s["input"]]["max"][0] for s in anim["samplers"])


FAILS = {"cube": "The motion file cube.glb has no armature, so it holds no quadruped animation",
         "still": "The motion file still.glb has no animation",
         "stick": "The motion file stick.glb has only",
         "junk": "The motion file junk.glb could not be read",
         "trot": "The motion file Wolf.glb has no animation named 'Trot'",
         "txt": "which is not a motion file Kirin reads",
         "hash": "a .npz or .bvh file is one take"}


def test_batch_motions_from_animated_files(jobs, tmp_path):
    out = tmp_path / "out"
    r = _batch(jobs, out)
    assert r.returncode == 1, r.stdout[-3000:] + r.stderr[-3000:]
    rep = {j["id"]: j for j in json.loads((out / "report.json").read_text())["jobs"]}
    for job in ("horse", "lib", "fbx"):
        assert rep[job]["status"] == "ok", rep[job]
    for job, sentence in FAILS.items():
        err = rep[job]["error"]
        assert rep[job]["status"] == "failed" and sentence in err, (job, err)
        assert "\n" not in err and "Traceback" not in err and err.endswith(".") and err.count(". ") == 0, err
        assert not (out / job).exists(), job                          # nothing written for a failed job
    assert sorted(p.name for p in (out / "horse").iterdir()) == ["horse_Wolf_Walk.glb", "horse_walk.glb"]
    assert sorted(p.name for p in (out / "lib").iterdir()) == ["lib_wolf2_Gallop.glb", "lib_wolf2_Walk.glb"]
    assert not [p for p in out.rglob(".*") if p.is_file()]             # no temporary leftovers

    source = {a["name"]: _duration(_glb_json(WOLF), a) for a in _glb_json(WOLF)["animations"]}
    from kirin_core.body.skeleton import JOINT_NAMES
    wolf_nodes = {n.get("name") for n in _glb_json(WOLF)["nodes"]} - set(JOINT_NAMES)     # (Head, Tail1 … alike)
    assert {"AnimalArmature", "Wolf", "FrontUpperLeg.L", "Torso"} <= wolf_nodes
    expect = {out / "horse" / "horse_Wolf_Walk.glb": ("horse_Wolf_Walk", source["Walk"]),
              out / "horse" / "horse_walk.glb": ("horse_walk", 1.0),
              out / "lib" / "lib_wolf2_Walk.glb": ("lib_wolf2_Walk", source["Walk"]),
              out / "lib" / "lib_wolf2_Gallop.glb": ("lib_wolf2_Gallop", source["Gallop"]),
              out / "fbx" / "fbx_wolf2_Walk.glb": ("fbx_wolf2_Walk", source["Walk"])}
    for path, (take, seconds) in expect.items():
        doc = _glb_json(path)
        names = [n.get("name") for n in doc["nodes"]]
        assert [a["name"] for a in doc["animations"]] == [take], path       # exactly the retargeted take
        anim = doc["animations"][0]
        assert all(0 <= c["target"]["node"] < len(doc["nodes"]) for c in anim["channels"])
        assert {names[c["target"]["node"]] for c in anim["channels"]} >= {"root", "LFoot", "RFootBack"}
        assert abs(_duration(doc, anim) - seconds) <= 1.5 / FPS, (path, _duration(doc, anim), seconds)
        # only the asset: one skinned mesh, one skin of Kirin's 35 joints, nothing of the Wolf's file
        assert len(doc["meshes"]) == 1 and len(doc["skins"]) == 1 and len(doc["skins"][0]["joints"]) == 35
        assert not set(names) & wolf_nodes, set(names) & wolf_nodes
        assert len(doc.get("materials", [])) <= 1 and not doc.get("images")

    # a re-run does nothing new: the picked take and the library file (whose takes are known only once it is read)
    # are skipped, not redone and not failed
    stamp = {p: p.stat().st_mtime_ns for p in expect}
    _batch(jobs, out)
    rep2 = {j["id"]: j for j in json.loads((out / "report.json").read_text())["jobs"]}
    assert {rep2[j]["status"] for j in ("horse", "lib", "fbx")} == {"skipped (exists)"}, rep2["lib"]
    assert sorted(rep2["lib"]["outputs"]) == sorted(str(p) for p in expect if p.parent.name == "lib")
    assert {p: p.stat().st_mtime_ns for p in expect} == stamp


def test_load_names_takes_in_pick_order_and_leaves_an_empty_file(jobs):
    """``load``: the picked animations in the order named, on Kirin's 35 joints at the job's frame rate, named
    <file stem>_<animation>; a file without a pick gives every animation; afterwards nothing of the sources is left in
    Blender (the open file is empty, at the job's fps)."""
    from kirin_addon import batch_motions as BM, retarget_rig
    assert BM.RIG_SUFFIXES == retarget_rig.RIG_SUFFIXES                 # (the bpy-free copy the job check uses)
    bpy.ops.mesh.primitive_cube_add()
    named = BM.load([f"{WOLF}#Walk,Gallop", "walk.npz", "wolf2.glb"], jobs, fps=24)
    assert [n for n, _ in named][:3] == ["Wolf_Walk", "Wolf_Gallop", "walk"]
    assert sorted(n for n, _ in named[3:]) == ["wolf2_Gallop", "wolf2_Walk"]
    clips = dict(named)
    assert clips["Wolf_Walk"].fps == 24 and clips["Wolf_Walk"].rotations.shape[1] == 35
    assert clips["Wolf_Walk"].num_frames == clips["wolf2_Walk"].num_frames > 10
    assert BM.planned_names([f"{WOLF}#Walk,Gallop", "walk.npz"], jobs) == [n for n, _ in named[:3]]
    assert not len(bpy.data.objects) and not len(bpy.data.actions) and not len(bpy.data.meshes)
    assert bpy.context.scene.render.fps == 24
    assert [n for n, _ in BM.load(["walk.npz", "walk.npz"], jobs)] == ["0_walk", "1_walk"]
