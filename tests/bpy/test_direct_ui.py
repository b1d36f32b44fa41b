"""Directing the animal from the add-on (issue 23) and the studio export options (issue 19 §1), in headless bpy with
the shipped denoiser: a curve in the Motion panel is followed, marks placed from the timeline are hit (place and
heading), a sequence of prompts makes one take of their total length, the Takes panel joins and re-does takes, the
Export panel's bone names and ground bone reach the GLB; every new button says why when it is greyed."""
from __future__ import annotations

import json
import math
import struct
from pathlib import Path

import bpy
import numpy as np
import pytest

import kirin_addon
from kirin_addon import blender_io, operators, takes

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def addon():
    kirin_addon.register()
    operators.JOB.clear()
    yield
    operators.JOB.clear()
    kirin_addon.unregister()


@pytest.fixture
def rig(addon, shipped_template):
    if not (ROOT / "models" / "kirin_denoiser.onnx").exists():
        pytest.skip("the shipped denoiser is not in models/")
    bpy.context.scene.render.fps = 20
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


def _root(arm, frame):
    """World ground position and Kirin heading (degrees: 0 faces −Y, + turned left) of the root bone at ``frame``."""
    bpy.context.scene.frame_set(int(frame))
    m = np.array(arm.matrix_world @ arm.pose.bones["root"].matrix)
    fwd = m[:3, 1]                                  # the root bone's Y axis: the way the animal faces
    return m[:2, 3].copy(), math.degrees(math.atan2(fwd[0], -fwd[1]))


def _body_heading(arm, frame):
    """Heading of the body itself (root → head over the ground), to check the root's axis means what it says."""
    bpy.context.scene.frame_set(int(frame))
    mw = arm.matrix_world
    d = np.array(mw @ arm.pose.bones["Head"].head - mw @ arm.pose.bones["root"].head)
    return math.degrees(math.atan2(d[0], -d[1]))


def _frames(act):
    lo, hi = act.frame_range
    return int(round(hi - lo)) + 1


def _active(arm):
    return arm.animation_data.action


def _generate(prompt, seconds, seed=0):
    p = bpy.context.scene.kirin
    p.seed = seed
    assert bpy.ops.kirin.generate(prompt=prompt, seconds=seconds) == {"FINISHED"}


def _glb_json(path):
    data = Path(path).read_bytes()
    length, kind = struct.unpack_from("<II", data, 12)
    assert kind == 0x4E4F534A
    return json.loads(data[20:20 + length])


def _angle(a, b):
    return abs((a - b + 180.0) % 360.0 - 180.0)


# ---- export options -------------------------------------------------------------------------------------------------
def test_export_bone_names_and_ground_bone(rig, tmp_path):
    arm, _ = rig
    _generate("a horse walks forward", 2.0)
    p = bpy.context.scene.kirin
    p.export_format = "GLB"
    p.export_path = str(tmp_path / "horse.glb")
    p.export_bone_names = "blender"
    p.export_ground = "root_motion"
    assert bpy.ops.kirin.export() == {"FINISHED"}
    doc = _glb_json(tmp_path / "horse.glb")
    names = {n.get("name") for n in doc["nodes"]}
    assert "ground" in names
    assert any(n.endswith(".L") for n in names if n) and any(n.endswith(".R") for n in names if n)
    bonemap = json.loads((tmp_path / "horse.bonemap.json").read_text())
    assert bonemap["bones"]["LLeg1"] == "FrontLeg1.L" and "FrontLeg1.L" in names
    assert "bonemap" in p.last_summary
    # Unreal names, in place: its own map; SMAL names and no ground bone: no map, no ground
    p.export_path = str(tmp_path / "horse_ue.glb")
    p.export_bone_names, p.export_ground = "unreal", "in_place"
    assert bpy.ops.kirin.export() == {"FINISHED"}
    names = {n.get("name") for n in _glb_json(tmp_path / "horse_ue.glb")["nodes"]}
    assert "ground" in names and any(n.endswith("_l") for n in names if n)
    p.export_path = str(tmp_path / "plain.glb")
    p.export_bone_names, p.export_ground = "smal", "none"
    assert bpy.ops.kirin.export() == {"FINISHED"}
    names = {n.get("name") for n in _glb_json(tmp_path / "plain.glb")["nodes"]}
    assert "ground" not in names and "LLeg1" in names
    assert not (tmp_path / "plain.bonemap.json").exists()


# ---- follow a curve -------------------------------------------------------------------------------------------------
def _curve(name, points):
    cu = bpy.data.curves.new(name, "CURVE")
    cu.dimensions = "3D"
    sp = cu.splines.new("BEZIER")
    sp.bezier_points.add(len(points) - 1)
    for bp, co in zip(sp.bezier_points, points):
        bp.co = co
        bp.handle_left_type = bp.handle_right_type = "AUTO"
    obj = bpy.data.objects.new(name, cu)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def test_generate_follows_a_curve(rig):
    arm, _ = rig
    curve = _curve("Path", [(0.0, 0.0, 0.0), (1.5, -2.0, 0.0), (3.5, -2.5, 0.0)])
    curve.location = (0.5, 0.5, 0.0)                    # world points: the object's placement counts
    bpy.context.view_layer.update()
    pts = operators.curve_points(curve)
    assert len(pts) >= 2 and np.allclose(pts[0, :2], (0.5, 0.5), atol=1e-6)
    steps = np.linalg.norm(np.diff(pts[:, :2], axis=0), axis=1)
    assert steps.std() < 0.1 * steps.mean()             # evenly spaced
    p = bpy.context.scene.kirin
    p.path_curve = curve
    _select(arm)
    _generate("a horse walks forward", 5.0)
    act = _active(arm)
    assert _frames(act) == 100 and act.name.startswith("horse_walks_forward")
    assert "Follows 'Path'." in p.last_summary and p.last_level == "INFO"
    lo = int(act.frame_range[0])
    for f in range(lo, lo + 100, 9):
        xy, _ = _root(arm, f)
        assert np.linalg.norm(pts[:, :2] - xy, axis=1).min() < 0.15, f
    xy0, _ = _root(arm, lo)
    xy1, _ = _root(arm, lo + 99)
    assert np.linalg.norm(xy0 - pts[0, :2]) < 0.15 and np.linalg.norm(xy1 - pts[-1, :2]) < 0.15
    # facing along the path while moving (the middle, away from the smoothed ends)
    xy_a, head = _root(arm, lo + 50)
    xy_b, _ = _root(arm, lo + 53)
    d = xy_b - xy_a
    assert _angle(head, math.degrees(math.atan2(d[0], -d[1]))) < 20
    # at the prompt's own pace: the take's length follows from the path's and the walk's speed
    p.path_own_pace = True
    _generate("a horse walks forward", 5.0)
    paced = _active(arm)
    assert _frames(paced) != 100 and "prompt's pace" in p.last_summary
    lo = int(paced.frame_range[0])
    xy1, _ = _root(arm, lo + _frames(paced) - 1)
    assert np.linalg.norm(xy1 - pts[-1, :2]) < 0.15
    p.path_own_pace = False
    # In Place cannot apply to a path take: said, as a warning
    p.root_motion = "IN_PLACE"
    _generate("a horse walks forward", 5.0)
    assert p.last_level == "WARNING" and "In Place does not apply" in p.last_summary
    xy1, _ = _root(arm, int(_active(arm).frame_range[0]) + 99)
    assert np.linalg.norm(xy1 - pts[-1, :2]) < 0.15
    # the path and marks at once: one sentence
    p.use_marks = True
    with pytest.raises(RuntimeError, match="path or hits marks, not both"):
        bpy.ops.kirin.generate()


# ---- marks from the timeline ------------------------------------------------------------------------------------------
def test_marks_are_hit_at_their_frames(rig):
    arm, _ = rig
    scene = bpy.context.scene
    scene.render.fps = 24                                # the marker's frame is read at the scene's rate
    scene.frame_start = 1
    scene.cursor.location = (1.2, -1.0, 0.0)
    scene.frame_current = 1 + int(2.5 * 24)
    assert bpy.ops.kirin.mark_add() == {"FINISHED"}
    mark = next(o for o in scene.objects if o.get("kirin_mark"))
    assert mark.name in scene.timeline_markers and scene.timeline_markers[mark.name].frame == 61
    assert mark.empty_display_type in ("SINGLE_ARROW", "PLAIN_AXES") and scene.kirin.use_marks
    mark.rotation_euler[2] = math.radians(90.0)          # turned left: faces +X
    _select(arm)
    _generate("a horse walks forward", 4.0, seed=3)
    act = _active(arm)
    xy, head = _root(arm, 61)
    assert np.linalg.norm(xy - np.array(mark.matrix_world.translation[:2])) < 0.05
    assert _angle(head, 90.0) < 5.0
    assert _angle(_body_heading(arm, 61), 90.0) < 25.0  # the body faces +X too: the sign is Kirin's
    assert act.get("kirin_take") and "Hits 1 mark(s): Mark_1." in scene.kirin.last_summary
    # a marker past the take: one sentence, nothing made
    scene.timeline_markers[mark.name].frame = 1 + 6 * 24
    n = len(bpy.data.actions)
    with pytest.raises(RuntimeError, match=r"outside the 4 s take.*move its marker or change Seconds"):
        _generate("a horse walks forward", 4.0)
    assert len(bpy.data.actions) == n
    # Use Marks without any mark's marker
    scene.timeline_markers.clear()
    with pytest.raises(RuntimeError, match="no mark with its timeline marker"):
        _generate("a horse walks forward", 4.0)


# ---- long sequences ---------------------------------------------------------------------------------------------------
def test_generate_sequence_is_the_sum_of_its_parts(rig):
    arm, _ = rig
    p = bpy.context.scene.kirin
    assert not bpy.ops.kirin.generate_sequence.poll()
    assert "no parts" in operators.POLL_WHY["kirin.generate_sequence"]
    for text, sec in [("a horse trots forward", 3.0), ("the horse stops and looks around", 2.0)]:
        assert bpy.ops.kirin.segment_add() == {"FINISHED"}
        p.segments[-1].prompt, p.segments[-1].seconds = text, sec
    bpy.ops.kirin.segment_add()
    assert len(p.segments) == 3
    with pytest.raises(RuntimeError, match="Part 3 of the sequence has no prompt"):
        bpy.ops.kirin.generate_sequence()
    assert bpy.ops.kirin.segment_remove() == {"FINISHED"} and len(p.segments) == 2
    assert bpy.ops.kirin.generate_sequence() == {"FINISHED"}
    act = _active(arm)
    assert abs(_frames(act) - 5.0 * 20) <= 1
    assert act.name.startswith("horse_trots_forward_seq") and act in takes.takes_of(arm)
    assert p.last_kind == "Sequence" and p.last_level == "INFO"


# ---- join and re-do in the Takes panel --------------------------------------------------------------------------------
def test_join_and_redo_make_new_active_takes(rig):
    arm, _ = rig
    p = bpy.context.scene.kirin
    scene = bpy.context.scene
    assert not bpy.ops.kirin.take_join.poll() and not bpy.ops.kirin.take_redo.poll()
    assert operators.POLL_WHY["kirin.take_redo"] == operators.NEED_TAKE
    _generate("a horse walks forward", 3.0, seed=1)
    walk = _active(arm)
    assert not bpy.ops.kirin.take_join.poll()
    assert "only one take" in operators.POLL_WHY["kirin.take_join"]
    assert bpy.ops.kirin.take_redo.poll()
    _generate("a horse stands still", 2.0, seed=2)
    stand = _active(arm)
    takes.use_take(arm, walk)
    p.join_take = stand.name
    p.join_seconds = 2.0
    p.join_prompt = "the horse slows down"
    assert bpy.ops.kirin.take_join() == {"FINISHED"}
    joined = _active(arm)
    assert joined not in (walk, stand) and joined.name == f"{walk.name}_then_{stand.name}"
    assert _frames(joined) == _frames(walk) + 40 + _frames(stand)
    # re-do frames 21–41 of the walk (1–2 s) with a new seed: the same length, the start kept
    takes.use_take(arm, walk)
    scene.use_preview_range = False
    p.redo_start, p.redo_end, p.redo_seed = 21, 41, 7
    assert bpy.ops.kirin.take_redo() == {"FINISHED"}
    redo = _active(arm)
    assert redo != walk and redo.name == f"{walk.name}_redo_s7" and _frames(redo) == _frames(walk)
    before = [_root(arm, f)[0] for f in (1, 5, 10)]     # before the range (less its ease): the walk as it was
    takes.use_take(arm, walk)
    np.testing.assert_allclose(before, [_root(arm, f)[0] for f in (1, 5, 10)], atol=0.02)
    # the preview range wins when it is on; a range outside the take is one sentence
    takes.use_take(arm, walk)
    scene.use_preview_range = True
    scene.frame_preview_start, scene.frame_preview_end = 30, 200
    with pytest.raises(RuntimeError, match="not all inside the take"):
        bpy.ops.kirin.take_redo()
    scene.frame_preview_start, scene.frame_preview_end = 11, 31
    assert bpy.ops.kirin.take_redo() == {"FINISHED"}
    assert _active(arm).name == f"{walk.name}_redo_s7_2"
    # a take without its stored clip cannot be re-done or joined; the buttons say so
    takes.use_take(arm, walk)
    walk.pop("kirin_clip_rotations")
    assert not bpy.ops.kirin.take_redo.poll() and not bpy.ops.kirin.take_join.poll()
    assert "no source clip" in operators.POLL_WHY["kirin.take_redo"]


def test_new_buttons_say_why_without_a_rig(addon):
    for name in ("generate_sequence", "take_join", "take_redo"):
        op = getattr(bpy.ops.kirin, name)
        assert not op.poll(), name
        assert operators.POLL_WHY[f"kirin.{name}"] == operators.NEED_RIG
        with pytest.raises(RuntimeError, match="poll"):
            op()
    assert bpy.ops.kirin.mark_add.poll() and bpy.ops.kirin.segment_add.poll()
    assert not bpy.ops.kirin.segment_remove.poll()
    assert "no parts" in operators.POLL_WHY["kirin.segment_remove"]


def test_panels_draw_the_new_controls(rig):
    from test_panels import _draw_all
    arm, _ = rig
    scene = bpy.context.scene
    p = scene.kirin
    log = _draw_all(bpy.context)
    for prop in ("path_curve", "use_marks", "export_bone_names", "export_ground"):
        assert ("prop", "KirinSceneProperties", prop) in log, prop
    assert ("operator", "kirin.generate_sequence") in log and ("operator", "kirin.mark_add") in log
    assert any("SMAL names" in e[1] for e in log if e[0] == "label")
    p.export_bone_names, p.export_ground = "unreal", "in_place"
    p.path_curve = _curve("Route", [(0.0, 0.0, 0.0), (2.0, -1.0, 0.0)])
    bpy.ops.kirin.segment_add()
    _generate("a horse walks forward", 2.0)
    _generate("a horse trots", 2.0)
    scene.frame_current = 11
    bpy.ops.kirin.mark_add()
    log = _draw_all(bpy.context)
    texts = [e[1] for e in log if e[0] == "label"]
    assert any(t.startswith("Follows Route") for t in texts)
    assert any(t.startswith("Mark_1: frame 11") for t in texts)
    assert "bonemap.json" in " ".join(texts) and any("travel removed" in t for t in texts)
    assert ("operator", "kirin.take_join") in log and ("operator", "kirin.take_redo") in log
    assert ("prop", "KirinSceneProperties", "join_take") in log and ("prop", "KirinSegment", "prompt") in log
    assert "Clear the Path or turn off Use Marks" in " ".join(texts)


def test_generate_worker_directs_a_path_off_the_main_thread(rig):
    """The window session's Generate runs ``_clips`` in a worker thread: with a path it needs nothing from bpy there
    (the curve and the rig's skeleton are read in ``_settings``), and its progress only goes up."""
    import threading
    import types
    arm, _ = rig
    p = bpy.context.scene.kirin
    p.path_curve = _curve("Path", [(0.0, 0.0, 0.0), (2.0, -1.0, 0.0)])
    p.variations = 3
    assert p.candidates == 4                             # the panel's default: each take the best of 4 draws
    p.candidates = 2
    fake = types.SimpleNamespace(prompt="a horse walks forward", seconds=3.0, model="")
    _, s = operators.KIRIN_OT_generate._settings(fake, bpy.context)
    assert s["variations"] == 1 and "path" in s["spec"] and s["frame_start"] == bpy.context.scene.frame_start
    assert s["request"].candidates == 2                  # the panel's Candidates reaches the request
    assert any("One take is made with path" in n for n in s["notes"])
    prog = operators._Progress()
    out = {}
    t = threading.Thread(target=lambda: out.update(clips=operators.KIRIN_OT_generate._clips(s, lambda m: None, prog)))
    t.start()
    t.join(120)
    assert len(out["clips"]) == 1 and out["clips"][0].num_frames == 60
    fr = [f for _, f, _ in prog.trace]
    assert fr == sorted(fr) and fr[-1] >= operators.KIRIN_OT_generate.CORE - 1e-9


def test_export_hint_names_the_bone_map(rig, tmp_path):
    from test_panels import _draw_all
    p = bpy.context.scene.kirin
    p.export_path = str(tmp_path / "stag.glb")
    p.export_bone_names = "blender"
    texts = " ".join(e[1] for e in _draw_all(bpy.context) if e[0] == "label")
    assert "Writes stag.bonemap.json beside it" in texts
