"""Procedural synthesiser, captions, dataset builder and the MDM-layout reader (tiny configs)."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

from kirin_core.body.model import load_default_model
from kirin_core.data.captions import caption_turns, make_captions, measure, turns_agree
from kirin_core.data.dataset import build, check_dataset, dataset_stats
from kirin_core.data.mdm import load_mdm_dataset
from kirin_core.data.motion_checks import (clip_contacts, footfall_error, pair_phases, penetration, relative_phases,
                                           skating)
from kirin_core.data.synth import GAITS, Segment, sample_program, synthesize
from kirin_core.errors import KirinError
from kirin_core.eval.realism import analyse
from kirin_core.motion.mirror import mirror


@pytest.fixture(scope="module")
def dog():
    m = load_default_model()
    return m.rest_joints(m.preset("dog"))


@pytest.mark.parametrize("gait", list(GAITS))
def test_footfall_patterns(dog, gait):
    res = synthesize([Segment(gait, 6.0, lead="left" if GAITS[gait].lead else "right")], dog, seed=1)
    con, pos = clip_contacts(res.clip)
    ph = relative_phases(con)
    assert ph is not None
    err, lead = footfall_error(gait, ph)
    assert err < 0.05, (gait, ph)
    pp = pair_phases(ph)
    if gait == "trot":
        assert pp["diagonal"] < 0.05 and abs(pp["lateral"] - 0.5) < 0.05
    if gait == "pace":
        assert pp["lateral_max"] < 0.05 and abs(pp["diagonal"] - 0.5) < 0.05
    if gait == "walk":                      # LH → LF → RH → RF, a quarter cycle apart
        order = np.argsort(ph[[2, 0, 3, 1]])
        assert list(order) == [0, 1, 2, 3]
    if GAITS[gait].lead:
        assert lead == "left"
    assert np.median(skating(res.clip, con, pos)) < 0.02
    assert penetration(res.clip, pos) < 0.005


@pytest.mark.parametrize("species,prog", [
    ("racoon", [Segment("trot", 4.0, speed=1.0)]),            # short upper arm: the stance sweep is capped
    ("racoon", [Segment("bound", 4.0, speed=1.0)]),
    ("rhino", [Segment("walk", 6.0, speed=0.2, turn=360)]),   # slow tight circles: quicker steps, mid-body pivot
    ("hippo", [Segment("trot", 5.0, speed=0.0, turn=-360)]),
])
def test_planted_paws_reach_their_anchors(species, prog):
    """A planned stance foot is where the plan put it (IK in reach), so the contacts seen in the motion keep the
    gait's footfalls: the check's phase error stays under 0.05 cycle on the outliers of the 500-clip build, or under
    one frame of the stride where a frame is more than that (a slow rhino's 17-frame stride: the individual's stride
    rate moves its touch-downs by up to a frame against the 20-fps grid)."""
    m = load_default_model()
    rest = m.rest_joints(m.preset(species))
    res = synthesize(prog, rest, seed=1)
    bl = res.clip.body_length()
    assert res.info["ik_residual"][res.planted].max() < 0.005 * bl
    con, pos = clip_contacts(res.clip)
    ph = relative_phases(con, slice(10, res.clip.num_frames - 10))
    td = np.flatnonzero(res.planted[2, 1:] & ~res.planted[2, :-1])
    frame = 1.0 / float(np.median(np.diff(td)))
    assert ph is not None and footfall_error(prog[0].name, ph)[0] < max(0.05, frame)
    assert penetration(res.clip, pos) < 0.005


def test_small_animals_synthesise_over_seeds_and_programs():
    """Regression for ``make_scene(2, category="cat")`` ("no legs standing below…"): the cause was not a program but
    the scene's skeleton — an absolute shape offset that left that cat's shoulders below its paws. With the scene
    shapes (recon.synthetic.shape_offset) every small animal synthesises make_scene's walk → trot program and random
    programs of its gaits and behaviours, seed after seed; a skeleton that does not stand is refused by name."""
    from kirin_core.data.synth import morphology
    from kirin_core.recon.synthetic import SHAPE_NOISE, shape_offset
    m = load_default_model()
    for cat in ("cat", "rabbit", "racoon", "fox"):
        for seed in range(6):
            rng = np.random.default_rng([seed, 11])                 # make_scene's draws (seeds 2, 4: fallen cats)
            beta = shape_offset(m, m.preset(cat), rng.normal(0, 1.0, m.num_shapes))
            rest = m.rest_joints(beta)
            scene = [Segment("walk", 1.5, speed=0.6, turn=float(rng.uniform(-40, 40))),
                     Segment("trot", 1.5, speed=0.4, turn=float(rng.choice([-1, 1]) * rng.uniform(30, 70)))]
            for prog in (scene, sample_program(np.random.default_rng([seed, 3]), cat, 1.0, 4.0)):
                res = synthesize(prog, rest, category=cat, seed=seed, beta=beta)
                assert np.all(np.isfinite(res.clip.rotations)) and np.all(np.isfinite(res.clip.root_translation))
    fallen = m.preset("cat") + SHAPE_NOISE * np.random.default_rng([2, 11]).normal(0, 1.0, m.num_shapes)
    with pytest.raises(KirinError, match=r"does not stand: its (LF|RF|LH|RH) .*top joint not above the paw"):
        morphology(m.rest_joints(fallen))


def test_sampled_turns_fit_the_stance():
    """Random programs never ask a gait for more heading change per stance than the legs take."""
    from kirin_core.data.synth.gaits import MAX_FREQUENCY
    from kirin_core.data.synth.trajectory import MAX_STANCE_TURN
    rng = np.random.default_rng(3)
    for _ in range(300):
        for s in sample_program(rng, "dog"):
            if s.is_gait and s.turn:
                peak = np.radians(abs(s.turn)) / (0.8 * (s.turn_seconds or s.duration))
                assert peak * GAITS[s.name].duty / MAX_FREQUENCY <= MAX_STANCE_TURN + 1e-9
                if abs(s.turn) < 360:                  # a turn short of a circle has its own window in the segment
                    assert s.turn_seconds is not None and 0 <= s.turn_start
                    assert s.turn_start + s.turn_seconds <= s.duration + 1e-9


def test_a_turn_takes_its_own_time_within_the_segment(dog):
    """A 90° turn 1.5 s long starting 2 s into a 6 s walk: straight before and after, the whole 90° in between
    (spread over the segment, a 6 s "turns left" taught a rate, and 5 s of it became 250-450°)."""
    from kirin_core.eval.realism import analyse
    res = synthesize([Segment("walk", 6.0, speed=0.5, turn=90, turn_start=2.0, turn_seconds=1.5)], dog, seed=0)
    clip = res.clip
    fwd = np.diff(clip.root_positions()[:, :2], axis=0)
    heading = np.degrees(np.unwrap(np.arctan2(fwd[:, 0], -fwd[:, 1])))
    t = (np.arange(len(heading)) + 0.5) / clip.fps
    before, after = heading[(t > 0.5) & (t < 1.7)], heading[(t > 3.9) & (t < 5.5)]
    assert np.ptp(before) < 12 and np.ptp(after) < 12
    assert np.median(after) - np.median(before) == pytest.approx(90, abs=12)
    assert analyse(clip).heading_change == pytest.approx(90, abs=12)
    with pytest.raises(KirinError, match="must start at or after 0 s"):
        synthesize([Segment("walk", 2.0, turn=90, turn_seconds=0.0)], dog, seed=0)


def test_jump_lands_under_the_body_and_sit_lies_down_directly(dog):
    """Landing feet are anchored where the body comes to rest (not left behind while it still travels, which
    stretched the legs and dropped the body flat for half a second), and a sitting animal lies down directly."""
    res = synthesize([Segment("jump_over", 1.8), Segment("idle", 1.2)], dog, seed=2)
    root_z = res.clip.root_positions()[:, 2]
    stand = dog[0, 2]
    land = [s for s in res.segments if s["name"] == "jump_over"][0]
    after = slice(int(land["start"] * 20 + 0.62 * 1.8 * 20), None)
    assert root_z[after].min() > 0.7 * stand and abs(root_z[-1] - stand) < 0.05 * stand
    names = [s["name"] for s in synthesize([Segment("sit", 1.5), Segment("lie_down", 2.0)], dog, seed=0).segments]
    assert names == ["sit", "lie_down"]


def test_behaviours_ground_and_determinism(dog):
    prog = [Segment("walk", 1.0), Segment("lie_down", 2.0), Segment("jump_over", 1.6), Segment("rear_up", 1.6),
            Segment("scratch", 2.0)]
    a = synthesize(prog, dog, seed=5)
    b = synthesize(prog, dog, seed=5)
    # identical up to round-off (the first call in a process can differ in the last bit, ~5e-16)
    assert np.allclose(a.clip.rotations, b.clip.rotations, rtol=0, atol=1e-12)
    assert np.allclose(a.clip.root_translation, b.clip.root_translation, rtol=0, atol=1e-12)
    c = synthesize(prog, dog, seed=6)
    assert not np.allclose(c.clip.rotations, b.clip.rotations, atol=1e-6)
    _, pos = clip_contacts(a.clip)
    assert penetration(a.clip, pos) < 0.005
    assert a.clip.fps == 20 and a.clip.source == "procedural" and a.clip.licence == "CC0"


def test_scratch_keeps_the_hind_paw_up_for_the_bout(dog):
    """The scratching hind paw stays off the floor from the raise to the end of the bout (it used to ease back down
    from the raise on, so a 3-s scratch held it up for a third of a second): the held-out judge's ≥ 0.6 s."""
    for seconds in (2.0, 3.0):
        res = synthesize([Segment("scratch", seconds)], dog, seed=1)
        m = analyse(res.clip)
        assert m.hind_lift >= 0.4 * seconds and m.hip_low <= 0.6


@pytest.mark.parametrize("prog", [[("fly", 1.0)], [("walk", 0.0)], [("sit", -1.0)], [("trot", float("nan"))], []])
def test_bad_programs(dog, prog):
    with pytest.raises(KirinError) as e:
        synthesize(prog, dog)
    assert "\n" not in str(e.value)


def test_left_turn_goes_to_plus_x_and_captions_say_left(dog):
    res = synthesize([Segment("walk", 4.0, turn=90)], dog, seed=0)
    root = res.clip.root_positions()
    assert root[-1, 0] - root[0, 0] > 0.3        # facing −Y, a left turn heads toward +X (the animal's left)
    caps = make_captions(res.clip, res.segments, np.random.default_rng(0), "dog")
    assert len(caps) == 6
    said = set().union(*(caption_turns(c) for c in caps))
    assert said == {"left"}
    m = mirror(res.clip.copy(captions=caps))
    assert set().union(*(caption_turns(c) for c in m.captions)) == {"right"}
    assert m.root_positions()[-1, 0] - m.root_positions()[0, 0] < -0.3


def test_caption_turn_agreement_over_many_clips(dog):
    rng = np.random.default_rng(0)
    turning = agree = mirrored = 0
    for i in range(200):
        prog = sample_program(rng, "dog", max_seconds=5.0)
        res = synthesize(prog, dog, seed=i)
        caps = make_captions(res.clip, res.segments, rng, "dog")
        ok = turns_agree(caps, measure(res.clip, res.segments))
        if ok is None:
            continue
        turning += 1
        agree += ok
        mc = mirror(res.clip.copy(captions=caps))
        mirrored += bool(turns_agree(mc.captions, measure(mc, res.segments)))
    assert turning > 40
    assert agree == turning and mirrored == turning


def test_dataset_build_resume_refuse_stats_check(tmp_path):
    out = tmp_path / "ds"
    s = build(out, 30, seed=1, workers=1, progress=False)
    assert s["clips"] == 30 and s["test"] >= 1
    lines = [json.loads(x) for x in (out / "index.jsonl").read_text().splitlines()]
    assert all(len(e["captions"]) == 6 for e in lines)
    test_cats = {e["category"] for e in lines if e["split"] == "test"}
    assert test_cats and all(e["split"] == "train" or e["category"] in test_cats for e in lines)
    # resume after losing some clips: only those are made again, identical
    victim = out / lines[3]["file"]
    before = victim.read_bytes()
    victim.unlink()
    s2 = build(out, 30, seed=1, progress=False)
    assert s2["new"] == 1 and victim.read_bytes() == before
    with pytest.raises(KirinError, match="different dataset"):
        build(out, 30, seed=2, progress=False)
    st = dataset_stats(out)
    assert st["clips"] == 30 and sum(st["category"].values()) == 30
    rep = check_dataset(out)
    assert rep["skating_median_pct_bl_per_s"] < 2.0 and rep["penetration_max_pct_bl"] <= 0.5
    assert rep["caption_turn_agreement"]["rate"] == 1.0
    assert all(v["max_error"] < 0.05 for v in rep["footfall"].values()), rep["footfall"]


def test_extra_source_hook(tmp_path, dog):
    from kirin_core.motion.clip import MotionClip

    def source(seed):
        clip = MotionClip.rest(dog, 10, category="cow", source="quaternius", licence="CC0", captions=["a cow stands"] * 6)
        yield clip, {"images": ["images/cow.png"]}

    s = build(tmp_path / "ds", 3, seed=0, progress=False, extra_sources={"toy": source})
    assert s["clips"] == 4
    e = [json.loads(x) for x in (tmp_path / "ds" / "index.jsonl").read_text().splitlines()][-1]
    assert e["id"] == "toy-000000" and e["images"] == ["images/cow.png"]


def test_mdm_layout_reader(tmp_path):
    root = tmp_path / "mdm"
    (root / "new_joint_vecs").mkdir(parents=True)
    (root / "texts").mkdir()
    for k in ("000001", "000002"):
        np.save(root / "new_joint_vecs" / f"{k}.npy", np.zeros((12, 425), dtype=np.float32))
        (root / "texts" / f"{k}.txt").write_text("a dog walks forward#a/DET dog/NOUN walk/VERB#0.0#0.0\n"
                                                 "the dog turns left#the/DET dog/NOUN turn/VERB#0.5#1.5\n")
    (root / "train.txt").write_text("000001\n")
    (root / "test.txt").write_text("000002\n")
    np.save(root / "Mean.npy", np.zeros(425))
    np.save(root / "Std.npy", np.ones(425))
    ds = load_mdm_dataset(root)
    assert ds.ids("train") == ["000001"] and ds.ids("test") == ["000002"]
    assert ds.motion("000002").shape == (12, 425)
    caps = ds.texts["000001"]
    assert caps[0].caption == "a dog walks forward" and caps[0].start is None
    assert caps[1].start == 0.5 and caps[1].end == 1.5 and caps[1].tokens[1] == "dog/NOUN"
    assert dataset_stats(root)["layout"] == "mdm"
    with pytest.raises(KirinError):
        load_mdm_dataset(tmp_path)


def test_mirrored_training_copies_balance_left_and_right(tmp_path):
    from kirin_core.motion.mirror import mirror_caption
    out = tmp_path / "dsm"
    s = build(out, 30, seed=3, workers=1, progress=False)
    lines = [json.loads(x) for x in (out / "index.jsonl").read_text().splitlines()]
    by_id = {e["id"]: e for e in lines}
    orig = [e for e in lines if "mirror_of" not in e]
    mirrored = [e for e in lines if "mirror_of" in e]
    assert s["clips"] == 30 and s["mirrored"] == len(mirrored) == sum(e["split"] == "train" for e in orig)
    assert all(e["split"] == "train" and by_id[e["mirror_of"]]["split"] == "train" for e in mirrored)
    for e in mirrored:
        o = by_id[e["mirror_of"]]
        assert e["captions"] == [mirror_caption(c) for c in o["captions"]]
        for a, b in zip(o["segments"], e["segments"]):
            if a["kind"] == "gait" and a["path"] != "straight":
                assert b["path"] == a["path"].replace("left", "L").replace("right", "left").replace("L", "right")
    # over the training split, every turn to one side has its mirror turn to the other
    sides = [sg["path"].split("_")[-1] for e in lines if e["split"] == "train" for sg in e["segments"]
             if sg["kind"] == "gait" and sg["path"] != "straight"]
    assert sides.count("left") == sides.count("right")
    rep = check_dataset(out)
    assert rep["caption_turn_agreement"]["rate"] == 1.0
    assert all(v["max_error"] < 0.05 for v in rep["footfall"].values())
    plain = build(tmp_path / "plain", 30, seed=3, workers=1, progress=False, mirror=False)
    assert plain["mirrored"] == 0 and plain["entries"] == 30
    with pytest.raises(KirinError, match="different dataset"):
        build(out, 30, seed=3, progress=False, mirror=False)


def test_caption_grammar():
    m = load_default_model()
    rest = m.rest_joints(m.preset("dog"))
    res = synthesize([Segment("bound", 3.0, turn=90), Segment("sit", 1.5), Segment("walk", 2.0)], rest, seed=0)
    import re
    for k in range(20):
        caps = make_captions(res.clip, res.segments, np.random.default_rng(k), species="dog")
        assert not re.search(r", next \w+ing\b", caps[1]), caps[1]          # "…, next sitting down" was a slip
        assert not re.search(r"\w+ing off with both hind legs together and", caps[4]), caps[4]
        assert " and sitting down and " not in caps[5]


def test_captions_say_runs_and_jogs_sometimes():
    """People type "runs": over seeds some captions of a gallop say "runs" and of a trot "jogs", the detailed
    caption keeps the gait's own word, and a walk is never called a run."""
    m = load_default_model()
    rest = m.rest_joints(m.preset("dog"))
    for gait, plain in (("transverse_gallop", "runs"), ("trot", "jogs")):
        res = synthesize([Segment(gait, 3.0)], rest, seed=0)
        caps = [make_captions(res.clip, res.segments, np.random.default_rng(k), species="dog") for k in range(40)]
        said = [c for cs in caps for c in cs[:4] if plain in c or plain[:-1] + "ning" in c or plain[:-1] + "ging" in c]
        assert 0.1 < len(said) / (4 * len(caps)) < 0.45
        assert all(plain not in cs[4] for cs in caps)
    res = synthesize([Segment("walk", 3.0)], rest, seed=0)
    assert not any(" run" in c for k in range(20)
                   for c in make_captions(res.clip, res.segments, np.random.default_rng(k), species="dog"))


def test_captions_phrase_run_ups_and_leaps_sometimes():
    """A straight gallop then a jump is sometimes said as one run-up ("gets a running start and leaps …") and a jump
    sometimes "leaps"/"springs"; a walk before the jump is no run-up, and "takes" (the jump probe's word) is never
    taught."""
    m = load_default_model()
    rest = m.rest_joints(m.preset("dog"))
    runup = ("running start", "runs up and", "running up and", "picks up speed and", "picking up speed and")
    res = synthesize([Segment("rotary_gallop", 2.0, speed=0.8), Segment("jump_over", 2.0)], rest, seed=0)
    caps = [make_captions(res.clip, res.segments, np.random.default_rng(k), species="dog") for k in range(40)]
    said = [c for cs in caps for c in cs if any(r in c for r in runup)]
    assert 0.05 < len(said) / (6 * len(caps)) < 0.3
    assert any("leap" in c for cs in caps for c in cs[:2])
    assert not any("takes" in c for cs in caps for c in cs)
    res = synthesize([Segment("walk", 2.0), Segment("jump_forward", 2.0)], rest, seed=0)
    assert not any(r in c for k in range(20) for c in make_captions(res.clip, res.segments,
                                                                    np.random.default_rng(k), species="dog")
                   for r in runup)


def test_runup_jump_program_runs_then_jumps(dog):
    """The supplement's composition: locomotion first, then a jump that really leaves the ground; refused for the
    animals the synthesiser never makes jump."""
    from kirin_core.data.synth import runup_jump_program
    from kirin_core.data.synth.program import RUNUP_JUMPS
    from kirin_core.eval.motion_eval import probe_value
    rng = np.random.default_rng(0)
    for _ in range(6):
        prog = runup_jump_program(rng, "dog")
        assert prog[0].is_gait and prog[1].name in RUNUP_JUMPS and 1.2 <= prog[0].duration <= 3.0
        res = synthesize(prog, dog, seed=1)
        assert probe_value("jump", res.clip)[1]            # a flight: pelvis up > 0.1 body length, all paws off
    with pytest.raises(KirinError, match="does not jump"):
        runup_jump_program(rng, "hippo")


def test_supplement_adds_runup_jumps_as_training_clips(tmp_path):
    """``kirin data supplement``: the base's clips kept (its test split unchanged), N run-up-then-jump training clips
    added with six captions that say so, training statistics over both; a used folder or the base itself refused."""
    from kirin_core.data.supplement import supplement
    from kirin_core.motion.features import load_stats
    base = tmp_path / "base"
    build(base, 12, seed=0, progress=False, mirror=False)
    s = supplement(base, tmp_path / "sup", 5, progress=False)
    old = [json.loads(x) for x in (base / "index.jsonl").read_text().splitlines()]
    new = [json.loads(x) for x in (tmp_path / "sup" / "index.jsonl").read_text().splitlines()]
    assert s["new"] == 5 and len(new) == len(old) + 5
    assert [e["id"] for e in new if e["split"] == "test"] == [e["id"] for e in old if e["split"] == "test"]
    added = [e for e in new if e["id"].startswith("runup_jumps-")]
    assert all(e["split"] == "train" and len(e["captions"]) == 6 for e in added)
    assert all(any(n.startswith("jump") for n in e["behaviours"]) and e["gaits"] for e in added)
    jump_words = re.compile(r"\b(jump|leap|spring|hop|bounc|vault|hurdl|clear|launch|bounds forward)")
    assert all(jump_words.search(e["captions"][0]) for e in added)      # "jumps", or "leaps", "clears a fence"…
    st_old, st_new = load_stats(base / "stats.npz"), load_stats(tmp_path / "sup" / "stats.npz")
    assert st_new.count > st_old.count and not np.allclose(st_new.mean, st_old.mean)
    # recaptioned: training clips get today's captions, their motion and the test split untouched
    supplement(base, tmp_path / "recap", 0, recaption=True, progress=False)
    rec = {json.loads(x)["id"]: json.loads(x) for x in (tmp_path / "recap" / "index.jsonl").read_text().splitlines()}
    from kirin_core.motion.clip import load_clip
    for e in old:
        r = rec[e["id"]]
        assert len(r["captions"]) == 6 and (r["captions"] == e["captions"]) == (e["split"] == "test")
        a, b = load_clip(base / e["file"]), load_clip(tmp_path / "recap" / r["file"])
        np.testing.assert_array_equal(a.rotations, b.rotations)
        assert list(b.captions) == r["captions"]
    np.testing.assert_allclose(load_stats(tmp_path / "recap" / "stats.npz").mean, st_old.mean, atol=1e-12)
    with pytest.raises(KirinError, match="at least one clip"):
        supplement(base, tmp_path / "none", 0, progress=False)
    with pytest.raises(KirinError, match="not an empty folder"):
        supplement(base, tmp_path / "sup", 2, progress=False)
    with pytest.raises(KirinError, match="its own folder"):
        supplement(base, base, 2, progress=False)
    with pytest.raises(KirinError, match="not a Kirin dataset"):
        supplement(tmp_path / "nothing", tmp_path / "x", 2, progress=False)
    # aimed at some categories: every new clip is one of them, dealt out evenly
    supplement(base, tmp_path / "horses", 4, progress=False, categories=["horse", "zebra"])
    aimed = [json.loads(x) for x in (tmp_path / "horses" / "index.jsonl").read_text().splitlines()]
    assert sorted(e["category"] for e in aimed if e["id"].startswith("runup_jumps-")) == ["horse"] * 2 + ["zebra"] * 2
    with pytest.raises(KirinError, match="not a category that jumps"):
        supplement(base, tmp_path / "hippos", 2, progress=False, categories=["hippo"])


@pytest.mark.parametrize("species", ["dog", "wolf", "horse", "cow"])
def test_a_wag_swings_the_tail_from_side_to_side_whether_it_is_level_or_hanging(species):
    """The wag turns each tail joint about the axis square to the tail and to the body's left: a hanging tail (horse,
    cow) swishes sideways instead of twisting about the vertical (it swept 21–23° on a moose before), a level one wags
    about the vertical; both sweep well past the held-out judge's 30°, and a standing clip without a wag does not."""
    from kirin_core.data.synth.body import tail_droop
    from kirin_core.eval.realism import analyse
    rest = load_default_model().rest_joints(species)
    droop = np.degrees(tail_droop(rest))
    assert (droop > 40) == (species in ("horse", "cow"))
    wag = analyse(synthesize([("tail_wag", 3.0)], rest, seed=1).clip)
    idle = analyse(synthesize([("idle", 3.0)], rest, seed=1).clip)
    assert wag.tail_yaw >= 40.0 and idle.tail_yaw < 10.0


def test_heel_lift_eases_out_after_lift_off_instead_of_snapping():
    """The pushed-off heel (the distal bone turning with the leg line in stance) keeps its lift-off value at the first
    swing frame's edge and eases to none over the first 40 % of the swing; and in a synthesised horse trot the hock
    no longer jumps at lift-off (99th percentile of its per-frame rotation, before the easing: 68°)."""
    from kirin_core.data.synth.engine import HEEL_RELEASE, heel_follow
    planted = np.array([True] * 6 + [False] * 10 + [True] * 4)
    follow = np.linspace(0.2, 0.8, 20)
    f = heel_follow(planted, follow)
    assert np.array_equal(f[planted], follow[planted])
    swing = f[6:16]
    assert 0.0 < swing[0] < follow[5] and np.all(np.diff(swing) <= 1e-12)       # eases down from the lift-off value
    assert np.all(swing[int(np.ceil(HEEL_RELEASE * 11)):] == 0.0)
    from kirin_core.body.model import load_default_model
    from kirin_core.body.skeleton import JOINT_INDEX
    model = load_default_model()
    rest = model.rest_joints(model.preset("horse"))
    R = synthesize([Segment("trot", 4.0)], rest, category="horse", seed=1).clip.rotation_matrices()
    worst = 0.0
    for name in ("LLegBack2", "RLegBack2"):
        Rj = R[:, JOINT_INDEX[name]]
        rel = np.einsum("tba,tbc->tac", Rj[:-1], Rj[1:])
        ang = np.degrees(np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)))
        worst = max(worst, float(np.percentile(ang, 99)))
    assert worst < 55.0, worst


def test_a_walk_lowers_the_body_only_where_a_leg_needs_it():
    """The root is lowered where a planted leg cannot reach its paw, following that need (a ±1-frame maximum, 0.1 s
    smoothing) rather than a wide maximum that kept every gait at 83–86 % of standing height; the paws still reach
    (the leg solve's residual in stance stays nil)."""
    from kirin_core.body.legs import LEG_CHAIN_INDEX, leg_height
    from kirin_core.body.model import load_default_model
    model = load_default_model()
    rest = model.rest_joints(model.preset("dog"))
    heights, residual = [], 0.0
    for seed in range(3):
        r = synthesize([Segment("walk", 4.0)], rest, category="dog", seed=seed)
        pos = r.clip.joint_positions()
        heights.append(np.median(pos[:, LEG_CHAIN_INDEX[:, 0], 2].mean(1) / rest[LEG_CHAIN_INDEX[:, 0], 2].mean()))
        residual = max(residual, float(np.max(r.info["ik_residual"][r.planted])) / leg_height(rest))
    assert np.mean(heights) > 0.9, heights                  # (0.873 with the wide maximum)
    assert residual < 1e-3, residual
