"""The built extension in the real Blender 4.3 (Python 3.13, numpy 2): installs and enables through Blender's own
extension commands, runs its operators, the batch entry runs as ``blender -b -P … -- …``, and the UI test drives the
Kirin tab with a window (Auto-Rig, Generate, Generate Mesh with Rodin against the local stub, Esc) and saves
kirin_panel.png and kirin_posed.png (into docs/ with KIRIN_UPDATE_DOCS=1)."""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from conftest import ROOT, WORK

EXT = "/root/.config/blender/4.3/extensions/user_default/kirin"


def _result(r):
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("KIRIN_RESULT ")]
    assert lines, (r.stdout[-3000:], r.stderr[-3000:])
    return json.loads(lines[-1].split(" ", 1)[1])


@pytest.fixture(scope="module")
def clip():
    from kirin_core.body.model import load_default_model
    from kirin_core.motion.clip import MotionClip
    from kirin_core.motion.walk_cycle import walk_cycle
    m = load_default_model()
    j = m.rest_joints(None)
    r, t = walk_cycle(j, 2.0, 20)
    path = WORK / "walk.npz"
    MotionClip.from_matrices(20, r, t, j, name="walk").save(path, overwrite=True)
    return "/project/" + path.relative_to(ROOT).as_posix()


@pytest.fixture(scope="module")
def denoiser():
    """A tiny test denoiser under build/real (trained on this side with torch), as a /project path; "" without torch."""
    try:
        import torch  # noqa: F401
    except ImportError:
        return ""
    from tiny_denoiser import make_tiny_denoiser
    import shutil
    folder = WORK / "tinyden"
    shutil.rmtree(folder, ignore_errors=True)
    return "/project/" + make_tiny_denoiser(folder).relative_to(ROOT).as_posix()


def test_extension_installs_enables_and_runs(installed, real_blender, clip, denoiser):
    r = installed["install"]
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    out = WORK / "ext.glb"
    out.unlink(missing_ok=True)
    res = _result(real_blender.run("-b", "-P", "tests/real/ext_check.py", "--", clip,
                                   "/project/" + out.relative_to(ROOT).as_posix(), denoiser))
    assert "error" not in res, res.get("error")
    assert res["enabled"] and res["blender"].startswith("4.3") and res["python"].startswith("3.13")
    assert Path(res["core_file"]).parent == Path(res["core_bundled"])      # the copy bundled in the extension
    assert res["auto_rig"] == ["FINISHED"] and res["load_motion"] == ["FINISHED"] and res["export"] == ["FINISHED"]
    assert out.stat().st_size > 10_000
    if denoiser:     # a generation in Blender 4.3 / Python 3.13 / numpy 2 through the cp313 onnxruntime wheel
        assert res["generate"] == "FINISHED", res["generate"]
    else:
        assert res["generate"] == "FINISHED" or "denoiser" in res["generate"]


def test_batch_entry_as_blender_b_P(installed, real_blender, clip):
    jobs = WORK / "jobs.jsonl"
    jobs.write_text(json.dumps({"id": "horse", "preset": "horse", "motions": [clip], "formats": ["glb", "fbx"]})
                    + "\n" + json.dumps({"id": "bad", "mesh": "/project/build/real/missing.obj",
                                         "motions": [clip]}) + "\n")
    out = WORK / "batch_out"
    r = real_blender.run("-b", "-P", f"{EXT}/batch.py", "--", "--jobs", "/project/build/real/jobs.jsonl",
                         "--out", "/project/build/real/batch_out", "--overwrite", "--workers", "2")
    assert r.returncode == 1, r.stdout[-2000:] + r.stderr[-2000:]          # one job fails on purpose
    rep = {j["id"]: j for j in json.loads((out / "report.json").read_text())["jobs"]}
    assert json.loads((out / "report.json").read_text())["workers"] == 2     # two blender -b worker processes
    assert rep["horse"]["status"] == "ok" and len(rep["horse"]["outputs"]) == 2
    assert rep["bad"]["status"] == "failed" and "missing.obj" in rep["bad"]["error"]
    assert (out / "horse" / "horse_walk.fbx").exists()


def test_ui_panel_auto_rig_and_screenshots(installed, real_blender, clip, denoiser):
    # KIRIN_UPDATE_DOCS=1 writes the README's screenshots in docs/; otherwise they go to build/real/shots/
    shots = ROOT / "docs" if os.environ.get("KIRIN_UPDATE_DOCS") == "1" else WORK / "shots"
    if shots != ROOT / "docs":
        for name in ("kirin_panel.png", "kirin_posed.png"):
            (shots / name).unlink(missing_ok=True)
    res = _result(real_blender.run("-P", "tests/real/ui_panel.py", "--", clip,
                                   "/project/" + shots.relative_to(ROOT).as_posix(), denoiser, ui=True,
                                   timeout=600))
    assert "error" not in res, res.get("error")
    assert res["ui_category"] == "Kirin"
    # Esc: the modal Auto-Rig was running, is gone after the key, and left the scene as it was
    assert "KIRIN_OT_auto_rig" in res["modal_before_esc"] and "KIRIN_OT_auto_rig" not in res["modal_after_esc"]
    assert res["objects_after_cancel"] == res["objects_before_cancel"] and res["groups_after_cancel"] == 0
    assert res["auto_rig_invoke"] == ["RUNNING_MODAL"] and res["bones"] == 35
    assert res["load_motion"] == ["FINISHED"]
    if denoiser:     # Generate through the UI path: modal worker thread, then one new take
        assert res["generate_invoke"] == ["RUNNING_MODAL"] and res["takes_after"] == res["takes_before"] + 1
    # Rodin the interactive way (local stub): refused offline; Esc while it waits imports nothing; then a
    # finished job's mesh is imported, selected and active
    assert res["rodin_poll_offline"] is False and res["rodin_poll_online"] is True
    assert res["rodin_cancel_invoke"] == ["RUNNING_MODAL"] and res["rodin_cancel_polls"] >= 1
    assert "KIRIN_OT_rodin_mesh" in res["rodin_modal_before_esc"]
    assert "KIRIN_OT_rodin_mesh" not in res["rodin_modal_after_esc"]
    assert res["objects_after_rodin_cancel"] == res["objects_before_rodin"]
    assert res["rodin_invoke"] == ["RUNNING_MODAL"] and res["rodin_polls"] == 4
    assert res["rodin_objects"] == ["Rodin_kirin_rodin_wolf"] and res["rodin_active"] == "Rodin_kirin_rodin_wolf"
    assert res["rodin_vertices"] > 1000
    for name in ("kirin_panel.png", "kirin_posed.png"):
        assert (shots / name).stat().st_size > 10_000


def _median(xs):
    xs = sorted(xs)
    return xs[len(xs) // 2]


def test_ui_artist_session(installed, real_blender):
    """Issue 22's session on a mesh that is not the template (Quaternius Deer, its rig replaced), its buttons pressed
    by real clicks and keys: greyed buttons say why, real progress in Auto-Rig and Generate (the shipped denoiser),
    Esc within 0.5 s, the summary stays, Export asks where (unsaved .blend), creates the folder, follows the format,
    and asks before replacing."""
    import shutil
    src = ROOT.parent / "shared" / "data" / "quaternius" / "Deer.glb"
    if not src.exists():
        pytest.skip(f"{src} is missing")
    shutil.copy(src, WORK / "Deer.glb")
    shots = WORK / "session_shots"
    shutil.rmtree(shots, ignore_errors=True)
    out = WORK / "session_out"
    shutil.rmtree(out, ignore_errors=True)
    run = real_blender.run("-P", "tests/real/ui_session.py", "--", "/project/build/real/Deer.glb",
                           "/project/" + shots.relative_to(ROOT).as_posix(),
                           "/project/" + out.relative_to(ROOT).as_posix(), ui=True, timeout=900)
    res = _result(run)
    (WORK / "session_result.json").write_text(json.dumps(res, indent=1))       # the measurements, for the record
    (WORK / "session_console.txt").write_text(run.stdout + run.stderr)
    assert "error" not in res, res.get("error")
    # no console spam from Kirin's own work (the studio issue saw thousands of "Animation target ... not found")
    console = [ln for ln in (run.stdout + run.stderr).splitlines() if not ln.startswith("KIRIN_RESULT ")
               and ("not found" in ln.lower() or "warning" in ln.lower())]
    assert len(console) <= 5, console[:20]
    assert res["ui_category"] == "Kirin"
    # nothing selected (the startup Cube active but unselected): the box says so, the buttons are greyed with reasons
    assert res["asset_nothing"][0] == "Nothing selected"
    assert res["polls_nothing"] == {"auto_rig": False, "generate": False, "export": False}
    assert all(res["poll_why"].get(f"kirin.{n}") for n in ("auto_rig", "generate", "export"))
    assert res["import"] == ["FINISHED"] and res["asset_mesh"][0].startswith("Mesh: ")
    # every Kirin button below was pressed by a real click where the screen shows it (found by right-click probes)
    assert not res.get("click_failed"), res.get("click_failed")
    pressed = [c[0] for c in res["clicks"]]
    assert pressed.count("KIRIN_OT_auto_rig") == 4 and pressed.count("KIRIN_OT_generate") == 4
    assert pressed.count("KIRIN_OT_export") == 3 and res["hovers"][0][0] == "KIRIN_OT_auto_rig"
    # Import… opens the file browser; the folder and the file's name are typed into its bars
    assert res["import_browser"] and pressed[:3] == ["KIRIN_OT_import_mesh", "prop:directory", "prop:filename"]
    assert res["typed_prompt"] == "a deer trots forward, then stops and looks around, its tail swishing"
    # Auto-Rig: Esc cancels within 0.5 s and changes nothing; the full run's bar moves at least every 2 s
    assert all(res["rig_modal_before_esc"]) and _median(res["esc_latency_auto_rig_s"]) < 0.5
    assert max(res["esc_latency_auto_rig_s"]) < 1.0                       # (a loaded 2-core machine, software GL)
    assert res["objects_after_esc"] == res["objects_before_esc"]
    # (at least 20 distinct values, or 5 a second on a run shorter than 4 s: the 4k-vertex deer rigs in 1.6 s idle)
    assert res["bones"] == 35 and res["rig_panel_gap_s"] < 2.0 and res["rig_panel_values"] > min(20, 5 * res["rig_s"])
    assert res["rig_summary"][0] == "Auto-Rig" and "confidence" in res["rig_summary"][2]
    assert "GEOMETRY_OT_attribute_convert" not in res["info_log_ops"]
    assert res["info_log"]["attribute_convert"] == 0, res["info_log"]        # no log spam from Kirin's own work
    assert res["info_log"]["rigged"], res["info_log"]                         # but the result is reported
    # Generate: the same for sampling, decoding and baking; readable take names; the prompt remembered
    assert all(res["gen_modal_before_esc"]) and _median(res["esc_latency_generate_s"]) < 0.5
    assert max(res["esc_latency_generate_s"]) < 1.0 and res["takes_after_cancel"] == 0
    assert res["gen_panel_gap_s"] < 2.0 and len(res["takes"]) == 2
    assert all(n.startswith("deer_trots_forward_then_stops_s0_v") for n in res["takes"])
    assert res["recent"][0].startswith("a deer trots forward")
    # Export: a browser for an unsaved .blend; a missing folder made; FBX preset → .fbx; overwrite asked
    assert res["blend_saved"] is False
    assert res["file_browser_open"] and res["file_browser_closed"]
    assert res["export_settings"][:2] == ["FBX", "unity"] and res["export_settings"][2].endswith("deer.fbx")
    assert res["export_file"] and "Created the folder" in res["export_summary"]
    assert res["overwritten_after_confirm"]
    for name in res["shots"]:
        assert (shots / name).stat().st_size > 10_000
    if os.environ.get("KIRIN_UPDATE_DOCS") == "1":       # the README's session pictures
        for name in DOC_SHOTS:
            shutil.copy(shots / name, ROOT / "docs" / name)


DOC_SHOTS = ("session_0_greyed_tooltip.png",
             "session_1_nothing_selected.png", "session_3_auto_rig_progress.png", "session_4_rigged.png",
             "session_5_generate_progress.png", "session_6_generated.png", "session_8_exported.png",
             "session_posed.png", "session_animated.png")
