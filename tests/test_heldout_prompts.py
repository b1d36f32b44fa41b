"""The held-out prompt set and its judges (kirin_core.eval.heldout): the set is apart from the captions, and each
judge passes the motion it names and fails the motion it does not."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from kirin_core.body.model import load_default_model
from kirin_core.body.rotations import axis_angle_to_quat
from kirin_core.body.skeleton import JOINT_INDEX
from kirin_core.data.captions import make_captions
from kirin_core.data.synth import Segment, synthesize
from kirin_core.data.synth.program import sample_program
from kirin_core.errors import KirinError
from kirin_core.eval.heldout import DEFAULT_SET, KINDS, judge_clip, load_set, score
from kirin_core.motion.clip import MotionClip

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def dog():
    return load_default_model().rest_joints("dog")


def _item(kind, **expect):
    return {"id": "x", "kind": kind, "prompt": "x", "expect": expect}


FRESH_SET = ROOT / "data" / "eval" / "heldout_fresh.jsonl"


@pytest.mark.parametrize("path, least", [(DEFAULT_SET, 150), (FRESH_SET, 100)], ids=["first", "fresh"])
def test_the_set_is_large_covers_every_kind_and_stays_apart_from_the_captions(dog, path, least):
    items = load_set(path)
    assert len(items) >= least
    assert {it["kind"] for it in items} == set(KINDS)
    assert len({it["id"] for it in items}) == len(items)
    pairs = {}
    for it in items:
        if it["kind"] == "speed":
            pairs.setdefault(it["expect"]["pair"], set()).add(it["expect"]["rank"])
    assert pairs and all(v == {"slow", "fast"} for v in pairs.values())
    # no caption code reads the set, and captions of random programs never produce one of its prompts
    for f in (ROOT / "kirin_core" / "data").rglob("*.py"):
        assert "heldout" not in f.read_text(encoding="utf-8"), f
    norm = lambda s: re.sub(r"[^a-z ]", "", s.lower()).strip()     # noqa: E731
    prompts = {norm(it["prompt"]) for it in items}
    rng = np.random.default_rng(0)
    seen = 0
    for k in range(12):
        prog = sample_program(rng, "dog", 2.0, 6.0)
        res = synthesize(prog, dog, category="dog", seed=k)
        for c in make_captions(res.clip, res.segments, rng, species="dog"):
            seen += 1
            assert norm(c) not in prompts, c
    assert seen >= 60


def test_bad_set_file_is_one_sentence(tmp_path):
    with pytest.raises(KirinError, match="does not exist"):
        load_set(tmp_path / "none.jsonl")
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"kind": "dance", "prompt": "x", "expect": {}}\n')
    with pytest.raises(KirinError, match="line 1 needs a kind"):
        load_set(bad)


def test_turn_judge_reads_the_heading_the_motion_took(dog):
    clip = synthesize([Segment("walk", 5.0, turn=90.0)], dog, seed=1).clip
    assert judge_clip(_item("turn", heading=90), clip)[0]
    assert not judge_clip(_item("turn", heading=-90), clip)[0]
    assert not judge_clip(_item("turn", heading=0), clip)[0]
    back = synthesize([Segment("trot", 5.0, turn=-180.0)], dog, seed=1).clip
    assert judge_clip(_item("turn", heading_abs=180), back)[0]
    spin = synthesize([Segment("walk", 8.0, turn=720.0)], dog, seed=1).clip
    assert not judge_clip(_item("turn", heading=720), spin)[0]          # two revolutions, not asked as a circle


def test_posture_and_behaviour_judges(dog):
    syn = lambda *segs: synthesize(list(segs), dog, category="dog", seed=2).clip   # noqa: E731
    sit = syn(Segment("idle", 1.0), Segment("sit", 3.0))
    lie = syn(Segment("idle", 1.0), Segment("lie_down", 3.0))
    walk = syn(Segment("walk", 4.0))
    assert judge_clip(_item("sit", behaviour="sit"), sit)[0]
    assert not judge_clip(_item("sit", behaviour="sit"), walk)[0]
    assert judge_clip(_item("lie", behaviour="lie"), lie)[0] and not judge_clip(_item("lie", behaviour="lie"), sit)[0]
    assert judge_clip(_item("still", behaviour="still"), syn(Segment("idle", 4.0)))[0]
    assert not judge_clip(_item("still", behaviour="still"), walk)[0]
    assert judge_clip(_item("backward", behaviour="backward"), syn(Segment("walk", 3.0, backward=True)))[0]
    assert not judge_clip(_item("backward", behaviour="backward"), walk)[0]
    assert judge_clip(_item("jump", behaviour="jump"), syn(Segment("trot", 1.5), Segment("jump_forward", 2.0)))[0]
    assert not judge_clip(_item("jump", behaviour="jump"), walk)[0]
    assert judge_clip(_item("rear", behaviour="rear"), syn(Segment("idle", 0.5), Segment("rear_up", 2.5)))[0]
    assert not judge_clip(_item("rear", behaviour="rear"), sit)[0]
    assert judge_clip(_item("graze", behaviour="head_down"), syn(Segment("graze", 4.0)))[0]
    assert not judge_clip(_item("graze", behaviour="head_down"), walk)[0]
    assert judge_clip(_item("look", behaviour="look"), syn(Segment("look_around", 3.0)))[0]
    assert not judge_clip(_item("look", behaviour="look"), walk)[0]
    assert judge_clip(_item("shake", behaviour="shake"), syn(Segment("shake", 2.0)))[0]
    assert not judge_clip(_item("shake", behaviour="shake"), syn(Segment("idle", 3.0)))[0]
    seq = syn(Segment("walk", 2.5), Segment("sit", 2.5))
    assert judge_clip(_item("sequence", first="moves", then="sit"), seq)[0]
    assert not judge_clip(_item("sequence", first="sit", then="moves"), seq)[0]


def test_wag_judge_on_a_tail_swung_by_a_known_angle(dog):
    t = np.arange(80) / 20.0
    clip = MotionClip.rest(dog, 80)
    q = clip.rotations.copy()
    ang = np.radians(20.0) * np.sin(2 * np.pi * 2.5 * t)                 # ±20° about the vertical at the tail base
    q[:, JOINT_INDEX["Tail1"]] = axis_angle_to_quat(np.stack([0 * ang, 0 * ang, ang], axis=-1))
    assert judge_clip(_item("wag", behaviour="wag"), clip.copy(rotations=q))[0]
    assert not judge_clip(_item("wag", behaviour="wag"), clip)[0]


def test_speed_pairs_are_scored_by_order(dog):
    items = [{"id": "a", "kind": "speed", "prompt": "slow", "expect": {"pair": "p", "rank": "slow"}},
             {"id": "b", "kind": "speed", "prompt": "fast", "expect": {"pair": "p", "rank": "fast"}}]
    slow = synthesize([Segment("walk", 3.0, speed=0.2)], dog, seed=0).clip
    fast = synthesize([Segment("rotary_gallop", 3.0)], dog, seed=0).clip
    assert score(items, {"a": [slow], "b": [fast]})["kinds"]["speed"] == 1.0
    assert score(items, {"a": [fast], "b": [slow]})["kinds"]["speed"] == 0.0
    assert DEFAULT_SET.is_file()
