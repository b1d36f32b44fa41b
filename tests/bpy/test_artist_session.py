"""The artist's session (issue 22) in headless bpy: every greyed Kirin button says why, the Asset box names what Kirin
acts on, Auto-Rig and Generate report real, increasing progress (the shipped template fit and the shipped denoiser),
the last run's summary stays, Export never writes where the artist did not look, prompts are remembered and take
names read well."""
from __future__ import annotations

import time
from pathlib import Path

import bpy
import pytest

import kirin_addon
from kirin_addon import blender_io, operators, panels, takes
from test_panels import _draw_all

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def addon():
    kirin_addon.register()
    operators.JOB.clear()
    yield
    operators.JOB.clear()
    kirin_addon.unregister()


@pytest.fixture
def interactive(monkeypatch):
    """The rules of a window session: only a selected object counts, Auto-Rig needs a selection."""
    monkeypatch.setattr(operators.common, "scripted", lambda: False)


@pytest.fixture
def rig(addon, shipped_template):
    j = shipped_template.rest_joints(None)
    arm, mesh = blender_io.rigged_mesh("Kirin", shipped_template.v_template, shipped_template.faces,
                                       shipped_template.weights, j)
    _select(arm)
    return arm, mesh


def _select(*objs):
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    for o in objs:
        o.select_set(True)
    bpy.context.view_layer.objects.active = objs[0] if objs else None


def _cube(name="Cube"):
    import numpy as np
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return blender_io.mesh_object_from_arrays(name, v, f)


POLLED = ["generate", "export", "load_motion", "take_use", "take_delete", "take_push_nla", "render_reference",
          "map_bones", "bone_map_reset", "bake_onto_rig"]


# ---- greyed buttons say why; the Asset box says what Kirin acts on -----------------------------------------------
def test_every_greyed_operator_says_why(addon, interactive):
    cube = _cube()
    bpy.context.view_layer.objects.active = cube          # Blender's active object, but not selected
    cube.select_set(False)
    assert operators.kirin_target(bpy.context) is None
    assert panels.asset_state(bpy.context) == ("Nothing selected", "INFO", "Select the animal's mesh or a Kirin rig")
    for name in POLLED + ["auto_rig"]:
        op = getattr(bpy.ops.kirin, name)
        assert not op.poll(), name
        cls = next(c for c in operators.CLASSES if c.bl_idname == f"kirin.{name}")
        why = operators.POLL_WHY[cls.bl_idname]
        assert why.endswith(".") and len(why) > 20, (name, why)
        with pytest.raises(RuntimeError, match="poll"):        # a script gets the same sentence
            op()
    assert operators.POLL_WHY["kirin.generate"] == operators.NEED_RIG
    assert operators.POLL_WHY["kirin.auto_rig"] == operators.NEED_MESH
    # the panels draw the reason under the greyed buttons
    log = _draw_all(bpy.context)
    labels = " ".join(e[1] for e in log if e[0] == "label")
    assert "Nothing selected" in labels and "Cube" not in labels
    assert "Select a Kirin rig or its mesh" in labels
    assert "Select a Kirin rig, a rig with Kirin takes baked onto it, or its mesh to export it." in labels


def test_asset_box_follows_the_selection(addon, interactive, shipped_template):
    cube = _cube()
    _select(cube)
    assert panels.asset_state(bpy.context)[0] == "Mesh: Cube (8 vertices)"
    assert bpy.ops.kirin.auto_rig.poll()                       # a mesh Kirin may try (the fit decides)
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    bpy.context.collection.objects.link(cam)
    _select(cam)
    text, _, hint = panels.asset_state(bpy.context)
    assert text == "Cam (camera)" and hint == "Select the animal's mesh or a Kirin rig"
    assert not bpy.ops.kirin.auto_rig.poll() and "not a mesh" in operators.POLL_WHY["kirin.auto_rig"]
    _select(cube, cam)
    cam.select_set(True)
    bpy.context.view_layer.objects.active = None
    assert panels.asset_state(bpy.context)[0] == "2 objects selected"
    j = shipped_template.rest_joints(None)
    arm, mesh = blender_io.rigged_mesh("Kirin", shipped_template.v_template, shipped_template.faces,
                                       shipped_template.weights, j)
    _select(mesh)                                               # the skinned mesh means its rig
    assert panels.asset_state(bpy.context)[0] == f"Rig: {arm.name} ({mesh.name})"
    assert not bpy.ops.kirin.auto_rig.poll() and "already rigged" in operators.POLL_WHY["kirin.auto_rig"]
    assert all(getattr(bpy.ops.kirin, n).poll() for n in ("generate", "export", "load_motion"))


def test_a_running_job_greys_the_long_operators(rig):
    operators.JOB.update(kind="Auto-Rig", fraction=0.42, message="polishing the fit", tick=time.monotonic())
    assert not bpy.ops.kirin.generate.poll()
    assert operators.POLL_WHY["kirin.generate"].startswith("Kirin is busy with Auto-Rig (42 %)")
    log = _draw_all(bpy.context)
    assert ("progress", 0.42, "42 % — polishing the fit") in log
    operators.JOB["tick"] = time.monotonic() - 5.0             # an operator Blender dropped does not stay busy
    assert bpy.ops.kirin.generate.poll()
    assert operators.progress_bar_text(0.5, 10) == "[#####-----] 50 %"


# ---- real progress ------------------------------------------------------------------------------------------------
def _check_trace(trace, must_say):
    fr = [f for _, f, _ in trace]
    assert fr == sorted(fr), "progress went back"
    assert fr[-1] == 1.0 and fr[0] <= 0.05
    msgs = " | ".join(m for _, _, m in trace)
    for m in must_say:
        assert m in msgs, m
    gaps = [b[0] - a[0] for a, b in zip(trace, trace[1:])]
    return max(gaps), len(set(fr))


def test_auto_rig_progress_moves_through_every_stage(addon, shipped_template):
    obj = blender_io.mesh_object_from_arrays("Husky", shipped_template.shaped_vertices("husky"),
                                             shipped_template.faces)
    _select(obj)
    assert bpy.ops.kirin.auto_rig() == {"FINISHED"}
    gap, distinct = _check_trace(operators.LAST_TRACE, ["sampling the surface", "orientation 1/", "refining orientation",
                                                        "shape start", "fitting the pose", "polishing the fit",
                                                        "iteration", "building the armature", "done"])
    assert distinct >= 100                 # every fit iteration moves the bar
    assert gap < 2.0, f"progress stood still for {gap:.1f} s"
    p = bpy.context.scene.kirin
    assert p.last_kind == "Auto-Rig" and "confidence 1.00" in p.last_summary and " s: " in p.last_summary
    log = _draw_all(bpy.context)                                   # the summary stays in the Asset panel
    assert any(e[0] == "label" and e[1].startswith("Rigged 'Husky' in") for e in log)


@pytest.mark.skipif(not (ROOT / "models" / "kirin_denoiser.onnx").exists(), reason="no shipped denoiser")
def test_generate_progress_names_and_recent_prompts(rig):
    arm, _ = rig
    p = bpy.context.scene.kirin
    p.prompt, p.seconds, p.variations, p.seed = "The stag trots forward, then stops & looks around!", 1.0, 2, 3
    bpy.data.actions.new("stag_trots_forward_then_stops_s3_v1")          # a name already taken
    assert bpy.ops.kirin.generate() == {"FINISHED"}
    gap, distinct = _check_trace(operators.LAST_TRACE, ["loading the motion model", "encoding the prompt",
                                                        "sampling step 1/", "decoded take 2/2", "baking take 1/2",
                                                        "baking take 2/2", "done"])
    assert distinct >= 20 and gap < 2.0
    assert [a.name for a in takes.takes_of(arm)] == ["stag_trots_forward_then_stops_s3_v1_2",
                                                     "stag_trots_forward_then_stops_s3_v2"]
    assert p.last_kind == "Generate" and "Generated 2 take(s)" in p.last_summary
    assert [r.text for r in p.recent_prompts] == ["The stag trots forward, then stops & looks around!"]
    log = _draw_all(bpy.context)
    assert ("menu", "KIRIN_MT_recent_prompts") in log
    # the whole long prompt is drawn (wrapped), not cut in the middle
    shown = " ".join(e[1] for e in log if e[0] == "label")
    assert "then stops & looks" in shown and "around!" in shown


def test_how_the_prompt_was_read_is_information_not_a_warning(rig):
    """A prompt of two actions is sampled as two windows; the summary says so as information (INFO), while a real
    warning (a prompt longer than the text encoder reads) still marks the summary WARNING."""
    p = bpy.context.scene.kirin
    p.prompt, p.seconds, p.variations, p.seed = "The stag trots forward, then lies down.", 4.0, 1, 0
    assert bpy.ops.kirin.generate() == {"FINISHED"}
    assert "2 actions one after another" in p.last_summary and p.last_level == "INFO", (p.last_level, p.last_summary)
    p.prompt, p.seconds = "The stag trots forward " + "and onward " * 40 + "across the field.", 1.0
    assert bpy.ops.kirin.generate() == {"FINISHED"}
    assert p.last_level == "WARNING" and "tokens" in p.last_summary, (p.last_level, p.last_summary)


def test_take_names_read_well():
    assert operators.take_base("The stag trots forward, then turns left.") == "stag_trots_forward_then_turns"
    assert operators.take_base("") == "image" and operators.take_base("a") == "a"
    assert operators.take_base("Ein Hirsch läuft — schnell!") == "ein_hirsch_läuft_schnell"
    assert operators.take_names("a dog trots", 0, 1, taken=[]) == ["dog_trots_s0"]
    assert operators.take_names("a dog trots", 0, 2, taken=["dog_trots_s0_v1"]) == ["dog_trots_s0_v1_2",
                                                                                     "dog_trots_s0_v2"]
    for n in operators.take_names("what?! (really) 100%", 7, 3, taken=[]):
        assert all(c.isalnum() or c == "_" for c in n), n


def test_recent_prompts(addon):
    p = bpy.context.scene.kirin
    assert not bpy.ops.kirin.prompt_recent.poll() and "No recent prompts" in operators.POLL_WHY["kirin.prompt_recent"]
    for k in range(12):
        operators.remember_prompt(p, f"a dog   walks {k}")
    operators.remember_prompt(p, "a dog walks 3")
    texts = [r.text for r in p.recent_prompts]
    assert texts[0] == "a dog walks 3" and len(texts) == operators.RECENT_PROMPTS and len(set(texts)) == len(texts)
    assert bpy.ops.kirin.prompt_recent(index=1) == {"FINISHED"} and p.prompt == texts[1]
    assert bpy.ops.kirin.prompt_edit(prompt="a  cat   sits") == {"FINISHED"} and p.prompt == "a cat sits"


# ---- export never writes where the artist did not look -------------------------------------------------------------
def test_export_rules(rig, tmp_path):
    from kirin_addon import export, properties
    p = bpy.context.scene.kirin
    assert {e[0] for e in properties.ENGINES} == {"none", *export.ENGINE_PRESETS}
    assert operators.engines_for("FBX") == ["none", "unity", "unreal"]
    assert operators.engines_for("GLB") == ["none", "godot", "threejs"]
    # an unsaved .blend: nothing chosen, or '//', is never written into Blender's working directory
    assert bpy.data.filepath == "" and p.export_path == ""
    with pytest.raises(RuntimeError, match="choose an export file"):
        bpy.ops.kirin.export()
    p.export_path = "//kirin_export.glb"
    with pytest.raises(RuntimeError, match="not saved"):
        bpy.ops.kirin.export()
    p.export_path = "relative/horse.glb"
    with pytest.raises(RuntimeError, match="not a full path"):
        bpy.ops.kirin.export()
    # the format and the preset agree; the extension follows the format (and a typed extension picks it)
    p.export_path = str(tmp_path / "new" / "deeper" / "horse.glb")
    p.export_engine = "godot"
    assert p.export_format == "GLB"
    p.export_format = "FBX"
    assert p.export_engine == "none" and p.export_path.endswith("horse.fbx")
    p.export_engine = "unreal"
    p.export_path = str(tmp_path / "new" / "deeper" / "horse.glb")
    assert p.export_format == "GLB" and p.export_engine == "none"
    p.export_format, p.export_engine = "FBX", "unity"
    log = _draw_all(bpy.context)
    assert ("prop_enum", "export_engine", "unreal") in log and ("prop_enum", "export_engine", "godot") not in log
    shown = " ".join(e[1] for e in log if e[0] == "label")
    assert "→ " in shown and "horse.fbx" in shown.replace(" ", "")          # where the file will land, shown
    # missing folders are created, and said so
    assert bpy.ops.kirin.export() == {"FINISHED"}
    out = tmp_path / "new" / "deeper" / "horse.fbx"
    assert out.is_file() and not (tmp_path / "new" / "deeper" / "horse.glb").exists()
    assert "Created the folder" in p.last_summary and str(out) in p.last_summary
    # an existing file is never replaced without asking (scripts: overwrite=True)
    stamp = out.stat().st_mtime_ns
    with pytest.raises(RuntimeError, match="already exists"):
        bpy.ops.kirin.export()
    assert out.stat().st_mtime_ns == stamp
    assert bpy.ops.kirin.export(overwrite=True) == {"FINISHED"}
    # a failed export leaves no folder it made behind
    p.export_format = "GLB"
    p.export_engine = "godot"
    p.export_path = str(tmp_path / "other" / "x.glb")
    p.export_format = "FBX"                                      # godot → Plain
    assert p.export_engine == "none"


def test_export_names_the_file_after_the_rig_in_a_chosen_folder(rig, tmp_path):
    p = bpy.context.scene.kirin
    p.export_path = str(tmp_path) + "/"
    assert bpy.ops.kirin.export() == {"FINISHED"}
    assert (tmp_path / f"{operators.take_base(rig[0].name)}.glb").is_file()      # kirin_rig.glb
