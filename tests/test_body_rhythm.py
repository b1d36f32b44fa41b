"""The trunk's, neck's and tail's stride-locked motion topped up to the data's (kirin_core.motion.body_rhythm), on
synthesised gaits whose rhythm is known and then damped the way the network damps it, measured by the realism
evaluator (kirin_core.eval.realism), and through the shipped generator."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import uniform_filter1d

from kirin_core.body.model import load_default_model
from kirin_core.body.rotations import matrix_to_6d, sixd_to_matrix
from kirin_core.data.synth import Segment, synthesize
from kirin_core.eval import reference as ref
from kirin_core.eval.realism import analyse
from kirin_core.motion.body_rhythm import NECK, SPINE, TAIL, nearest_gait, restore_rhythm, top_up
from kirin_core.motion.features import SLICES, encode
from kirin_core.motion.footfall import gait_spans, planted_paws
from kirin_core.motion.generated import FPS, generated_clip

BODY = SPINE + [NECK] + TAIL


def _features(gait: str, species: str = "dog", seconds: float = 5.0, seed: int = 3) -> np.ndarray:
    rest = load_default_model().rest_joints(species)
    return encode(synthesize([Segment(gait, seconds, speed=0.5)], rest, category=species, seed=seed).clip)


def _damped(f: np.ndarray) -> np.ndarray:
    """The trunk's, neck's and tail's rotations averaged over one stride: their stride-locked motion gone, as the
    network leaves it, everything else as drawn."""
    frames = int(round(gait_spans(f, FPS, planted_paws(f))[0].period))
    g = f.copy()
    rot = g[:, SLICES["rotations_6d"]].reshape(len(g), -1, 6)
    m = sixd_to_matrix(rot[:, BODY])
    rot[:, BODY] = matrix_to_6d(uniform_filter1d(m, frames, axis=0, mode="nearest"))
    g[:, SLICES["rotations_6d"]] = rot.reshape(len(g), -1)
    return g


def _body_rotations(f: np.ndarray) -> np.ndarray:
    return f[:, SLICES["rotations_6d"]].reshape(len(f), -1, 6)[:, BODY]


def test_the_synthesised_gaits_are_read_as_themselves():
    for gait in ("walk", "trot", "pace"):
        f = _features(gait)
        spans = [s for s in gait_spans(f, FPS, planted_paws(f)) if s.steady]
        assert spans and nearest_gait(spans[0].phases) == gait


def test_top_up_raises_a_small_component_keeps_its_timing_and_leaves_a_large_one():
    psi = np.linspace(0, 8 * np.pi, 200)
    target = 0.1 * np.sin(psi)
    small = 0.04 * np.sin(psi + 0.7)                                     # 0.4 of the target: its own timing
    out = small + top_up(small, target, psi)
    fit = np.linalg.lstsq(np.stack([np.sin(psi), np.cos(psi)], 1), out, rcond=None)[0]
    assert np.hypot(*fit) == pytest.approx(0.1, rel=0.05)
    assert np.arctan2(fit[1], fit[0]) == pytest.approx(0.7, abs=0.05)        # its own timing kept
    big = 0.3 * np.sin(psi + 2.0)
    assert np.abs(top_up(big, target, psi)).max() < 1e-12
    none = np.zeros_like(psi)                                              # nothing of its own: the data's timing
    assert np.abs(none + top_up(none, target, psi) - target).max() < 0.01


@pytest.mark.parametrize("gait,species,back,what", [("trot", "dog", "flexible", "trot"),
                                                     ("walk", "horse", "stiff", "walk")])
def test_a_damped_gait_gets_its_spine_head_and_tail_back_in_the_published_bands(gait, species, back, what):
    f = _damped(_features(gait, species))
    before = analyse(generated_clip(f))
    band = ref.SPINE_FLEXION[(back, what)]
    assert not band.contains(before.spine_flexion), before.spine_flexion        # damped below the band
    g = restore_rhythm(f, FPS, back)
    after = analyse(generated_clip(g))
    assert band.contains(after.spine_flexion), (before.spine_flexion, after.spine_flexion)
    if species == "horse":
        assert before.head_vertical < ref.HEAD_NOD.lo <= after.head_vertical
    else:
        assert before.tail_pitch < ref.TAIL_PITCH_TROT.lo <= after.tail_pitch
    # only the trunk's, neck's and tail's rotations move: the legs, root and the paws' targets stay as drawn
    other = np.ones(f.shape[1], bool)
    rot0 = SLICES["rotations_6d"].start
    for j in BODY:
        other[rot0 + 6 * j: rot0 + 6 * j + 6] = False
    assert np.array_equal(g[:, other], f[:, other])
    # topped up once, a second pass has (almost) nothing left to add
    assert np.abs(_body_rotations(restore_rhythm(g, FPS, back)) - _body_rotations(g)).max() < 0.02


def test_held_frames_standing_still_and_an_undamped_gait_are_left():
    f = _damped(_features("trot"))
    held = np.zeros(len(f))
    held[:30] = 1.0
    g = restore_rhythm(f, FPS, "flexible", held)
    assert np.array_equal(g[:30], f[:30]) and not np.array_equal(g[30:], f[30:])
    still = _features("idle")
    assert np.array_equal(restore_rhythm(still, FPS, "flexible"), still)
    own = _features("trot", seed=5)                                        # the data's own rhythm is already there
    assert np.abs(_body_rotations(restore_rhythm(own, FPS, "flexible")) - _body_rotations(own)).max() < 0.05


def test_generated_trot_flexes_its_spine_in_the_band():
    from kirin_core.diffusion.generate import Generator
    from kirin_core.pipeline import generate_clips
    gen = Generator()
    flex = {}
    for on in (False, True):
        gen.body_rhythm = on
        clips, _ = generate_clips(gen, "A dog trots forward.", None, 4.0, seed=0, say=lambda m: None, candidates=1)
        flex[on] = analyse(clips[0]).spine_flexion
    band = ref.SPINE_FLEXION[("flexible", "trot")]
    assert band.contains(flex[True]) and flex[True] > flex[False], flex
