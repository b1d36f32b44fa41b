"""Footfall phasing (kirin_core.motion.footfall) and the gait a prompt names (kirin_core.motion.gait_prior), on
synthesised clips whose footfalls are known, and on the shipped gait prior with the shipped text encoder."""
from __future__ import annotations

import numpy as np
import pytest

from kirin_core.body.legs import LEG_CHAIN_INDEX
from kirin_core.body.model import load_default_model
from kirin_core.data.synth import Segment, synthesize
from kirin_core.data.synth.gaits import GAITS
from kirin_core.eval.realism import analyse, gait_family
from kirin_core.motion.features import SLICES, encode
from kirin_core.motion.footfall import _interp_rows, gait_spans, lock_times, pattern_distance, planted_paws, rephase
from kirin_core.motion.gait_prior import (GAIT_CLASSES, GaitPrior, clip_gait_class, data_patterns, phase_draw,
                                         phase_draws)
from kirin_core.motion.generated import FPS, generated_clip


def _features(gait: str, seconds: float = 5.0, species: str = "dog", seed: int = 3) -> np.ndarray:
    rest = load_default_model().rest_joints(species)
    res = synthesize([Segment(gait, seconds, speed=0.5)], rest, category=species, seed=seed)
    return encode(res.clip)


def _shift_leg(f: np.ndarray, leg: int, frames: int) -> np.ndarray:
    """A leg's rotation, position and contact curves moved ``frames`` later (the first frames repeat)."""
    g = f.copy()
    rot = g[:, SLICES["rotations_6d"]].reshape(len(g), -1, 6)
    pos = g[:, SLICES["joint_positions"]].reshape(len(g), -1, 3)
    src = np.clip(np.arange(len(g)) - frames, 0, None)
    j = LEG_CHAIN_INDEX[leg]
    rot[:, j] = rot[src][:, j]
    pos[:, j - 1] = pos[src][:, j - 1]
    g[:, SLICES["rotations_6d"]] = rot.reshape(len(g), -1)
    g[:, SLICES["joint_positions"]] = pos.reshape(len(g), -1)
    g[:, SLICES["foot_contacts"].start + leg] = f[src, SLICES["foot_contacts"].start + leg]
    return g


def test_phases_read_from_the_touchdowns_match_the_synthesised_pattern():
    for gait in ("walk", "trot", "pace"):
        f = _features(gait)
        spans = [s for s in gait_spans(f, FPS, planted_paws(f)) if s.steady]
        assert len(spans) == 1 and spans[0].end - spans[0].start > 0.8 * len(f), gait
        assert pattern_distance(spans[0].phases, np.array(GAITS[gait].offsets)) < 0.06, (gait, spans[0].phases)
        assert spans[0].froude > 0


def test_a_trot_with_a_leg_out_of_step_is_put_back_into_the_trot():
    f = _features("trot")
    period = gait_spans(f, FPS, planted_paws(f))[0].period
    half = int(round(0.5 * period))
    off = _shift_leg(_shift_leg(f, 0, half), 1, half)                  # the fore legs half a stride late: a pace
    assert analyse(generated_clip(off)).gait == "pace"
    trot = np.array(GAITS["trot"].offsets)
    fixed, spans = rephase(off, trot, FPS)
    assert len(spans) == 1 and abs(spans[0].shifts).max() > 0.15
    after = [s for s in gait_spans(fixed, FPS, planted_paws(fixed)) if s.steady][0]
    assert pattern_distance(after.phases, trot) < 0.06
    assert gait_family(analyse(generated_clip(fixed)).gait) == "trot"
    # only the legs move: the root, spine, head and tail channels are as drawn
    legs = set(LEG_CHAIN_INDEX.reshape(-1).tolist())
    others = [j for j in range(35) if j not in legs]
    rot = lambda g: g[:, SLICES["rotations_6d"]].reshape(len(g), -1, 6)  # noqa: E731
    assert np.allclose(rot(fixed)[:, others], rot(off)[:, others])
    for block in ("root_velocity", "root_yaw_velocity", "root_height"):
        assert np.array_equal(fixed[:, SLICES[block]], off[:, SLICES[block]])
    # an already-trotting clip is left exactly as it is
    same, none = rephase(f, trot, FPS)
    assert none == [] and np.array_equal(same, f)


def test_held_frames_and_standing_are_left_alone():
    f = _features("trot")
    period = gait_spans(f, FPS, planted_paws(f))[0].period
    off = _shift_leg(f, 0, int(round(0.25 * period)))
    held = np.zeros(len(f))
    held[:30] = 1.0
    fixed, spans = rephase(off, np.array(GAITS["trot"].offsets), FPS, held=held)
    assert spans and np.array_equal(fixed[:30], off[:30])                 # every block of the held frames
    assert not np.array_equal(fixed[60:, SLICES["rotations_6d"]], off[60:, SLICES["rotations_6d"]])
    still = _features("idle", 3.0)
    assert gait_spans(still, FPS) == []
    same, none = rephase(still, np.array(GAITS["walk"].offsets), FPS)
    assert none == [] and np.array_equal(same, still)


def test_a_leg_stepping_at_its_own_rate_is_left_but_could_be_locked_to_the_others():
    f = _features("trot", seconds=6.0)
    span = gait_spans(f, FPS, planted_paws(f))[0]
    cycles = int((len(f) - 1) // span.period)
    src = np.mod(1.3 * np.arange(len(f)), cycles * span.period)       # LF 1.3× as fast, a whole cycle wrapped
    off = f.copy()
    j = LEG_CHAIN_INDEX[0]
    for block, rows in (("rotations_6d", j), ("joint_positions", j - 1)):
        x = off[:, SLICES[block]].reshape(len(f), -1, 6 if block == "rotations_6d" else 3)
        x[:, rows] = _interp_rows(x[:, rows].copy(), src)
        off[:, SLICES[block]] = x.reshape(len(f), -1)
    lf = SLICES["foot_contacts"].start
    off[:, lf] = np.round(_interp_rows(f[:, lf], src))
    drifting = [s for s in gait_spans(off, FPS, planted_paws(off))]
    assert drifting and not drifting[0].steady                   # no one phase between LF and the others
    trot = np.array(GAITS["trot"].offsets)
    same, none = rephase(off, trot, FPS)                            # not a gait to re-phase: left as drawn
    assert none == [] and np.array_equal(same, off)
    times = lock_times(drifting[0], trot)                            # the one clock it would take
    assert times.shape == (drifting[0].end - drifting[0].start, 4)
    assert times.min() >= 0 and times.max() <= drifting[0].end - drifting[0].start - 1
    assert np.all(np.diff(times[:, 1:], axis=0) >= -1e-9)        # the other legs play forward (LF wraps a cycle)


def test_the_velocity_block_is_recomputed_as_encode_has_it():
    from kirin_core.motion.footfall import _recompute_leg_velocities
    f = _features("trot")
    g = f.copy()
    g[:, SLICES["joint_velocities"]] = 0.0
    _recompute_leg_velocities(g, FPS, np.ones(len(f), bool))
    legs = (LEG_CHAIN_INDEX.reshape(-1)[:, None] * 3 + np.arange(3)).reshape(-1) + SLICES["joint_velocities"].start
    np.testing.assert_allclose(g[:, legs], f[:, legs], atol=1e-9)


def test_clip_gait_class_names_one_gait_or_none():
    seg = lambda name, a, b, kind="gait": {"name": name, "kind": kind, "start": a, "end": b}  # noqa: E731
    assert clip_gait_class([seg("trot", 0, 5)]) == "trot"
    assert clip_gait_class([seg("rotary_gallop", 0, 4), seg("walk", 4, 4.5)]) == "gallop"
    assert clip_gait_class([seg("walk", 0, 3), seg("trot", 3, 6)]) == "none"
    assert clip_gait_class([seg("sit", 0, 3, "behaviour")]) == "none"
    assert {len(data_patterns(g)) for g in GAIT_CLASSES[1:]} == {1, 2}


def _toy_prior() -> GaitPrior:
    """Two-dimensional 'text': +x names a walk, +y a gallop; the Froude bands of the synthesiser."""
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal([3, 0], 0.3, (60, 2)), rng.normal([0, 3], 0.3, (60, 2)),
                        rng.normal([0, 0], 0.3, (60, 2))])
    labels = ["walk"] * 60 + ["gallop"] * 60 + ["none"] * 60
    fr = np.concatenate([rng.uniform(0.06, 0.3, 60), rng.uniform(2.5, 5.0, 60), np.full(60, np.nan)])
    return GaitPrior.fit(x, labels, fr, iters=500)


def test_the_prior_reads_the_text_and_weighs_the_speed():
    prior = _toy_prior()
    assert prior.choose(np.array([3.0, 0.0]), 0.15)[0] == "walk"
    assert prior.choose(np.array([0.0, 3.0]), 3.5)[0] == "gallop"
    assert prior.choose(np.array([0.0, 0.0]), 0.15)[0] is None          # names no gait
    assert prior.choose(None, 0.15)[0] is None
    # text between walk and gallop: the speed decides
    assert prior.choose(np.array([1.6, 1.6]), 0.12)[0] == "walk"
    assert prior.choose(np.array([1.6, 1.6]), 4.0)[0] == "gallop"
    back = GaitPrior.from_dict(prior.to_dict())
    assert np.allclose(back.weight, prior.weight) and back.choose(np.array([3.0, 0.0]), 0.15)[0] == "walk"


def test_phase_draw_puts_a_walk_prompt_into_a_walk():
    prior = _toy_prior()
    f = _features("trot", seed=1)                       # the network trotted where the prompt asked for a walk
    walk_text = np.array([3.0, 0.0])
    g, done = phase_draw(f, walk_text, prior, FPS)
    spans = [s for s in gait_spans(f, FPS) if s.steady]
    gait, _ = prior.choose(walk_text, spans[0].froude)
    if gait == "walk":
        assert done == ["walk"]
        after = [s for s in gait_spans(g, FPS, planted_paws(g)) if s.steady][0]
        assert pattern_distance(after.phases, np.array(GAITS["walk"].offsets)) < 0.08
    else:                                               # at a trot's speed no gait is sure enough: left
        assert done == [] and np.array_equal(g, f)
    same, none = phase_draw(f, np.array([0.0, 0.0]), prior, FPS)
    assert none == [] and np.array_equal(same, f)
    assert not prior.names_a_gait(np.array([0.0, 0.0])) and prior.names_a_gait(walk_text)
    assert np.array_equal(phase_draws(f[None], np.array([0.0, 0.0]), prior, FPS)[0], f)
    assert np.array_equal(phase_draws(f[None], walk_text, prior, FPS)[0], g)


def test_the_shipped_gait_prior_reads_our_encoder():
    from kirin_core.diffusion.generate import Generator
    from kirin_core.diffusion.sampler import pooled_text
    from kirin_core.motion.gait_prior import DEFAULT_PATH, load_gait_prior
    if not DEFAULT_PATH.is_file():
        pytest.skip("no gait prior shipped")
    gen = Generator()
    assert gen.gait_prior is not None
    prior = load_gait_prior()
    for text, want in (("A dog walks forward.", "walk"), ("A dog trots along.", "trot"),
                       ("A horse gallops across the field.", "gallop"), ("A cat sits down.", None)):
        p = prior.text_probabilities(pooled_text(gen.conditions(text, None)))
        top = GAIT_CLASSES[int(np.argmax(p))]
        assert (top if top != "none" else None) == want, (text, dict(zip(GAIT_CLASSES, np.round(p, 2))))
