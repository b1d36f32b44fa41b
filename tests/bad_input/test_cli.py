"""The bad-input corpus (issue 20), CLI part: one table of cases, each run through ``kirin_core.cli.main`` in this
process; each must exit 2 with one sentence on one line (no traceback) and leave its output folder exactly as it
was (and the shared inputs too). The commands that need Blender are in test_bpy.py (one subprocess for all)."""
from __future__ import annotations

import os
import re

import pytest

from kirin_core.cli import main

from .conftest import snapshot

PROMPT = ["generate", "--prompt", "a dog walks"]
OUT = ["--out", "{out}/a.npz"]
CHECK = ["data", "check"]
RECON = ["recon", "--out", "{out}/r.npz", "--video-dir"]

# (case id, argv after `kirin`, a phrase the one sentence must contain). "{out}" is the case's own folder (it holds
# existing.npz, a_dir/ and a_file); "{in}" the shared folder of tiny bad inputs (tests/bad_input/inputs.py).
CASES = [
    # ---- generate: numbers (each bound checked before any model is loaded)
    ("generate-seed-negative", PROMPT + ["--seed", "-1"] + OUT, "seed must be a whole number"),
    ("generate-seed-too-big", PROMPT + ["--seed", str(2 ** 32)] + OUT, "seed must be a whole number"),
    ("generate-seed-text", PROMPT + ["--seed", "abc"] + OUT, "invalid int value"),
    ("generate-seed-float", PROMPT + ["--seed", "1.5"] + OUT, "invalid int value"),
    ("generate-guidance-huge", PROMPT + ["--guidance", "1e9"] + OUT, "at most 20"),
    ("generate-guidance-nan", PROMPT + ["--guidance", "nan"] + OUT, "finite number"),
    ("generate-guidance-inf", PROMPT + ["--guidance", "inf"] + OUT, "finite number"),
    ("generate-guidance-zero", PROMPT + ["--guidance", "0"] + OUT, "above 0"),
    ("generate-guidance-negative", PROMPT + ["--guidance", "-2"] + OUT, "above 0"),
    ("generate-guidance-text", PROMPT + ["--guidance", "lots"] + OUT, "invalid float value"),
    ("generate-flight-guidance-negative", PROMPT + ["--flight-guidance", "-1"] + OUT, "from 0 to"),
    ("generate-flight-guidance-huge", PROMPT + ["--flight-guidance", "1e6"] + OUT, "from 0 to"),
    ("generate-flight-guidance-nan", PROMPT + ["--flight-guidance", "nan"] + OUT, "finite number"),
    ("generate-variations-1000", PROMPT + ["--variations", "1000"] + OUT, "from 1 to 16"),
    ("generate-variations-0", PROMPT + ["--variations", "0"] + OUT, "from 1 to 16"),
    ("generate-variations-negative", PROMPT + ["--variations", "-3"] + OUT, "from 1 to 16"),
    ("generate-steps-0", PROMPT + ["--steps", "0"] + OUT, "sampling steps must be from 1"),
    ("generate-steps-negative", PROMPT + ["--steps", "-5"] + OUT, "sampling steps must be from 1"),
    ("generate-steps-huge", PROMPT + ["--steps", "100000"] + OUT, "sampling steps must be from 1"),
    ("generate-seconds-nan", PROMPT + ["--seconds", "nan"] + OUT, "number of seconds"),
    ("generate-method-unknown", PROMPT + ["--method", "euler"] + OUT, "invalid choice"),
    ("generate-fps-0", PROMPT + ["--fps", "0"] + OUT, "frame rate must be a number of frames per second"),
    ("generate-fps-huge", PROMPT + ["--fps", "1000"] + OUT, "frames per second from 1 to 240"),
    ("generate-fps-nan", PROMPT + ["--fps", "nan"] + OUT, "frame rate must be"),
    # ---- generate: prompt, image, model, output
    ("generate-empty-prompt", ["generate", "--prompt", "  "] + OUT, "prompt is empty"),
    ("generate-whitespace-prompt", ["generate", "--prompt", "\n\t "] + OUT, "prompt is empty"),
    ("generate-missing-image", ["generate", "--image", "{out}/nope.png"] + OUT, "does not exist"),
    ("generate-image-is-folder", ["generate", "--image", "{in}/folder.png"] + OUT, "is a folder"),
    ("generate-no-out", PROMPT, "required: --out"),
    ("generate-output-folder", PROMPT + ["--out", "{out}"], "must end in"),
    ("generate-output-txt", PROMPT + ["--out", "{out}/a.txt"], "must end in"),
    ("generate-existing-output", PROMPT + ["--out", "{out}/existing.npz"], "already exists; pass --overwrite"),
    ("generate-existing-variation", PROMPT + ["--variations", "2", "--out", "{out}/v.npz"], "already exists"),
    ("generate-output-is-dir", PROMPT + ["--out", "{out}/a_dir.npz"], "is a folder"),
    ("generate-output-is-dir-overwrite", PROMPT + ["--out", "{out}/a_dir.npz", "--overwrite"], "is a folder"),
    ("generate-output-under-file", PROMPT + ["--out", "{out}/a_file/x.npz"], "is a file"),
    ("generate-output-read-only", PROMPT + ["--out", "{out}/ro/x.npz"], "not writable"),
    ("generate-model-glb", PROMPT + ["--model", "{in}/rand.glb"] + OUT, "must be an .onnx file"),
    ("generate-model-folder", PROMPT + ["--model", "{in}/folder.onnx"] + OUT, "is a folder"),
    ("generate-model-missing", PROMPT + ["--model", "{out}/none.onnx"] + OUT, "is missing"),
    # ---- model info
    ("model-info-random-bytes", ["model", "info", "{in}/rand.bin"], "not an .npz archive"),
    ("model-info-random-npz", ["model", "info", "{in}/rand.npz"], "not an .npz archive"),
    ("model-info-text", ["model", "info", "{in}/text.npz"], "not an .npz archive"),
    ("model-info-empty", ["model", "info", "{in}/empty.npz"], "not an .npz archive"),
    ("model-info-truncated", ["model", "info", "{in}/truncated.npz"], "truncated or corrupt"),
    ("model-info-pickled-arrays", ["model", "info", "{in}/pickled.npz"], "not a readable body-model file"),
    ("model-info-other-npz", ["model", "info", "{in}/other.npz"], "not a Kirin body-model file"),
    ("model-info-random-pickle", ["model", "info", "{in}/rand.pkl"], "SMAL"),
    ("model-info-crafted-pickle", ["model", "info", "{in}/evil.pkl"], "not loaded"),
    ("model-info-folder", ["model", "info", "{in}/folder.npz"], "is a folder"),
    ("model-info-missing", ["model", "info", "{out}/none.npz"], "does not exist"),
    # ---- data check / stats
    ("data-check-missing", CHECK + ["{out}/nothing"], "does not exist"),
    ("data-check-a-file", CHECK + ["{in}/a_file"], "is a file"),
    ("data-check-no-index", CHECK + ["{in}/ds_empty"], "has no index.jsonl"),
    ("data-check-entry-without-file", CHECK + ["{in}/ds_nofile"], "has no \"file\""),
    ("data-check-entry-a-list", CHECK + ["{in}/ds_list"], "not a JSON object"),
    ("data-check-bad-json", CHECK + ["{in}/ds_badjson"], "not valid JSON"),
    ("data-check-missing-clip", CHECK + ["{in}/ds_missingclip"], "does not exist"),
    ("data-check-random-clip", CHECK + ["{in}/ds_randclip"], "not a readable"),
    ("data-check-limit-0", CHECK + ["{in}/ds_missingclip", "--limit", "0"], "--limit must be"),
    ("data-check-limit-negative", CHECK + ["{in}/ds_missingclip", "--limit", "-1"], "--limit must be"),
    ("data-check-limit-text", CHECK + ["{in}/ds_missingclip", "--limit", "all"], "invalid int value"),
    ("data-stats-missing", ["data", "stats", "{out}/nothing"], "does not exist"),
    ("data-stats-entry-without-file", ["data", "stats", "{in}/ds_nofile"], "has no \"file\""),
    ("data-stats-bad-json", ["data", "stats", "{in}/ds_badjson"], "not valid JSON"),
    # ---- recon / recon-dataset
    ("recon-iters-0", RECON + ["{in}/vid_ok", "--iters-per-epoch", "0"], "--iters-per-epoch must be from 1"),
    ("recon-iters-negative", RECON + ["{in}/vid_ok", "--iters-per-epoch", "-5"], "--iters-per-epoch must be"),
    ("recon-iters-huge", RECON + ["{in}/vid_ok", "--iters-per-epoch", "10000000"], "--iters-per-epoch must be"),
    ("recon-video-missing", RECON + ["{out}/novideo"], "does not exist"),
    ("recon-video-is-file", RECON + ["{in}/a_file"], "takes a folder"),
    ("recon-no-meta", RECON + ["{in}/vid_nometa"], "has no meta.json"),
    ("recon-meta-not-json", RECON + ["{in}/vid_badmeta"], "not valid JSON"),
    ("recon-meta-wrong-format", RECON + ["{in}/vid_wrongformat"], "is not a kirin-recon-video"),
    ("recon-mask-not-png", RECON + ["{in}/vid_notpng"], "not a readable PNG"),
    ("recon-mask-jpeg", RECON + ["{in}/vid_jpeg"], "not a PNG"),
    ("recon-masks-npy-random", RECON + ["{in}/vid_masks_rand"], "not a readable mask array"),
    ("recon-keypoints-random", RECON + ["{in}/vid_kp_rand"], "not a readable keypoint array"),
    ("recon-out-existing", ["recon", "--video-dir", "{in}/vid_ok", "--out", "{out}/existing.npz"], "already exists"),
    ("recon-out-folder", ["recon", "--video-dir", "{in}/vid_ok", "--out", "{out}/a_dir"], "is a folder"),
    ("recon-out-txt", ["recon", "--video-dir", "{in}/vid_ok", "--out", "{out}/r.txt"], "must name a clip .npz"),
    ("recon-model-random", RECON + ["{in}/vid_ok", "--model", "{in}/rand.npz"], "not an .npz archive"),
    ("recon-dataset-list-missing", ["recon-dataset", "--videos", "{out}/none.txt", "--captions", "{in}/captions.json",
                                    "--out", "{out}/ds"], "does not exist"),
    ("recon-dataset-list-folder", ["recon-dataset", "--videos", "{in}/folder", "--captions", "{in}/captions.json",
                                   "--out", "{out}/ds"], "is a folder"),
    ("recon-dataset-iters-0", ["recon-dataset", "--videos", "{in}/videos_missing.txt", "--captions",
                               "{in}/captions.json", "--out", "{out}/ds", "--iters-per-epoch", "0"],
     "--iters-per-epoch must be"),
    # ---- export denoiser (torch files are read as data only)
    ("export-denoiser-missing", ["export", "denoiser", "{out}/none.pt", "--out", "{out}/d.onnx"], "does not exist"),
    ("export-denoiser-folder", ["export", "denoiser", "{in}/folder.pt", "--out", "{out}/d.onnx"], "is a folder"),
    ("export-denoiser-random", ["export", "denoiser", "{in}/rand.pt", "--out", "{out}/d.onnx"], "was not loaded"),
    ("export-denoiser-crafted", ["export", "denoiser", "{in}/evil.pt", "--out", "{out}/d.onnx"], "was not loaded"),
    # ---- data render / build / supplement
    ("data-render-fps-0", ["data", "render", "{in}/walk.npz", "--out", "{out}/o.gif", "--fps", "0"], "above 0"),
    ("data-render-fps-nan", ["data", "render", "{in}/walk.npz", "--out", "{out}/o.gif", "--fps", "nan"], "above 0"),
    ("data-render-size-text", ["data", "render", "{in}/walk.npz", "--out", "{out}/o.gif", "--size", "abc"],
     "WIDTHxHEIGHT"),
    ("data-render-size-huge", ["data", "render", "{in}/walk.npz", "--out", "{out}/o.gif", "--size", "99999x2"],
     "WIDTHxHEIGHT"),
    ("data-render-frames-0", ["data", "render", "{in}/walk.npz", "--out", "{out}/o.png", "--frames", "0"],
     "from 1 to 64"),
    ("data-render-seconds-negative", ["data", "render", "{in}/walk.npz", "--out", "{out}/o.gif", "--seconds", "-1"],
     "above 0"),
    ("data-render-out-txt", ["data", "render", "{in}/walk.npz", "--out", "{out}/o.txt"], "must end in .gif"),
    ("data-render-clip-missing", ["data", "render", "{out}/none.npz", "--out", "{out}/o.gif"], "does not exist"),
    ("data-build-clips-0", ["data", "build", "--out", "{out}/ds", "--clips", "0"], "at least one clip"),
    ("data-build-clips-negative", ["data", "build", "--out", "{out}/ds", "--clips", "-1"], "at least one clip"),
    ("data-build-workers-0", ["data", "build", "--out", "{out}/ds", "--clips", "2", "--workers", "0"],
     "--workers must be from 1"),
    ("data-build-out-is-file", ["data", "build", "--out", "{out}/a_file", "--clips", "2"], "not a folder"),
    ("data-supplement-base-without-index", ["data", "supplement", "--base", "{in}/ds_empty", "--out", "{out}/s",
                                            "--clips", "1"], "no index.jsonl"),
    # ---- evaluations and benchmarks: their numbers before any work
    ("eval-prompts-samples-0", ["eval", "prompts", "--samples", "0"], "at least one sample"),
    ("eval-prompts-steps-0", ["eval", "prompts", "--steps", "0"], "--steps must be from 1 to 1000"),
    ("eval-realism-seeds-1", ["eval", "realism", "--seeds", "1", "--source", "synth"], "at least 2 seeds"),
    ("eval-realism-seconds-negative", ["eval", "realism", "--seconds", "-1", "--source", "synth"],
     "--seconds must be above 0"),
    ("bench-generate-repeats-0", ["bench", "generate", "--repeats", "0"], "--repeats must be from 1"),
    ("bench-generate-threads-0", ["bench", "generate", "--threads", "0"], "--threads must be from 1"),
    ("bench-direct-seeds-0", ["bench", "direct", "--seeds", "0"], "--seeds: must be from 1"),
    ("bench-direct-repeats-x", ["bench", "direct", "--repeats", "x"], "--repeats: must be a whole number"),
    ("export-encoders-out-missing", ["export", "encoders", "--out", "{out}/nothere"], "does not exist"),
    ("export-encoders-max-tokens-0", ["export", "encoders", "--out", "{out}", "--max-tokens", "0"], "at least 3"),
    ("template-build-out-folder", ["template", "build", "--out", "{out}/a_dir"], "is a folder"),
    ("template-build-out-existing", ["template", "build", "--out", "{out}/existing.npz"], "already exists"),
    ("recon-dataset-out-is-file", ["recon-dataset", "--videos", "{in}/videos_missing.txt", "--captions",
                                   "{in}/captions.json", "--out", "{out}/a_file"], "is a file"),
    ("recon-dataset-bad-captions", ["recon-dataset", "--videos", "{in}/videos_missing.txt", "--captions",
                                    "{in}/text.json", "--out", "{out}/ds"], "captions"),
    # ---- other commands
    ("no-such-command", ["frobnicate"], "invalid choice"),
    ("unknown-option", ["generate", "--prompt", "a dog", "--colour", "red"] + OUT, "unrecognized arguments"),
    ("data-check-no-dir", CHECK, "required: dir"),
    ("train-config-missing", ["train", "--config", "{out}/none.json"], "does not exist"),
    ("train-config-folder", ["train", "--config", "{in}/folder.json"], "is a folder"),
    ("train-config-not-json", ["train", "--config", "{in}/text.json"], "not valid"),
    ("template-eval-random-model", ["template", "eval", "--model", "{in}/rand.npz"], "not an .npz archive"),
]


@pytest.fixture
def case_dir(tmp_path, monkeypatch):
    (tmp_path / "existing.npz").write_bytes(b"not touched")
    (tmp_path / "v_01.npz").write_bytes(b"not touched")
    (tmp_path / "a_dir.npz").mkdir()
    (tmp_path / "a_dir").mkdir()
    (tmp_path / "a_file").write_text("a file\n")
    (tmp_path / "ro").mkdir()
    real_access = os.access
    ro = str(tmp_path / "ro")

    def access(path, mode, *a, **k):            # a read-only folder, also when the tests run as root
        if str(path).rstrip("/") == ro and mode & os.W_OK:
            return False
        return real_access(path, mode, *a, **k)
    monkeypatch.setattr(os, "access", access)
    return tmp_path


@pytest.mark.parametrize("case_id,argv,phrase", CASES, ids=[c[0] for c in CASES])
def test_bad_input_gets_one_sentence_and_changes_nothing(case_id, argv, phrase, case_dir, inputs, capsys, recwarn):
    before = snapshot(case_dir)
    code = main([a.replace("{out}", str(case_dir)).replace("{in}", str(inputs)) for a in argv])
    err = capsys.readouterr().err
    assert code == 2, (case_id, err)
    assert phrase in err and "Traceback" not in err, (case_id, err)
    assert err.strip().count("\n") == 0, (case_id, err)                           # one sentence, one line
    assert re.search(r"[.)]$", err.strip()), (case_id, err)                     # … and a whole one
    assert snapshot(case_dir) == before, case_id
    shown = [str(w.message) for w in recwarn if issubclass(w.category, (UserWarning, RuntimeWarning))]
    assert not shown, (case_id, shown)                  # a warning would be a second line on a user's terminal
