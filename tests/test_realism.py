"""The realism evaluation (kirin_core.eval.realism): each measure on clips whose truth is known by construction."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from kirin_core.body.model import load_default_model
from kirin_core.body.rotations import axis_angle_to_quat
from kirin_core.body.skeleton import JOINT_INDEX, JOINT_NAMES
from kirin_core.data.synth import Segment, synthesize
from kirin_core.eval import reference as ref
from kirin_core.eval.realism import analyse, judge, mirror_phases, nearest_pattern, pattern_error
from kirin_core.motion.bvh import write_bvh
from kirin_core.motion.clip import MotionClip

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def model():
    return load_default_model()


def _rx(deg: np.ndarray) -> np.ndarray:
    """(T, 4) quaternions about +X (SMAL frame: nose-down positive for the spine)."""
    ang = np.radians(np.asarray(deg, dtype=np.float64))
    return axis_angle_to_quat(np.stack([ang, np.zeros_like(ang), np.zeros_like(ang)], axis=-1))


@pytest.mark.parametrize("species,gait,family", [("dog", "walk", "walk"), ("dog", "trot", "trot"),
                                                  ("horse", "transverse_gallop", "gallop"),
                                                  ("dog", "rotary_gallop", "gallop"), ("dog", "pace", "pace")])
def test_gait_timing_matches_what_the_synthesiser_planted(model, species, gait, family):
    res = synthesize([Segment(gait, 5.0, speed=0.5)], model.rest_joints(species), category=species, seed=3)
    m = analyse(res.clip)
    assert len(m.strides) >= 3
    assert m.gait == gait, (m.gait, [s.pattern for s in m.strides])
    # duty factor against the synthesiser's own stance plan (its ground truth at 20 fps)
    assert abs(m.duty() - res.planted.mean()) < 0.06, (m.duty(), res.planted.mean())
    # the stride period against the left hind's planted touch-downs
    td = np.flatnonzero(res.planted[2, 1:] & ~res.planted[2, :-1]) + 1
    assert abs(m.stride_median("period") - np.median(np.diff(td)) / res.clip.fps) < 0.03
    j = judge(m, family, species)
    assert j["footfall error"][2], j["footfall error"]


def test_lead_is_free_and_patterns_are_told_apart():
    walk = np.array(ref.FOOTFALL["walk"])
    assert pattern_error(walk, "walk") == 0.0
    left_canter = mirror_phases(np.array(ref.FOOTFALL["canter"]))
    assert pattern_error(left_canter, "canter") < 1e-12
    assert nearest_pattern(np.array(ref.FOOTFALL["trot"]) + 0.03, 0.4)[0] == "trot"
    assert nearest_pattern(np.array(ref.FOOTFALL["pace"]), 0.4)[0] == "pace"
    assert nearest_pattern(np.array(ref.FOOTFALL["rotary_gallop"]), 0.25)[0] == "rotary_gallop"
    assert nearest_pattern(np.array(ref.FOOTFALL["transverse_gallop"]), 0.25)[0] == "transverse_gallop"
    assert pattern_error(np.array([0.5, np.nan, 0.0, 0.5]), "trot") != pattern_error(walk, "trot")   # NaN: unknown


def test_spine_tail_and_head_ranges_are_the_angles_put_in(model):
    rest = model.rest_joints("dog")
    t = np.arange(60) / 20.0
    clip = MotionClip.rest(rest, 60)
    q = clip.rotations.copy()
    bend = 10.0 * np.sin(2 * np.pi * t)                       # ±10° at each of two mid-back joints → 40° range
    for name in ("spine0", "spine1"):
        q[:, JOINT_INDEX[name]] = _rx(bend)
    q[:, JOINT_INDEX["Tail1"]] = _rx(-15.0 * np.sin(2 * np.pi * 1.5 * t))   # ±15° at the tail base → 30°
    clip = clip.copy(rotations=q)
    m = analyse(clip)
    assert abs(m.spine_flexion - 40.0) < 2.0, m.spine_flexion
    assert abs(m.tail_pitch - 30.0) < 2.0, m.tail_pitch
    assert m.tail_yaw < 0.5 and m.spine_lateral < 0.5
    still = analyse(MotionClip.rest(rest, 60))
    assert still.spine_flexion < 1e-6 and still.tail_pitch < 1e-6 and still.head_vertical < 1e-9
    assert still.strides == [] and still.hip_low == pytest.approx(1.0)


def test_turn_heading_radius_and_lateral_acceleration(model):
    rest = model.rest_joints("dog")
    n, fps, omega, v = 101, 20.0, np.radians(36.0), 2.0          # 36°/s for 5 s at 2 m/s: 180°, radius 3.18 m
    t = np.arange(n) / fps
    psi = omega * t
    q = np.zeros((n, 35, 4))
    q[..., 0] = 1.0
    q[:, 0] = np.stack([np.cos(psi / 2), 0 * psi, 0 * psi, np.sin(psi / 2)], axis=-1)
    r = v / omega
    xy = r * np.stack([1 - np.cos(psi), -np.sin(psi)], axis=-1)   # ∫ v·(sin ψ, −cos ψ) dt: facing −Y, turning left
    trans = np.concatenate([xy, np.zeros((n, 1))], axis=1)
    m = analyse(MotionClip(fps=fps, rotations=q, root_translation=trans, rest_joints=rest))
    assert m.heading_change == pytest.approx(180.0, abs=1.0)
    assert m.turn_radius * m.body_length == pytest.approx(r, rel=0.05)
    assert m.lateral_acceleration == pytest.approx(v * omega / 9.81, rel=0.05)
    assert m.forward_speed == pytest.approx(v, rel=0.05)      # it moves the way it faces


def test_sit_height_and_transition_time(model):
    rest = model.rest_joints("dog")
    res = synthesize([Segment("idle", 1.0), Segment("sit", 2.5)], rest, category="dog", seed=0)
    m = analyse(res.clip)
    hips = res.clip.joint_positions()[:, [JOINT_INDEX["LLegBack1"], JOINT_INDEX["RLegBack1"]], 2].mean(axis=1)
    assert m.hip_low == pytest.approx(np.percentile(hips, 5) / rest[JOINT_INDEX["LLegBack1"], 2], abs=0.02)
    assert 0.2 < m.transition < 2.5
    # a drop in one frame is a transition of one frame
    clip = MotionClip.rest(rest, 40)
    tr = clip.root_translation.copy()
    tr[20:, 2] = -0.6 * rest[0, 2]
    m2 = analyse(clip.copy(root_translation=tr))
    assert m2.transition <= 0.06 and m2.hip_low < 0.45
    assert m2.under_floor > 0                                   # the paws went through the floor


def test_bvh_of_another_skeleton_through_a_bone_map(model, tmp_path):
    res = synthesize([Segment("trot", 4.0)], model.rest_joints("dog"), category="dog", seed=5)
    path = tmp_path / "trot.bvh"
    write_bvh(res.clip, path)
    text = path.read_text()
    for name in sorted(JOINT_NAMES, key=len, reverse=True):
        text = text.replace(f"JOINT {name}\n", f"JOINT their_{name}\n").replace(f"ROOT {name}\n",
                                                                             f"ROOT their_{name}\n")
    (tmp_path / "theirs.bvh").write_text(text)
    (tmp_path / "map.json").write_text(json.dumps({n: f"their_{n}" for n in JOINT_NAMES}))
    r = subprocess.run([sys.executable, "-m", "kirin_core", "eval", "realism", "--clips", str(tmp_path / "theirs.bvh"),
                        "--bone-map", str(tmp_path / "map.json"), "--gait", "trot", "--species", "dog", "--json"],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    row = json.loads(r.stdout)[0]
    direct = analyse(res.clip)
    assert row["gait shown"] == "trot" and row["footfall error ok"]
    assert row["duty factor"] == pytest.approx(direct.duty(), abs=0.03)
    # without a bone map the automatic one (kirin_core.motion.bone_map) finds the same joints in the renamed file
    r = subprocess.run([sys.executable, "-m", "kirin_core", "eval", "realism", "--clips", str(tmp_path / "theirs.bvh"),
                        "--gait", "trot", "--species", "dog", "--json"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    auto = json.loads(r.stdout)[0]
    assert auto["gait shown"] == "trot" and auto["duty factor"] == pytest.approx(row["duty factor"], abs=1e-6)
    r = subprocess.run([sys.executable, "-m", "kirin_core", "eval", "realism", "--clips", str(tmp_path / "none.npz")],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and "does not exist" in r.stderr and r.stderr.count("\n") == 1


def test_every_band_names_a_published_source_or_says_it_is_the_issues_target():
    bands = [b for b in vars(ref).values() if isinstance(b, ref.Band)]
    for d in (ref.DUTY_FACTOR, ref.FROUDE, ref.SPINE_FLEXION):
        bands += list(d.values())
    assert len(bands) > 20
    for b in bands:
        assert b.source in ref.SOURCES, b
        assert b.note
    assert all(set(ref.GAIT_PATTERNS[g]) <= set(ref.FOOTFALL) for g in ref.GAIT_PATTERNS)
    assert float(ref.relative_stride(1.0)) == pytest.approx(2.3)
    assert float(ref.dimensionless_frequency(1.0)) == pytest.approx(1 / 2.3)


def test_realism_table_and_pictures_on_the_synthesiser(tmp_path):
    from PIL import Image
    from kirin_core.eval.realism_eval import Case, evaluate, to_markdown
    cases = [Case("dog", "trot", "A dog trots forward."), Case("dog", "gallop", "A dog gallops forward."),
             Case("dog", "sit", "A dog sits down.")]
    res = evaluate(["synth"], cases, seeds=2, seconds=4.0, out=tmp_path, say=lambda m: None)
    rows = {r["what"]: r for r in res["synth"]}
    assert rows["trot"]["footfall error ok"] == 1.0 and rows["trot"]["duty factor"] < 0.55
    assert rows["sit"]["hip low"] < 0.8
    md = to_markdown(res)
    assert "Alexander" in md and "| dog gallop |" in md
    im = Image.open(tmp_path / "gait_diagrams_synth.png")
    assert im.size[1] > 100 and len(set(im.convert("RGB").getdata())) > 3
    assert (tmp_path / "stride_synth_dog_gallop.png").is_file()
    assert json.loads((tmp_path / "realism.json").read_text())["synth"][0]["n"] == 2


def test_a_prompt_naming_a_non_quadruped_is_made_on_the_nearest_quadruped_and_said_once():
    from kirin_core.diffusion.prompt_animals import quadruped_prompt
    said = []
    assert quadruped_prompt("A penguin waddles, then two Men and a penguin run.", said.append) == \
        "A pig waddles, then two Bears and a pig run."
    assert len(said) == 2 and all(s.count(".") == 1 and "not a quadruped" in s for s in said)
    said.clear()
    assert quadruped_prompt("a dog trots, then a horse and a deer canter", said.append) == \
        "a dog trots, then a horse and a deer canter" and not said


def test_stated_speeds_become_gait_words_and_impossible_turns_are_clamped_with_one_sentence():
    from kirin_core.diffusion.prompt_limits import limited_prompt
    said = []
    assert limited_prompt("a horse gallops at 80 km/h", said.append) == "a horse gallops at full speed"
    assert len(said) == 1 and "fastest gallop for a horse" in said[0] and said[0].count(". ") == 0
    said.clear()
    assert limited_prompt("a cow ambles at 1.5 m/s", said.append) == "a cow ambles at a walk" and not said
    assert limited_prompt("a dog spins 5 times in a circle", said.append) == "a dog spins two times in a circle"
    assert limited_prompt("a horse turns 1440 degrees", said.append) == "a horse turns in two full circles"
    assert len(said) == 2
    said.clear()
    assert limited_prompt("a horse walks 3 steps, then turns 90 degrees", said.append) == \
        "a horse walks 3 steps, then turns 90 degrees" and not said
