"""The one home of the legs' joints and measures (kirin_core.body.legs): the chains follow the skeleton's parents, and
the synthesiser's Froude length, the realism judge's, the retarget scale and the gait clock all take it from there."""
from __future__ import annotations

import numpy as np

from kirin_core.body.legs import LEG_CHAIN_INDEX, chain_lengths, leg_height, leg_reaches
from kirin_core.body.model import load_default_model
from kirin_core.body.skeleton import FOOT_JOINTS, JOINT_INDEX, PARENTS
from kirin_core.data.synth.morphology import morphology
from kirin_core.motion.gait_phase import front_leg_length
from kirin_core.motion.retarget import hip_to_paw_length, leg_length_ratio

MODEL = load_default_model()


def test_chains_walk_the_skeletons_parents_down_to_each_paw():
    for k, foot in enumerate(FOOT_JOINTS):
        chain = LEG_CHAIN_INDEX[k]
        assert chain[3] == JOINT_INDEX[foot]
        assert [PARENTS[int(j)] for j in chain[1:]] == [int(j) for j in chain[:3]]


def test_measures_on_a_real_rest_skeleton():
    rest = MODEL.rest_joints(MODEL.preset("horse"))
    h = leg_height(rest)
    reach = leg_reaches(rest)
    bones = chain_lengths(rest)
    # A standing horse: the legs are nearly straight, so h ≤ reach ≤ the bones' sum, and all are a sizeable length.
    assert 0.3 < h <= reach.mean() + 1e-9
    assert np.all(reach <= bones + 1e-9)
    # Each caller measures by the same rule.
    m = morphology(rest)
    assert m.leg_length == h
    assert np.isclose(m.fore_leg_length, bones[:2].mean()) and np.isclose(m.hind_leg_length, bones[2:].mean())
    assert hip_to_paw_length(rest) == float(np.mean(reach))
    assert np.isclose(leg_length_ratio(rest, 0.5 * rest, np.arange(35)), 2.0)
    positions = np.stack([rest[1:] - rest[0]] * 2)                     # (T, 34, 3) root-relative, as features hold
    assert np.isclose(front_leg_length(positions), bones[0])


def test_leg_height_does_not_depend_on_where_the_floor_is():
    rest = MODEL.rest_joints(MODEL.preset("dog"))
    assert np.isclose(leg_height(rest + [0.0, 0.0, -0.05]), leg_height(rest))
    # Frames ride along: (T, 35, 3) gives (T, 4).
    assert chain_lengths(np.stack([rest, rest])).shape == (2, 4)
