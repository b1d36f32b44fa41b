"""Batch ``motions`` without Blender (kirin_addon.batch_motions): which files a job may name, the '#' pick of
animations, the take names known before any file is read, and the job check that uses them."""
from __future__ import annotations

from pathlib import Path

import pytest

from kirin_addon import batch, batch_motions as BM


def test_split_picks_animations_of_rig_files_only():
    assert BM.split("lib/Wolf.glb#Walk, Gallop") == ("lib/Wolf.glb", ["Walk", "Gallop"])
    assert BM.split("Wolf.GLB#Idle_2") == ("Wolf.GLB", ["Idle_2"])
    assert BM.split("mocap/trot.bvh") == ("mocap/trot.bvh", None)
    assert BM.split("take#3.npz") == ("take#3.npz", None)                # a '#' in a clip's own name
    assert BM.split("Deer.fbx#Run") == ("Deer.fbx", ["Run"]) and BM.split("a.blend#Walk")[1] == ["Walk"]


@pytest.mark.parametrize("entry, msg", [
    ("walk.txt", "'walk.txt', which is not a motion file Kirin reads (.npz clip, .bvh, or a .glb/.gltf/.fbx/.blend"),
    ("walk.npz#Walk", "a .npz or .bvh file is one take"),
    ("Wolf.glb#", "has an empty name"),
    ("Wolf.glb#Walk,,Run", "has an empty name"),
    ("Wolf.glb#Walk,Walk", "names an animation twice"),
    ("scan.obj", "not a motion file"),
])
def test_check_refuses_in_one_sentence(entry, msg):
    assert msg in BM.check(["walk.npz", entry])
    with pytest.raises(batch.JobError, match="not a motion file|one take|empty name|twice"):
        batch.check_job({"id": "x", "preset": "dog", "motions": ["walk.npz", entry]})


def test_check_accepts_every_source_kind():
    kinds = ["a.npz", "b.BVH", "c.glb", "d.gltf", "e.fbx", "f.blend", "c.glb#Walk,Gallop"]
    assert BM.check(kinds) is None
    job = {"id": "x", "preset": "dog", "motions": kinds}
    batch.check_job(job)
    assert job["motions"] == kinds


def test_take_names_before_reading(tmp_path: Path):
    job = {"id": "j", "preset": "dog", "formats": ["glb"], "motions": ["clips/walk.npz", "Wolf.glb#Walk,Gallop",
                                                                      "trot me.bvh"]}
    assert batch.take_names(job, tmp_path) == ["walk", "Wolf_Walk", "Wolf_Gallop", "trot_me"]
    assert BM.planned_names(["a/walk.npz", "b/walk.bvh"], tmp_path) == ["0_walk", "1_walk"]
    assert BM.planned_names(["lib.fbx#Armature|Walk"], tmp_path) == ["lib_Walk"]        # an FBX take by full name
    # an animated file without a pick: its takes are known once it is read (no targets to skip on yet)
    job["motions"] = ["walk.npz", "Wolf.glb"]
    assert batch.take_names(job, tmp_path) is None
    assert batch.existing_outputs(job, tmp_path, tmp_path) == ([], [], [])
