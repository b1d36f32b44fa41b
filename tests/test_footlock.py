"""Foot locking (kirin_core.motion.footlock): planted paws stop sliding, nothing sinks, the path stays the prompt's."""
from __future__ import annotations

import numpy as np
import pytest

from kirin_core.body.model import load_default_model
from kirin_core.body.skeleton import PARENTS
from kirin_core.data.motion_checks import penetration, skating
from kirin_core.data.synth import Segment, synthesize
from kirin_core.errors import KirinError
from kirin_core.motion.clip import MotionClip
from kirin_core.motion.features import FOOT_INDICES, foot_contacts
from kirin_core.motion.footlock import LEG_CHAINS, lock_feet


@pytest.fixture(scope="module")
def walk():
    m = load_default_model()
    return synthesize([Segment("walk", 4.0, turn=40)], m.rest_joints(m.preset("dog")), seed=3).clip


def _spoiled(clip: MotionClip) -> MotionClip:
    """The walk with what a generator gets wrong: the legs' rotations jittered and the body sunk 4 % of its length."""
    rng = np.random.default_rng(0)
    rot = clip.rotation_matrices()
    from kirin_core.body.rotations import axis_angle_to_matrix
    for chain in LEG_CHAINS:
        for k in chain:
            wobble = np.cumsum(rng.normal(0, 0.02, (clip.num_frames, 3)), 0)
            rot[:, k] = axis_angle_to_matrix(wobble) @ rot[:, k]
    trans = clip.root_translation.copy()
    trans[:, 2] -= 0.04 * clip.body_length()
    return MotionClip.from_matrices(clip.fps, rot, trans, clip.rest_joints)


def test_lock_feet_stops_sliding_and_sinking(walk):
    contacts = foot_contacts(walk.joint_positions(), walk.rest_joints, walk.fps)
    bad = _spoiled(walk)
    pos_bad = bad.joint_positions()
    fixed = lock_feet(bad, contacts)
    pos = fixed.joint_positions()
    before = skating(bad, contacts, pos_bad).mean()
    after = skating(fixed, contacts, pos).mean()
    assert before > 0.05                       # the spoiled walk really slides (body lengths / s)
    assert after < 0.3 * before and after < 0.1    # the dataset itself skates ~0.15 bl/s by this measure
    assert penetration(bad, pos_bad) > 0.02
    assert penetration(fixed, pos) < 1e-3
    # the path over the ground is unchanged; bone lengths are unchanged
    np.testing.assert_allclose(fixed.root_translation[:, :2], bad.root_translation[:, :2], atol=1e-12)
    for j, p in enumerate(PARENTS):
        if p >= 0:
            np.testing.assert_allclose(np.linalg.norm(pos[:, j] - pos[:, p], axis=-1),
                                       np.linalg.norm(walk.rest_joints[j] - walk.rest_joints[p]), atol=1e-9)
    # only the legs and the root height change
    legs = {k for chain in LEG_CHAINS for k in chain}
    others = [j for j in range(35) if j not in legs]
    np.testing.assert_allclose(fixed.rotations[:, others], bad.rotations[:, others], atol=1e-9)


def test_lock_feet_leaves_a_clean_walk_nearly_alone(walk):
    fixed = lock_feet(walk)
    d = np.abs(fixed.joint_positions()[:, FOOT_INDICES] - walk.joint_positions()[:, FOOT_INDICES]).max()
    assert d < 0.03 * walk.body_length()


def test_lock_feet_bad_contacts(walk):
    with pytest.raises(KirinError, match="Foot contacts must have shape"):
        lock_feet(walk, np.zeros((3, 4)))
    one = MotionClip.rest(walk.rest_joints, 1)
    assert lock_feet(one).num_frames == 1


def test_retarget_with_lock_holds_paws_on_another_skeleton(walk):
    """The dog's walk on the horse's skeleton: same rotations, other proportions — the paws slide and sink there
    unless the lock is solved on the horse's own legs."""
    from kirin_core.motion.retarget import clip_onto_skeleton
    m = load_default_model()
    horse = m.rest_joints(m.preset("horse"))
    contacts = foot_contacts(walk.joint_positions(), walk.rest_joints, walk.fps)
    out = {}
    for lock in (False, True):
        rot, root = clip_onto_skeleton(walk, horse, lock=lock)
        clip = MotionClip.from_matrices(walk.fps, rot, root, horse)
        pos = clip.joint_positions()
        out[lock] = (skating(clip, contacts, pos).mean(), penetration(clip, pos))
    assert out[True][0] < 0.5 * out[False][0] + 1e-3
    assert out[True][1] <= out[False][1] + 1e-9 and out[True][1] < 2e-3
    rot, root = clip_onto_skeleton(walk, horse, in_place=True, lock=True)
    assert np.allclose(root[:, :2], root[:1, :2])


def test_paw_targets_restore_the_swing_a_generator_garbled(walk):
    """A generated motion's joint-position block knows where the paws are better than its rotations: with the clean
    walk's paws as targets, the spoiled walk's paws follow them in swing as well as in stance."""
    from kirin_core.diffusion.sampler import generated_paws
    from kirin_core.motion.features import encode
    feats = encode(walk)
    targets = generated_paws(feats, walk)
    np.testing.assert_allclose(targets, walk.joint_positions()[:, FOOT_INDICES], atol=1e-9)   # block → world paws
    contacts = foot_contacts(walk.joint_positions(), walk.rest_joints, walk.fps)
    bad = _spoiled(walk)
    swing = contacts < 0.5
    err_bad = np.linalg.norm(bad.joint_positions()[:, FOOT_INDICES] - targets, axis=-1)[swing].mean()
    plain = lock_feet(bad, contacts)
    guided = lock_feet(bad, contacts, paw_targets=generated_paws(feats, bad), target_smoothing=0.0)
    err_plain = np.linalg.norm(plain.joint_positions()[:, FOOT_INDICES] - targets, axis=-1)[swing].mean()
    err_guided = np.linalg.norm(guided.joint_positions()[:, FOOT_INDICES] - targets, axis=-1)[swing].mean()
    bl = walk.body_length()
    assert err_guided < 0.3 * err_plain and err_guided < 0.01 * bl and err_plain > 0.5 * err_bad
    smoothed = lock_feet(bad, contacts, paw_targets=generated_paws(feats, bad))          # σ = 1 frame by default
    err_smoothed = np.linalg.norm(smoothed.joint_positions()[:, FOOT_INDICES] - targets, axis=-1)[swing].mean()
    assert err_smoothed < 0.5 * err_plain
    assert (skating(guided, contacts, guided.joint_positions()).mean()
            < 0.5 * skating(bad, contacts, bad.joint_positions()).mean())
    with pytest.raises(KirinError, match="Paw targets"):
        lock_feet(bad, contacts, paw_targets=targets[:, :3])
