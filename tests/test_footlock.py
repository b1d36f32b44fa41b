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
from kirin_core.motion.footlock import FOOT_IDS, LEG_CHAINS, lock_feet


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
    # only the legs (their paws levelled where planted) and the root height change
    legs = {k for chain in LEG_CHAINS for k in chain} | set(FOOT_IDS)
    others = [j for j in range(35) if j not in legs]
    np.testing.assert_allclose(fixed.rotations[:, others], bad.rotations[:, others], atol=1e-9)
    # planted paws lie level (the jittered legs tilted them); swinging ones keep their own (local) rotation
    g_bad, g_fixed = bad.global_transforms()[0], fixed.global_transforms()[0]
    tilt = lambda g: np.degrees(np.arccos(np.clip(g[:, list(FOOT_IDS), 2, 2], -1, 1)))  # noqa: E731
    planted = contacts > 0.5
    assert tilt(g_bad)[planted].max() > 3.0 and tilt(g_fixed)[planted].max() < 0.1
    swinging = np.zeros_like(planted)
    for k in range(4):                              # frames more than the blend away from any plant
        near = np.convolve(planted[:, k].astype(float), np.ones(9), mode="same") > 0
        swinging[:, k] = ~near
    paws = list(FOOT_IDS)
    assert swinging.any() and np.allclose(fixed.rotations[:, paws][swinging], bad.rotations[:, paws][swinging],
                                          atol=1e-9)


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
    from kirin_core.motion.generated import generated_paws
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


def test_swing_floor_arcs_between_plants_only():
    """The least swing height: an arc between two plants sized by the swing's travel, half arcs at the clip's ends,
    nothing while planted, for a paw never planted, for a paw put down where it was lifted or up for too long."""
    from kirin_core.motion.footlock import swing_floor
    t_len = 30
    feet = np.zeros((t_len, 4, 3))
    feet[:, :, 0] = np.linspace(0.0, 1.0, t_len)[:, None]            # every paw travels 1/29 per frame
    planted = np.zeros((t_len, 4), bool)
    planted[5:10, 0] = planted[19:25, 0] = True                      # paw 0: swings 10–18, opens and ends mid-swing
    planted[5:10, 1] = planted[12:15, 1] = True
    feet[10:13, 1, 0] = feet[9, 1, 0]                                # paw 1: lifted and put down on the spot
    floor = swing_floor(feet, planted, ratio=0.05, cap=0.04, min_travel=0.05, longest=20)
    assert (floor[planted] == 0).all() and (floor[:, 2:] == 0).all()          # paws 2, 3 never planted
    swing = floor[10:19, 0]
    travel = feet[19, 0, 0] - feet[9, 0, 0]
    assert np.argmax(swing) == 4 and np.isclose(swing.max(), 0.05 * travel)  # peak mid-swing, ratio × travel
    assert (swing > 0).all() and swing[0] > 0.5 * swing.max()                # clears the floor from lift-off
    assert floor[0, 0] > floor[4, 0] > 0 and floor[29, 0] > floor[25, 0] > 0  # the ends: half arcs
    assert (floor[10:12, 1] == 0).all()
    capped = swing_floor(feet, planted, ratio=1.0, cap=0.04, min_travel=0.05, longest=20)
    assert np.isclose(capped.max(), 0.04)
    assert (swing_floor(feet, planted, 0.05, 0.04, 0.05, longest=8)[10:19, 0] == 0).all()   # 9 frames: too long


def test_ease_lifts_a_sliding_paw_off_its_plant_slowly():
    """A generated paw path that slides through its stance: shifting it makes the paw jump when it leaves the plant;
    easing holds it near the plant and lets it go gradually."""
    from kirin_core.motion.footlock import lock_offsets
    t_len = 20
    feet = np.zeros((t_len, 4, 3))
    feet[:, :, 0] = 0.05 * np.arange(t_len)[:, None]                  # slides at a constant speed throughout
    contacts = np.zeros((t_len, 4))
    contacts[4:10] = 1
    ground = np.zeros(4)
    jumps = {}
    for ease in (False, True):
        offset, planted = lock_offsets(feet, contacts, ground, blend=3, ease=ease)
        paw = (feet + offset)[:, 0, 0]
        assert planted[4:10, 0].all() and np.ptp(paw[4:10]) == 0      # held still while planted
        jumps[ease] = abs(paw[10] - paw[9])
        assert np.allclose(paw[14:], feet[14:, 0, 0]) and np.allclose(paw[:0], feet[:0, 0, 0])
    assert jumps[True] < 0.5 * jumps[False]
    assert jumps[True] < 0.05                                          # slower than the path itself at lift-off


def test_generated_contacts_recover_plants_from_a_soft_contact_block(walk):
    """A model's contact block is soft: with the walk's true contacts scaled to 0.4 the block alone finds no plant;
    with the paws' stillness over the ground the plants come back, and a swing is not mistaken for one."""
    from kirin_core.motion.generated import generated_contacts
    from kirin_core.motion.features import SLICES, encode
    feats = encode(walk)
    truth = feats[:, SLICES["foot_contacts"]] > 0.5
    soft = feats.copy()
    soft[:, SLICES["foot_contacts"]] *= 0.4
    sunk = MotionClip.from_matrices(walk.fps, walk.rotation_matrices(),
                                    walk.root_translation + [0, 0, 0.2 * walk.body_length()], walk.rest_joints)
    got = generated_contacts(soft, sunk)                            # decoded paws lifted: `seen` cannot help
    assert not (foot_contacts(sunk.joint_positions(), sunk.rest_joints, sunk.fps) > 0.5).any()
    assert (got & truth).sum() >= 0.9 * truth.sum()
    assert (got & ~truth).sum() <= 0.05 * (~truth).sum()
    none = feats.copy()
    none[:, SLICES["foot_contacts"]] = 0.1                          # the block says nothing: stillness alone is no plant
    assert not generated_contacts(none, sunk).any()


def test_slide_plants_step_a_paw_dragged_along_the_floor():
    """A paw on the floor with no plant for a while gets plants where it moves slowest (its own rhythm), none beside a
    plant already there, none for a paw in the air or one that is planted, none for a short stretch."""
    from kirin_core.motion.footlock import slide_plants
    t_len = 40
    t = np.arange(t_len)
    feet = np.zeros((t_len, 4, 3))
    feet[:, :, 0] = (0.1 * t + 0.05 * np.sin(2 * np.pi * t / 8))[:, None]  # slowest at t = 4, 12, …
    feet[:, 1, 2] = 0.05                                                   # paw 1 swings in the air throughout
    contacts = np.zeros((t_len, 4))
    contacts[:, 2] = 1                                                      # paw 2 is planted throughout
    contacts[18:22, 3] = 1                                                  # paw 3: one plant in the middle
    feet[:15, 3, 2] = feet[25:, 3, 2] = 0.05                               # … and only 3 free floor frames beside it
    got = slide_plants(feet, contacts, np.zeros(4), low=0.01)
    speed = np.linalg.norm(np.gradient(feet[:, 0, :2], axis=0), axis=-1)
    assert np.array_equal(np.nonzero(got[:, 0])[0], [4, 12, 20, 28, 36])
    assert all(speed[i] < speed[i - 1] and speed[i] < speed[i + 1] for i in (12, 20, 28))
    assert not got[:, 1:].any()
    contacts[11:14, 0] = 1                                  # a plant at t = 12: its neighbours stay free
    got = slide_plants(feet, contacts, np.zeros(4), low=0.01)
    assert np.array_equal(np.nonzero(got[:, 0])[0], [4, 20, 28, 36])


def test_lock_feet_steps_paws_a_generator_drags(walk):
    """Hind paws a generator carries along the floor at the body's speed (the generated pronk): with ``slide_low``
    they are planted at their slowest frames and lifted between, so they step instead of skating."""
    from kirin_core.eval.metrics import physical
    pos = walk.joint_positions()
    paws = pos[:, FOOT_INDICES].copy()
    t = np.arange(walk.num_frames)
    for f in (2, 3):                                                         # the hind paws: dragged with the body
        paws[:, f, :2] = pos[:, 0, :2] + (pos[0, FOOT_INDICES[f], :2] - pos[0, 0, :2])
        paws[:, f, 1] -= 0.03 * walk.body_length() * np.sin(2 * np.pi * t / 10)
        paws[:, f, 2] = walk.rest_joints[FOOT_INDICES[f], 2] - 0.01 * walk.body_length()
    contacts = foot_contacts(pos, walk.rest_joints, walk.fps)
    contacts[:, 2:] = 0
    dragged = lock_feet(walk, contacts, paw_targets=paws, clearance=0.05, ease=True, min_run=1)
    stepped = lock_feet(walk, contacts, paw_targets=paws, clearance=0.05, ease=True, min_run=1, slide_low=0.01)
    before, after = physical(dragged)["skating"], physical(stepped)["skating"]
    assert before > 0.3 and after < 0.3 * before
    hind = stepped.joint_positions()[:, FOOT_INDICES[2:], 2] - walk.rest_joints[FOOT_INDICES[2:], 2]
    assert (hind > 0.01 * walk.body_length()).mean() > 0.5                 # lifted between the plants
    np.testing.assert_allclose(stepped.root_translation[:, :2], walk.root_translation[:, :2], atol=1e-12)


def test_generated_clip_keeps_a_jump_whose_contact_block_blurs_over_the_flight():
    """A generated contact block that says "planted" through a jump's flight must not pull the body to the floor:
    paws held well above where they stand elsewhere are no plants, so the decoded jump keeps its height."""
    from kirin_core.motion.generated import generated_clip, generated_contacts
    from kirin_core.motion.features import SLICES, encode
    m = load_default_model()
    clip = synthesize([Segment("idle", 1.0), Segment("jump_forward", 2.0), Segment("idle", 1.0)],
                      m.rest_joints(m.preset("dog")), seed=4).clip
    feats = encode(clip)
    feats[:, SLICES["foot_contacts"]] = 1.0                          # the blur: "planted" all along
    h = clip.root_positions()[:, 2]
    peak = int(np.argmax(h))
    rise = (h.max() - np.median(h)) / clip.body_length()
    assert rise > 0.2
    dec = generated_clip(feats)
    plain = generated_clip(feats, lock=False)
    assert not generated_contacts(feats, plain)[peak].any()
    hd = dec.root_positions()[:, 2]
    got = (hd.max() - np.median(hd)) / dec.body_length()
    assert got > 0.85 * rise


def test_nothing_goes_through_the_floor_when_the_body_and_tail_are_sunk(walk):
    """A generator that sinks the whole body under the floor (the guided x̂0 of a lying cat did) and swings the tail
    down into it, with no plant to raise the root for: the root is raised until the trunk, head and the legs' joints
    are above z = 0, paws stay on their ground, the tail is bent up onto the floor."""
    from kirin_core.body.rotations import axis_angle_to_matrix
    from kirin_core.body.skeleton import JOINT_INDEX
    from kirin_core.motion.footlock import BODY_IDS, TAIL_IDS
    rot = walk.rotation_matrices()
    tail = JOINT_INDEX["Tail1"]
    rot[:, tail] = axis_angle_to_matrix(np.tile([-2.0, 0.0, 0.0], (walk.num_frames, 1))) @ rot[:, tail]
    trans = walk.root_translation.copy()
    trans[:, 2] -= 0.7 * walk.rest_joints[0, 2]                 # the pelvis at 30 % of its standing height
    sunk = MotionClip.from_matrices(walk.fps, rot, trans, walk.rest_joints)
    before = sunk.joint_positions()
    assert before[:, list(BODY_IDS), 2].min() < -0.05 and before[:, list(TAIL_IDS), 2].min() < -0.05
    fixed = lock_feet(sunk, np.zeros((walk.num_frames, 4)))
    pos = fixed.joint_positions()
    assert pos[:, list(BODY_IDS), 2].min() > -1e-3
    assert pos[:, list(TAIL_IDS), 2].min() > -1e-6
    assert penetration(fixed, pos) < 0.01
    # a sitting dog whose tail hangs straight down from a pelvis lower than the tail is long
    bm = load_default_model()
    rest = bm.rest_joints(bm.preset("dog"))
    sit = synthesize([Segment("idle", 0.5), Segment("sit", 2.5)], rest, seed=0).clip
    rot = sit.rotation_matrices()
    rot[:, tail] = axis_angle_to_matrix(np.tile([-1.5, 0.0, 0.0], (sit.num_frames, 1))) @ rot[:, tail]
    hanging = MotionClip.from_matrices(sit.fps, rot, sit.root_translation, rest)
    assert hanging.joint_positions()[:, list(TAIL_IDS), 2].min() < -0.04
    up = lock_feet(hanging).joint_positions()
    assert up[:, list(TAIL_IDS), 2].min() > -1e-6 and up[:, list(BODY_IDS), 2].min() > -1e-3
    for j, p in enumerate(PARENTS):                           # still rigid
        if p >= 0:
            np.testing.assert_allclose(np.linalg.norm(pos[:, j] - pos[:, p], axis=-1),
                                       np.linalg.norm(walk.rest_joints[j] - walk.rest_joints[p]), atol=1e-9)


def test_leg_ik_never_ends_farther_from_an_unreachable_goal_than_it_began(walk):
    """Paw targets far out of reach (the generated block of a lying cat put them 0.5 m from paws on 0.3 m legs): each
    leg ends at its best iterate, never farther from its target than the pose it started from, and no paw under the
    floor."""
    from kirin_core.motion.footlock import FOOT_IDS
    pos0 = walk.joint_positions()
    targets = pos0[:, list(FOOT_IDS)].copy()
    rng = np.random.default_rng(1)
    targets += rng.normal(0.0, 1.5 * walk.body_length(), targets.shape)
    targets[..., 2] = np.abs(targets[..., 2])
    no_plants = np.zeros((walk.num_frames, 4))
    fixed = lock_feet(walk, no_plants, paw_targets=targets, target_smoothing=0.0)
    start = np.linalg.norm(pos0[:, list(FOOT_IDS)] - targets, axis=-1)
    end = np.linalg.norm(fixed.joint_positions()[:, list(FOOT_IDS)] - targets, axis=-1)
    assert np.all(end <= start + 1e-9)
    assert (fixed.joint_positions()[:, list(FOOT_IDS), 2] >= walk.rest_joints[list(FOOT_IDS), 2] - 1e-4).all()


def test_one_foot_lock_with_the_contacts_the_clip_carries(walk):
    """A generated clip carries the network's contacts and paw targets and is locked once, wherever it goes: kirin
    generate's lock on its own skeleton equals the unlocked clip locked by the retarget on that skeleton; on the
    horse's skeleton the lock uses those contacts (not re-measured ones) and the planted paws hold and stay up."""
    from kirin_core.motion.features import SLICES, encode
    from kirin_core.motion.footlock import FOOT_IDS
    from kirin_core.motion.generated import generated_clip
    from kirin_core.motion.retarget import clip_onto_skeleton, lock_contacts
    feats = encode(_spoiled(walk))
    feats[:, SLICES["foot_contacts"]] = encode(walk)[:, SLICES["foot_contacts"]]     # the network's plants
    locked = generated_clip(feats, walk.rest_joints, lock=True)
    free = generated_clip(feats, walk.rest_joints, lock=False)
    assert free.contacts.shape == (walk.num_frames, 4) and free.paw_targets.shape == (walk.num_frames, 4, 3)
    assert np.array_equal(locked.contacts, free.contacts)
    rot, root = clip_onto_skeleton(free, walk.rest_joints, lock=True)
    np.testing.assert_allclose(rot, locked.rotation_matrices(), atol=1e-8)
    np.testing.assert_allclose(root, locked.root_translation, atol=1e-8)
    m = load_default_model()
    horse = m.rest_joints(m.preset("horse"))
    out = {}
    for lock in (False, True):
        r, t = clip_onto_skeleton(free, horse, lock=lock)
        clip = MotionClip.from_matrices(walk.fps, r, t, horse)
        out[lock] = (skating(clip, free.contacts.astype(float), clip.joint_positions()).mean(),
                     penetration(clip, clip.joint_positions()))
    assert np.array_equal(lock_contacts(free, clip), free.contacts)
    assert out[True][0] < 0.5 * out[False][0] + 1e-3 and out[True][1] < 2e-3
    paws = clip.joint_positions()[:, list(FOOT_IDS)]
    assert (paws[..., 2] >= horse[list(FOOT_IDS), 2] - 1e-3).all()       # no paw under its floor


def test_a_sitting_dogs_folded_hind_legs_stay_above_the_floor():
    """The shipped model's "A dog sits down.": reaching the planted hind paws alone left the folded legs' hocks
    2–3 % of a body length under the floor; the leg solve now lifts a knee or hock that is under it, and the hips
    stay as low as the sit put them (a hock the damped solve still leaves under the floor gets a second solve)."""
    from pathlib import Path
    from kirin_core.eval.realism import analyse
    from kirin_core.motion.footlock import LEG_CHAINS as CHAINS
    if not (Path(__file__).resolve().parents[1] / "models" / "kirin_denoiser.onnx").exists():
        pytest.skip("the shipped denoiser is not in models/")
    from kirin_core.diffusion.generate import Generator
    from kirin_core.motion.generated import generated_clip
    gen = Generator(threads=1)
    feats = gen.features(gen.conditions("A dog sits down.", None, lambda m: None), 4.0, seed=0, variations=3)
    for f in feats:
        clip = generated_clip(f, lock=True)
        legs = clip.joint_positions()[:, [j for chain in CHAINS for j in chain[1:]]]
        assert legs[..., 2].min() > -0.002 * clip.body_length()
        assert analyse(clip).hip_low < 0.35


def test_goals_out_of_reach_give_a_smooth_leg_not_a_flicker(walk):
    """Paw goals that drift smoothly but lie beyond the legs' reach (a generated lying dog's front paw targets lay
    0.2 m ahead of paws on straight legs): the solve goes for the nearest reachable point, so each leg turns from frame
    to frame about as much as the goals move, instead of flicking between the iterates of an oscillating solve (the
    dog's wrist snapped 60° in one frame and back)."""
    from kirin_core.body.kinematics import forward_kinematics
    from kirin_core.motion.footlock import FOOT_IDS, _solve_legs
    rot, rest, trans = walk.rotation_matrices(), walk.rest_joints, walk.root_translation
    pos = forward_kinematics(rot, rest, trans)[1]
    bl = walk.body_length()
    goal = pos[:, list(FOOT_IDS)].copy()
    goal[..., 1] -= 0.45 * bl                                # well ahead of every paw, all the time
    goal[..., 2] = rest[list(FOOT_IDS), 2]
    out = _solve_legs(rot, rest, trans, goal, iters=6, damping=0.05 * bl)

    def turn(r):                                             # degrees each leg joint turns from frame to frame
        d = np.swapaxes(r[:-1], -1, -2) @ r[1:]
        return np.degrees(np.arccos(np.clip((np.trace(d, axis1=-2, axis2=-1) - 1) / 2, -1, 1)))
    legs = [k for chain in LEG_CHAINS for k in chain]
    assert turn(out[:, legs]).max() <= turn(rot[:, legs]).max() + 15.0
    reached = forward_kinematics(out, rest, trans)[1][:, list(FOOT_IDS)]
    assert (np.linalg.norm(reached - goal, axis=-1) < np.linalg.norm(pos[:, list(FOOT_IDS)] - goal, axis=-1)).mean() > 0.9


def test_a_swinging_paw_clears_the_floor_between_frames_too(monkeypatch):
    """Played back (slerped between its 20-fps frames), a generated gallop locked on its frames swept its swinging
    paws 3.9 % of a body length under the floor between them; the lock now lifts them at the frames either side
    until the arc clears (a stance between two planted frames is left as it is: a planted paw cannot rise)."""
    from pathlib import Path
    if not (Path(__file__).resolve().parents[1] / "models" / "kirin_denoiser.onnx").exists():
        pytest.skip("the shipped denoiser is not in models/")
    import kirin_core.motion.footlock as FL
    from kirin_core.diffusion.generate import Generator
    from kirin_core.pipeline import generate_clips
    clip = generate_clips(Generator(threads=1), "A dog gallops forward.", None, 4.0, seed=0, say=lambda m: None,
                          lock=False)[0][0]
    bl = clip.body_length()
    ground = clip.rest_joints[list(FL.FOOT_IDS), 2]
    swing = ~(clip.contacts[:-1] & clip.contacts[1:])

    def swing_dip() -> float:
        locked = FL.lock_carried(clip, clip.contacts, clip.paw_targets)
        lows = FL.between_frame_lows(locked.rotation_matrices(), locked.rest_joints, locked.root_translation)
        assert locked.joint_positions()[:, list(FL.FOOT_IDS), 2].min() > ground.min() - 0.002 * bl   # on the frames
        return float((ground[None] - lows)[swing].max()) / bl
    assert swing_dip() < 0.01
    monkeypatch.setattr(FL, "BETWEEN_PASSES", 0)
    assert swing_dip() > 0.02                                  # (without the passes)


def test_a_clip_written_at_a_players_rate_is_locked_on_those_frames():
    """Between two planted frames the root goes straight while the body vaults over the paw, so the paw sinks by
    the arc's sagitta: written at 30 fps (``kirin generate --fps 30``, as the add-on keys a 30-fps scene) the gallop is
    re-timed first and locked on the frames shown, and sinks far less between them than locked at 20 fps."""
    from pathlib import Path
    if not (Path(__file__).resolve().parents[1] / "models" / "kirin_denoiser.onnx").exists():
        pytest.skip("the shipped denoiser is not in models/")
    import kirin_core.motion.footlock as FL
    from kirin_core.diffusion.generate import Generator
    from kirin_core.eval.realism import analyse
    from kirin_core.motion.generated import FPS
    from kirin_core.pipeline import generate_clips
    gen = Generator(threads=1)

    def deepest_between(clip) -> float:                       # played back at 100 fps, body lengths under z = 0
        return analyse(clip).under_floor
    native = generate_clips(gen, "A horse gallops forward.", None, 4.0, seed=1, say=lambda m: None)[0][0]
    at30 = generate_clips(gen, "A horse gallops forward.", None, 4.0, seed=1, say=lambda m: None, fps=30)[0][0]
    assert native.fps == FPS and at30.fps == 30.0
    assert abs(at30.duration - native.duration) < 1.0 / FPS
    assert at30.contacts.shape == (at30.num_frames, 4) and at30.paw_targets.shape == (at30.num_frames, 4, 3)
    assert deepest_between(native) > 0.01                      # 20-fps frames: a planted paw sinks between them
    assert deepest_between(at30) < 0.6 * deepest_between(native) and deepest_between(at30) < 0.01
    paws = at30.joint_positions()[:, list(FL.FOOT_IDS), 2]    # on the frames themselves, on the floor
    assert paws.min() > at30.rest_joints[list(FL.FOOT_IDS), 2].min() - 0.002 * at30.body_length()
