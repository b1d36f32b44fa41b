"""The bad-input corpus (issue 20), the part that needs Blender: ``kirin rig``/``demo``/``template render`` and the
batch entry — all run in ONE subprocess (tests/bad_input/bpy_runner.py) to keep the corpus fast.

* CLI and batch-argument cases: exit code 2, one sentence on one line without a traceback, the case's folder
  unchanged.
* Job cases: one batch of one bad job per line (and one good job): each bad job fails alone with one sentence (no
  traceback, nothing written for it), the good job still writes its file, the batch exits 1 with a report."""
from __future__ import annotations

import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RIG = ["rig", "{in}/cube.obj", "--out"]
J = "{in}/walk.npz"

CLI = [
    # ---- kirin rig: inputs
    ("rig-mesh-missing", ["rig", "{out}/none.obj", "--out", "{out}/r.glb"], "does not exist"),
    ("rig-mesh-folder", ["rig", "{in}/folder.obj", "--out", "{out}/r.glb"], "is a folder"),
    ("rig-not-a-mesh", ["rig", "{in}/not_a_mesh.obj", "--out", "{out}/r.glb"], "not_a_mesh.obj"),
    ("rig-mesh-txt", ["rig", "{in}/mesh.txt", "--out", "{out}/r.glb"], "not a mesh file Kirin can import"),
    ("rig-no-faces", ["rig", "{in}/no_faces.obj", "--out", "{out}/r.glb"], "no_faces.obj"),
    ("rig-nan-vertices", ["rig", "{in}/nan.obj", "--out", "{out}/r.glb"], "nan.obj"),
    ("rig-empty-glb", ["rig", "{in}/empty.glb", "--out", "{out}/r.glb"], "empty.glb"),
    ("rig-random-glb", ["rig", "{in}/rand.glb", "--out", "{out}/r.glb"], "rand.glb"),
    ("rig-not-a-quadruped", RIG + ["{out}/r.glb"], "--force"),
    # ---- kirin rig: outputs (checked before the import)
    ("rig-out-fbx", RIG + ["{out}/r.fbx"], "must name a .glb file"),
    ("rig-out-folder", RIG + ["{out}/a_dir"], "must name a .glb file"),
    ("rig-out-folder-glb", RIG + ["{out}/a_dir.glb"], "is a folder"),
    ("rig-out-folder-glb-overwrite", RIG + ["{out}/a_dir.glb", "--overwrite"], "is a folder"),
    ("rig-out-existing", RIG + ["{out}/existing.glb"], "already exists; pass --overwrite"),
    ("rig-out-missing-folder", RIG + ["{out}/no/such/r.glb"], "does not exist"),
    ("rig-out-under-file", RIG + ["{out}/a_file/r.glb"], "is a file"),
    ("rig-mode-unknown", RIG + ["{out}/r.glb", "--mode", "fast"], "invalid choice"),
    # ---- kirin demo (its numbers and outputs before any work)
    ("demo-seconds-nan", ["demo", "--seconds", "nan", "--out", "{out}/d"], "--seconds must be positive"),
    ("demo-seconds-0", ["demo", "--seconds", "0", "--out", "{out}/d"], "--seconds must be positive"),
    ("demo-out-is-file", ["demo", "--out", "{out}/a_file"], "is a file"),
    ("template-render-existing", ["template", "render", "--out", "{out}/existing.glb"], "already exists"),
    # ---- batch through `kirin batch`
    ("kirin-batch-no-jobs", ["batch", "--out", "{out}/o"], "required: --jobs"),
    ("kirin-batch-overwrite-and-resume", ["batch", "--jobs", "{in}/latin1.jsonl", "--out", "{out}/o", "--overwrite",
                                          "--resume"], "exclude each other"),
    ("kirin-batch-workers-0", ["batch", "--jobs", "{in}/latin1.jsonl", "--out", "{out}/o", "--workers", "0"],
     "--workers must be"),
]

BATCH_ARGS = [
    ("batch-jobs-missing", ["--jobs", "{out}/none.jsonl", "--out", "{out}/o"], "does not exist"),
    ("batch-jobs-folder", ["--jobs", "{in}/folder.jsonl", "--out", "{out}/o"], "is a folder"),
    ("batch-jobs-empty", ["--jobs", "{out}/a_file.jsonl", "--out", "{out}/o"], "holds no jobs"),
    ("batch-jobs-not-utf8", ["--jobs", "{in}/latin1.jsonl", "--out", "{out}/o"], "not UTF-8"),
    ("batch-workers-0", ["--jobs", "{in}/latin1.jsonl", "--out", "{out}/o", "--workers", "0"], "--workers must be"),
    ("batch-workers-negative", ["--jobs", "{in}/latin1.jsonl", "--out", "{out}/o", "--workers", "-2"],
     "--workers must be"),
    ("batch-workers-huge", ["--jobs", "{in}/latin1.jsonl", "--out", "{out}/o", "--workers", "100000"],
     "--workers must be"),
    ("batch-workers-text", ["--jobs", "{in}/latin1.jsonl", "--out", "{out}/o", "--workers", "two"],
     "invalid int value"),
    ("batch-overwrite-and-resume", ["--jobs", "{in}/latin1.jsonl", "--out", "{out}/o", "--overwrite", "--resume"],
     "exclude each other"),
    ("batch-out-is-file", ["--jobs", "{in}/latin1.jsonl", "--out", "{out}/a_file"], "is a file"),
    ("batch-no-out", ["--jobs", "{in}/latin1.jsonl"], "required: --out"),
    ("batch-report-is-a-folder", ["--jobs", "{in}/jobs_ok.jsonl", "--out", "{out}/rep"], "report cannot be written"),
]

GOOD = {"id": "good", "preset": "dog", "motions": [J]}


def _j(**kw) -> str:
    return json.dumps({"preset": "dog", "motions": [J], **kw}, ensure_ascii=False)


# (case id, the job's line in jobs.jsonl, a phrase its one-sentence error must contain)
JOBS = [
    ("job-prompts-42", json.dumps({"id": "p42", "preset": "dog", "prompts": 42}), '"prompts" must be text'),
    ("job-prompts-numbers", json.dumps({"id": "pnum", "preset": "dog", "prompts": [1, 2]}), '"prompts" must be'),
    ("job-prompts-empty-list", json.dumps({"id": "pnone", "preset": "dog", "prompts": []}), '"prompts" must be'),
    ("job-prompt-empty", json.dumps({"id": "pempty", "preset": "dog", "prompt": " "}), "holds an empty text"),
    ("job-prompt-and-prompts", json.dumps({"id": "pboth", "preset": "dog", "prompt": "a", "prompts": ["b"]}),
     "not both"),
    ("job-seconds-text", json.dumps({"id": "sabc", "preset": "dog", "prompt": "a dog", "seconds": "abc"}),
     '"seconds" must be a number'),
    ("job-seconds-0", json.dumps({"id": "s0", "preset": "dog", "prompt": "a dog", "seconds": 0}), '"seconds" must be'),
    ("job-seconds-negative", json.dumps({"id": "sneg", "preset": "dog", "prompt": "a dog", "seconds": -4}),
     '"seconds" must be'),
    ("job-seconds-huge", json.dumps({"id": "sbig", "preset": "dog", "prompt": "a dog", "seconds": 1e9}),
     '"seconds" must be'),
    ("job-seconds-bool", json.dumps({"id": "sbool", "preset": "dog", "prompt": "a dog", "seconds": True}),
     '"seconds" must be a number'),
    ("job-fps-0", _j(id="fps0", fps=0), '"fps" must be from 1'),
    ("job-fps-negative", _j(id="fpsneg", fps=-30), '"fps" must be from 1'),
    ("job-fps-fraction", _j(id="fpsfrac", fps=29.97), '"fps" must be a whole number'),
    ("job-fps-text", _j(id="fpstext", fps="30"), '"fps" must be a whole number'),
    ("job-fps-huge", _j(id="fpsbig", fps=100000), '"fps" must be from 1'),
    ("job-seed-negative", json.dumps({"id": "seedneg", "preset": "dog", "prompt": "a dog", "seed": -1}),
     '"seed" must be from 0'),
    ("job-seed-fraction", json.dumps({"id": "seedfrac", "preset": "dog", "prompt": "a dog", "seed": 1.5}),
     '"seed" must be a whole number'),
    ("job-seed-huge", json.dumps({"id": "seedbig", "preset": "dog", "prompt": "a dog", "seed": 2 ** 40}),
     '"seed" must be from 0'),
    ("job-guidance-huge", json.dumps({"id": "g9", "preset": "dog", "prompt": "a dog", "guidance": 1e9}),
     '"guidance" must be above 0'),
    ("job-guidance-0", json.dumps({"id": "g0", "preset": "dog", "prompt": "a dog", "guidance": 0}),
     '"guidance" must be above 0'),
    ("job-guidance-text", json.dumps({"id": "gtext", "preset": "dog", "prompt": "a dog", "guidance": "high"}),
     '"guidance" must be a number'),
    ("job-flight-guidance-negative", json.dumps({"id": "fg", "preset": "dog", "prompt": "a dog",
                                                 "flight_guidance": -1}), '"flight_guidance" must be from 0'),
    ("job-variations-1000", json.dumps({"id": "v1000", "preset": "dog", "prompt": "a dog", "variations": 1000}),
     '"variations" must be from 1 to 16'),
    ("job-variations-0", json.dumps({"id": "v0", "preset": "dog", "prompt": "a dog", "variations": 0}),
     '"variations" must be from 1 to 16'),
    ("job-variations-text", json.dumps({"id": "vtext", "preset": "dog", "prompt": "a dog", "variations": "2"}),
     '"variations" must be a whole number'),
    ("job-formats-obj", _j(id="fobj", formats=["obj"]), 'unknown format "obj"'),
    ("job-formats-number", _j(id="fnum", formats=5), '"formats" must be a list'),
    ("job-formats-empty", _j(id="fempty", formats=[]), '"formats" must be a list'),
    ("job-formats-usdz", _j(id="fusdz", formats="usdz"), 'unknown format "usdz"'),
    ("job-engine-unknown", _j(id="eng", engine="cryengine"), "unknown engine preset"),
    ("job-engine-number", _j(id="engnum", engine=5), '"engine" must be a non-empty text'),
    ("job-mode-unknown", json.dumps({"id": "mode", "mesh": "{in}/cube.obj", "motions": [J], "mode": "fast"}),
     '"mode" must be "clean" or "paper"'),
    ("job-unknown-key-near", json.dumps({"id": "typo", "preset": "dog", "motion": [J]}),
     'unknown key "motion" (did you mean "motions"?)'),
    ("job-unknown-key-far", _j(id="colour", colour="red"), 'unknown key "colour"; the keys are'),
    ("job-id-dotdot", _j(id="../escape"), "cannot be a folder name"),
    ("job-id-slash", _j(id="a/b"), "cannot be a folder name"),
    ("job-id-number", _j(id=42), '"id" must be text'),
    ("job-id-empty", _j(id=""), '"id" is empty'),
    ("job-id-padded", _j(id=" pad "), "cannot be a folder name"),
    ("job-id-too-long", _j(id="x" * 150), "longer than 100 characters"),
    ("job-id-control", _j(id="bell\u0007"), "cannot be a folder name"),
    ("job-id-windows-chars", _j(id="what?"), "cannot be a folder name"),
    ("job-id-duplicate", json.dumps(GOOD), "is used twice"),
    ("job-mesh-and-preset", json.dumps({"id": "mp", "mesh": "{in}/cube.obj", "preset": "dog", "motions": [J]}),
     "exactly one of"),
    ("job-no-asset", json.dumps({"id": "noasset", "motions": [J]}), "exactly one of"),
    ("job-no-motion", json.dumps({"id": "nomotion", "preset": "dog"}), 'give one of "prompts"'),
    ("job-prompts-and-motions", _j(id="pm", prompt="a dog"), 'give one of "prompts"'),
    ("job-motions-empty", json.dumps({"id": "mempty", "preset": "dog", "motions": []}), '"motions" must be'),
    ("job-motions-number", json.dumps({"id": "mnum", "preset": "dog", "motions": [5]}), '"motions" must be'),
    ("job-motions-empty-name", json.dumps({"id": "mblank", "preset": "dog", "motions": ""}), "empty file name"),
    ("job-strip-rig-text", _j(id="strip", strip_rig="yes"), '"strip_rig" must be true or false'),
    ("job-force-text", _j(id="force", force="true"), '"force" must be true or false'),
    ("job-loop-number", _j(id="loop", loop=1), '"loop" must be true or false'),
    ("job-in-place-null", _j(id="inplace", in_place=None), '"in_place" must be true or false'),
    ("job-mesh-number", json.dumps({"id": "mesh5", "mesh": 5, "motions": [J]}), '"mesh" must be a non-empty text'),
    ("job-mesh-missing", json.dumps({"id": "meshmiss", "mesh": "{in}/none.obj", "motions": [J]}), "does not exist"),
    ("job-mesh-folder", json.dumps({"id": "meshdir", "mesh": "{in}/folder.obj", "motions": [J]}), "is a folder"),
    ("job-mesh-not-a-mesh", json.dumps({"id": "meshbad", "mesh": "{in}/not_a_mesh.obj", "motions": [J]}),
     "not_a_mesh.obj"),
    ("job-motion-missing", json.dumps({"id": "motmiss", "preset": "dog", "motions": ["{in}/none.npz"]}),
     "does not exist"),
    ("job-motion-random", json.dumps({"id": "motrand", "preset": "dog", "motions": ["{in}/rand.npz"]}),
     "not a readable"),
    ("job-motion-txt", json.dumps({"id": "mottxt", "preset": "dog", "motions": ["{in}/walk.txt"]}),
     "not a motion file"),
    ("job-motion-folder", json.dumps({"id": "motdir", "preset": "dog", "motions": ["{in}/folder.npz"]}),
     "is a folder"),
    ("job-motion-bad-bvh", json.dumps({"id": "motbvh", "preset": "dog", "motions": ["{in}/bad.bvh"]}), "bad.bvh"),
    ("job-preset-unknown", json.dumps({"id": "dragon", "preset": "dragon", "motions": [J]}), "Unknown shape preset"),
    ("job-image-missing", json.dumps({"id": "imgmiss", "preset": "dog", "prompt": "a dog", "image": "{in}/no.png"}),
     "does not exist"),
    ("job-model-glb", json.dumps({"id": "modelglb", "preset": "dog", "prompt": "a dog", "model": "{in}/rand.glb"}),
     "must be an .onnx file"),
    ("job-folder-is-a-file", _j(id="jobfile"), "is a file, so the job's folder cannot be made"),
    ("job-line-not-json", '{"id": "broken" "preset": ', "line "),
    ("job-line-a-list", "[1, 2, 3]", "a job must be a JSON object"),
    ("job-line-a-string", '"wolf"', "a job must be a JSON object"),
    ("job-line-trailing-garbage", json.dumps(GOOD)[:-1] + ', "id2": 1} x', "Extra data"),
    ("job-line-too-deep", "[" * 100000 + "]" * 100000, "nested too deeply"),
]

# (case id, operator, its properties, the scene before it: empty | camera | rig | rig+take | nan_mesh | empty_mesh |
# image_missing | image_folder, a phrase its one-sentence report must contain)
WOLF = str(ROOT.parent / "shared" / "data" / "quaternius" / "Wolf.glb")     # a file with its own rig

OPERATORS = [
    ("op-auto-rig-nothing-selected", "kirin.auto_rig", {}, "empty", "mesh"),
    ("op-auto-rig-camera", "kirin.auto_rig", {}, "camera", "not a mesh"),
    ("op-auto-rig-empty-mesh", "kirin.auto_rig", {}, "empty_mesh", "Empty"),
    ("op-auto-rig-nan-mesh", "kirin.auto_rig", {}, "nan_mesh", "NaN"),
    ("op-auto-rig-file-missing", "kirin.auto_rig", {"filepath": "{out}/none.glb"}, "empty", "does not exist"),
    ("op-auto-rig-file-folder", "kirin.auto_rig", {"filepath": "{in}/folder.obj"}, "empty", "is a folder"),
    ("op-auto-rig-file-not-mesh", "kirin.auto_rig", {"filepath": "{in}/not_a_mesh.obj"}, "empty", "not_a_mesh.obj"),
    ("op-auto-rig-file-no-faces", "kirin.auto_rig", {"filepath": "{in}/no_faces.obj"}, "empty", "no_faces.obj"),
    ("op-auto-rig-file-nan", "kirin.auto_rig", {"filepath": "{in}/nan.obj"}, "empty", "NaN"),
    ("op-auto-rig-file-txt", "kirin.auto_rig", {"filepath": "{in}/mesh.txt"}, "empty", "not a mesh file"),
    ("op-auto-rig-file-random-glb", "kirin.auto_rig", {"filepath": "{in}/rand.glb"}, "empty", "rand.glb"),
    pytest.param("op-auto-rig-already-rigged", "kirin.auto_rig", {"filepath": WOLF, "strip_rig": False}, "empty",
                 "already rigged", id="op-auto-rig-already-rigged",
                 marks=[pytest.mark.skipif(not Path(WOLF).exists(), reason="shared data missing")]),
    pytest.param("op-import-mesh-already-rigged", "kirin.import_mesh", {"filepath": WOLF, "strip_rig": False},
                 "empty", "already rigged", id="op-import-mesh-already-rigged",
                 marks=[pytest.mark.skipif(not Path(WOLF).exists(), reason="shared data missing")]),
    ("op-import-mesh-empty-path", "kirin.import_mesh", {"filepath": ""}, "empty", "mesh"),
    ("op-import-mesh-missing", "kirin.import_mesh", {"filepath": "{out}/none.obj"}, "empty", "does not exist"),
    ("op-import-mesh-folder", "kirin.import_mesh", {"filepath": "{in}/folder.glb"}, "empty", "is a folder"),
    ("op-import-mesh-not-mesh", "kirin.import_mesh", {"filepath": "{in}/not_a_mesh.obj"}, "empty", "not_a_mesh"),
    ("op-import-mesh-no-faces", "kirin.import_mesh", {"filepath": "{in}/no_faces.obj"}, "empty", "no_faces.obj"),
    ("op-import-mesh-nan", "kirin.import_mesh", {"filepath": "{in}/nan.obj"}, "empty", "NaN"),
    ("op-import-mesh-empty-glb", "kirin.import_mesh", {"filepath": "{in}/empty.glb"}, "empty", "empty.glb"),
    ("op-load-motion-no-rig", "kirin.load_motion", {"filepath": "{in}/walk.npz"}, "empty", "Select a Kirin rig"),
    ("op-load-motion-missing", "kirin.load_motion", {"filepath": "{out}/none.npz"}, "rig", "does not exist"),
    ("op-load-motion-folder", "kirin.load_motion", {"filepath": "{in}/folder.npz"}, "rig", "is a folder"),
    ("op-load-motion-random", "kirin.load_motion", {"filepath": "{in}/rand.npz"}, "rig", "not a readable"),
    ("op-load-motion-txt", "kirin.load_motion", {"filepath": "{in}/walk.txt"}, "rig", "not a motion file"),
    ("op-load-motion-bad-bvh", "kirin.load_motion", {"filepath": "{in}/bad.bvh"}, "rig", "bad.bvh"),
    ("op-take-use-no-rig", "kirin.take_use", {"action": "walk"}, "empty", "Select a Kirin rig"),
    ("op-take-use-unknown", "kirin.take_use", {"action": "nope"}, "rig+take", "no take named"),
    ("op-take-delete-unknown", "kirin.take_delete", {"action": "nope"}, "rig+take", "no take named"),
    ("op-take-push-nla-unknown", "kirin.take_push_nla", {"action": ""}, "rig+take", "no take named"),
    ("op-generate-no-rig", "kirin.generate", {"prompt": "a dog walks"}, "empty", "Select a Kirin rig"),
    ("op-generate-empty-prompt", "kirin.generate", {"prompt": "   "}, "rig", "prompt is empty"),
    ("op-generate-image-missing", "kirin.generate", {"prompt": "a dog walks"}, "image_missing", "does not exist"),
    ("op-generate-image-folder", "kirin.generate", {"prompt": "a dog walks"}, "image_folder", "is a folder"),
    ("op-generate-model-glb", "kirin.generate", {"prompt": "a dog walks", "model": "{in}/rand.glb"}, "rig",
     "must be an .onnx file"),
    ("op-export-no-rig", "kirin.export", {"filepath": "{out}/x.glb"}, "empty", "Select a Kirin rig"),
    # (a folder as the path is not bad input: Export writes the rig's file into it — tests/bpy/test_artist_session.py)
    ("op-export-under-file", "kirin.export", {"filepath": "{out}/a_file/x.glb"}, "rig", "is not a folder"),
    ("op-export-existing", "kirin.export", {"filepath": "{out}/existing.glb", "overwrite": False}, "rig",
     "already exists"),
    ("op-add-template-unknown-preset", "kirin.add_template", {"preset": "dragon"}, "empty", "Unknown shape preset"),
    ("op-render-reference-nothing", "kirin.render_reference", {}, "empty", "Kirin"),
]

pytestmark = [pytest.mark.bpy, pytest.mark.skipif(importlib.util.find_spec("bpy") is None,
                                                 reason="the PyPI bpy module is not installed")]


@pytest.fixture(scope="module")
def results(inputs, tmp_path_factory):
    work = tmp_path_factory.mktemp("bpy_cases")
    spec = {"inputs": str(inputs), "work": str(work / "w"), "cli": [c[:2] for c in CLI],
            "batch_args": [c[:2] for c in BATCH_ARGS], "jobs": [[GOOD["id"], json.dumps(GOOD)]]
            + [c[:2] for c in JOBS], "operators": [list(getattr(c, "values", c))[:4] for c in OPERATORS]}
    (work / "cases.json").write_text(json.dumps(spec, ensure_ascii=False), encoding="utf-8")
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    r = subprocess.run([sys.executable, str(Path(__file__).with_name("bpy_runner.py")), str(work / "cases.json"),
                        str(work / "results.json")], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return json.loads((work / "results.json").read_text(encoding="utf-8"))


@pytest.mark.parametrize("case_id,argv,phrase", CLI + BATCH_ARGS, ids=[c[0] for c in CLI + BATCH_ARGS])
def test_bpy_bad_input_one_sentence_nothing_changed(case_id, argv, phrase, results):
    r = results[case_id]
    err = r["err"]
    assert r["code"] == 2, (case_id, r["code"], err[-2000:])
    assert phrase in err and "Traceback" not in err, (case_id, err[-2000:])
    assert err.strip().count("\n") == 0 and re.search(r"[.)]$", err.strip()), (case_id, err)
    assert not r["changed"], case_id


def test_bad_jobs_fail_alone(results):
    b = results["_batch"]
    assert b["code"] == 1, b["err"][-3000:]
    assert results["good"]["record"]["status"] == "ok"
    # the out folder holds the report and the good job's folder only: no bad job wrote anything
    assert b["listing"] == ["good", "good/good_walk.glb", "jobfile", "report.json"], b["listing"]


@pytest.mark.parametrize("case_id,line,phrase", JOBS, ids=[c[0] for c in JOBS])
def test_bad_job_one_sentence(case_id, line, phrase, results):
    rec = results[case_id]["record"]
    assert rec is not None, case_id
    assert rec["status"] == "failed" and rec["outputs"] == [], (case_id, rec)
    err = rec["error"]
    assert phrase in err, (case_id, err)
    assert "\n" not in err and "Traceback" not in err and "traceback" not in rec, (case_id, rec)
    assert err.endswith("."), (case_id, err)


@pytest.mark.parametrize("case_id,op,props,scene,phrase", OPERATORS,
                         ids=[list(getattr(c, "values", c))[0] for c in OPERATORS])
def test_operator_bad_input_cancelled_scene_unchanged(case_id, op, props, scene, phrase, results):
    r = results[case_id]
    assert r["ret"] in (["CANCELLED"], ["ERROR"]), (case_id, r["ret"], r["msg"][-2000:])
    msg = r["msg"].strip()
    if msg.startswith("Error: "):
        msg = msg[len("Error: "):]
    assert phrase in msg and "Traceback" not in msg and "Traceback" not in r["stderr"], (case_id, r["msg"])
    assert msg.count("\n") == 0 and re.search(r"[.)]$", msg), (case_id, r["msg"])     # one sentence
    before, after = r["counts"]
    assert after == before, (case_id, before, after)                                  # the scene as it was
    assert not r["changed"], case_id                                                  # and no file written
