"""The batch entry's bpy-free parts (issue 20): the job schema, ids kept as written, completeness of outputs, and
the clean-up of what a killed run left — with the output-folder lock (only marked leftovers) and without it (Windows:
only leftovers older than an hour)."""
from __future__ import annotations

import json
import os
import time

import pytest

from kirin_addon import batch


def test_ids_kept_as_written_and_checked(tmp_path):
    p = tmp_path / "jobs.jsonl"
    lines = [{"id": "狼_walk", "preset": "dog", "motions": "a.npz"},
             {"id": "cafe\u0301", "preset": "dog", "motions": ["a.npz"]},        # NFD, kept byte for byte
             {"preset": "wolf", "motions": ["a.npz"]},                          # no id: from the preset and line
             {"id": "a/b", "preset": "dog", "motions": ["a.npz"]}]
    p.write_text("".join(json.dumps(x, ensure_ascii=False) + "\n" for x in lines), encoding="utf-8")
    jobs = batch.read_jobs(p)
    assert [j["id"] for j in jobs] == ["狼_walk", "cafe\u0301", "wolf_3", "line4"]
    assert jobs[0]["motions"] == ["a.npz"] and jobs[0]["formats"] == ["glb"]
    assert "cannot be a folder name" in jobs[3]["_error"]


def test_schema_normalises_and_refuses():
    job = {"id": "x", "preset": "dog", "prompt": "a dog", "formats": ["GLB", "fbx", "glb"], "fps": 30.0, "seed": 3.0}
    batch.check_job(job)
    assert job["prompts"] == ["a dog"] and "prompt" not in job
    assert job["formats"] == ["glb", "fbx"] and job["fps"] == 30 and isinstance(job["fps"], int)
    with pytest.raises(batch.JobError, match='did you mean "seconds"'):
        batch.check_job({"id": "x", "preset": "dog", "prompt": "a", "secnds": 2})
    with pytest.raises(batch.JobError, match='"variations" must be from 1 to 16'):
        batch.check_job({"id": "x", "preset": "dog", "prompt": "a", "variations": 17})


def test_complete_outputs(tmp_path):
    (tmp_path / "a.glb").write_bytes(b"glTF\x02\x00\x00\x00rest")
    (tmp_path / "b.glb").write_bytes(b"")
    (tmp_path / "c.fbx").write_bytes(b"Kaydara FBX Binary  \x00")
    (tmp_path / "d.fbx").write_bytes(b"; FBX 7.4 ascii")
    assert [batch.is_complete(tmp_path / n) for n in ("a.glb", "b.glb", "c.fbx", "d.fbx", "none.glb")] == \
        [True, False, True, False, False]


def _leftovers(out):
    (out / "kirin-batch-abc").mkdir(parents=True)
    (out / "kirin-batch-abc" / batch.TEMP_DIR_MARKER).write_text("{}")
    (out / "kirin-batch-user").mkdir()                                 # no marker: not Kirin's
    (out / "j1").mkdir()
    (out / "j1" / ".j1_walk.kirin-tmp-abcd1234.glb").write_bytes(b"")
    (out / "j1" / ".hidden.glb").write_bytes(b"mine")                 # no marker: not Kirin's
    (out / "other").mkdir()
    (out / "other" / ".x.kirin-tmp-fresh000.glb").write_bytes(b"")


def _names(out):
    return sorted(str(p.relative_to(out)) for p in out.rglob("*"))


def test_clean_stale_with_the_lock(tmp_path):
    _leftovers(tmp_path)
    assert batch.clean_stale(tmp_path, ["j1"]) == 2
    assert _names(tmp_path) == ["j1", "j1/.hidden.glb", "kirin-batch-user", "other", "other/.x.kirin-tmp-fresh000.glb"]


def test_clean_stale_without_the_lock_only_old_leftovers(tmp_path):
    _leftovers(tmp_path)
    assert batch.clean_stale(tmp_path, ["j1"], locked=False) == 0        # all fresh: maybe another batch's
    old = time.time() - 2 * batch.OTHER_TEMP_AGE_S
    for p in (tmp_path / "kirin-batch-abc" / batch.TEMP_DIR_MARKER, tmp_path / "j1" / ".j1_walk.kirin-tmp-abcd1234.glb"):
        os.utime(p, (old, old))
    assert batch.clean_stale(tmp_path, ["j1"], locked=False) == 2
    assert "kirin-batch-abc" not in _names(tmp_path) and "j1/.hidden.glb" in _names(tmp_path)
