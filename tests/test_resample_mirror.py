"""Resampling between frame rates and left↔right mirroring."""
from __future__ import annotations

import numpy as np
import pytest

from kirin_core.body.rotations import geodesic_angle, quat_to_matrix
from kirin_core.body.skeleton import mirror_permutation
from kirin_core.errors import KirinError
from kirin_core.motion.clip import MotionClip
from kirin_core.motion.features import heading_yaw, wrap_angle
from kirin_core.motion.mirror import mirror, mirror_caption
from kirin_core.motion.resample import resample
from motion_helpers import smooth_clip
from toy_model import toy_rest_joints


def test_resample_20_30_20_round_trip_is_close():
    clip = smooth_clip(5, num_frames=81, fps=20.0, joint_amp=0.3)   # 4 s
    up = resample(clip, 30.0)
    assert up.fps == 30.0 and up.num_frames == 121
    back = resample(up, 20.0)
    assert back.num_frames == clip.num_frames
    ang = geodesic_angle(quat_to_matrix(back.rotations), quat_to_matrix(clip.rotations))
    assert ang.max() < 0.01                                          # rad
    err = np.linalg.norm(back.joint_positions() - clip.joint_positions(), axis=-1)
    # slerp's own interpolation error at the half-frame points of fast random motion (up to 1.5 Hz on every joint)
    assert err.max() < 0.02 * clip.body_length() and err.mean() < 0.003 * clip.body_length()
    # frames at times both rates share are reproduced exactly (t = 0, 0.1, 0.2 … s)
    np.testing.assert_allclose(up.rotations[::3], clip.rotations[::2], atol=1e-12)


def test_resample_constant_speed_translation_is_exact():
    t = np.arange(41) / 20.0
    trans = np.stack([0.3 * t, -1.7 * t, 0.05 * t], -1)
    clip = MotionClip.rest(toy_rest_joints(), 41, fps=20.0).copy(root_translation=trans)
    for fps in (30.0, 24.0, 60.0, 7.0):
        out = resample(clip, fps)
        tt = np.arange(out.num_frames) / fps
        np.testing.assert_allclose(out.root_translation, np.stack([0.3 * tt, -1.7 * tt, 0.05 * tt], -1), atol=1e-12)
        assert tt[-1] <= 2.0 + 1e-9 and 2.0 - tt[-1] < 1.0 / fps


def test_resample_slerps_constant_angular_velocity():
    ang = np.linspace(0, 2.0, 21)       # rotation about z at 1 rad/s, 20 fps, 1 s
    q = np.tile([1.0, 0, 0, 0], (21, 35, 1))
    q[:, 7] = np.stack([np.cos(ang / 2), 0 * ang, 0 * ang, np.sin(ang / 2)], -1)
    clip = MotionClip(fps=20, rotations=q, root_translation=np.zeros((21, 3)), rest_joints=toy_rest_joints())
    out = resample(clip, 50)
    want = np.linspace(0, 2.0, out.num_frames)
    np.testing.assert_allclose(2 * np.arctan2(out.rotations[:, 7, 3], out.rotations[:, 7, 0]), want, atol=1e-12)


def test_resample_rejects_bad_fps():
    with pytest.raises(KirinError, match="positive"):
        resample(smooth_clip(0, num_frames=4), 0)


def test_mirror_is_the_reflection_of_positions_and_an_involution():
    clip = smooth_clip(6, num_frames=50, captions=["A dog turns LEFT, then right.", "it circles clockwise"])
    m = mirror(clip)
    pos, mpos = clip.joint_positions(), m.joint_positions()
    want = pos[:, mirror_permutation()] * np.array([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(mpos, want, atol=1e-12)
    np.testing.assert_allclose(m.rest_joints, toy_rest_joints(), atol=1e-12)   # the toy skeleton is symmetric
    assert m.captions == ["A dog turns RIGHT, then left.", "it circles counterclockwise"]
    mm = mirror(m)
    np.testing.assert_allclose(mm.rotations, clip.rotations, atol=1e-12)
    np.testing.assert_allclose(mm.root_translation, clip.root_translation, atol=1e-12)
    np.testing.assert_allclose(mm.joint_positions(), pos, atol=1e-12)
    assert mm.captions == clip.captions and mm.name == clip.name


def _trajectory_turn(clip: MotionClip) -> float:
    """Total signed change of the direction of travel (rad, + = left/counterclockwise), from the root path."""
    v = np.diff(clip.root_positions()[:, :2], axis=0)
    yaw = np.arctan2(v[:, 0], -v[:, 1])
    return float(np.sum(wrap_angle(np.diff(yaw))))


def test_left_turn_becomes_right_turn():
    clip = smooth_clip(7, num_frames=100, turn_rate=0.8, captions=["the wolf trots forward and turns left"])
    turn = _trajectory_turn(clip)
    assert turn > 1.0                                   # a clear left turn (counterclockwise from above)
    yaw = heading_yaw(clip.rotation_matrices()[:, 0])
    assert np.sum(wrap_angle(np.diff(yaw))) > 1.0       # the body turns the same way
    m = mirror(clip)
    assert _trajectory_turn(m) == pytest.approx(-turn, abs=1e-9)
    assert m.captions == ["the wolf trots forward and turns right"]


@pytest.mark.parametrize("text, want", [
    ("left", "right"), ("Right", "Left"), ("LEFT", "RIGHT"), ("turns leftwards", "turns rightwards"),
    ("the left-hand side", "the right-hand side"), ("bright light", "bright light"),
    ("counter-clockwise", "clockwise"), ("Anticlockwise", "Clockwise"), ("CLOCKWISE", "COUNTERCLOCKWISE"),
    ("looks left and right", "looks right and left"), ("left.", "right."),
])
def test_mirror_caption_words(text, want):
    assert mirror_caption(text) == want


def _generated(prompt: str):
    from pathlib import Path
    model = Path(__file__).resolve().parents[1] / "models" / "kirin_denoiser.onnx"
    if not model.exists():
        pytest.skip("the shipped denoiser is not in models/")
    from kirin_core.diffusion.generate import Generator
    from kirin_core.pipeline import generate_clips
    return generate_clips(Generator(threads=1), prompt, None, 4.0, seed=0, say=lambda m: None, lock=False)[0][0]


def test_a_resampled_clip_carries_its_contacts_and_paw_targets():
    from kirin_core.motion.resample import onto_whole_frames, onto_whole_frames_clip
    clip = _generated("A dog trots forward.")
    assert clip.contacts is not None and clip.paw_targets is not None
    r = resample(clip, 30.0)
    assert r.contacts.shape == (r.num_frames, 4) and r.paw_targets.shape == (r.num_frames, 4, 3)
    src = np.minimum(np.floor(np.arange(r.num_frames) * 20.0 / 30.0 + 0.5).astype(int), clip.num_frames - 1)
    np.testing.assert_array_equal(r.contacts, clip.contacts[src])          # the nearest frame's
    np.testing.assert_allclose(r.paw_targets[::3], clip.paw_targets[::2][:len(r.paw_targets[::3])])  # shared times
    w = onto_whole_frames_clip(clip, 24.0)
    rot, root = onto_whole_frames(clip.rotation_matrices(), clip.root_translation, 20.0, 24.0)
    np.testing.assert_allclose(w.rotation_matrices(), rot, atol=1e-12)    # the bake's own timing
    np.testing.assert_allclose(w.root_translation, root, atol=1e-12)
    assert w.fps == 24.0 and len(w.contacts) == w.num_frames


def test_a_gallop_locked_at_the_scene_rate_keeps_its_paws_out_of_the_floor():
    """Re-timed first and locked on the frames that are keyed (what ``bake_take`` does), a gallop's paws keep the
    floor at 24 fps. Locked at 20 fps and re-timed after, slerped rotations swing a paw on an arc below the line
    between two frames; the lock's between-frame clearance (``footlock.BETWEEN``) keeps that dip within 1 % of a
    body length (before it, 3.5 %)."""
    from kirin_core.motion.footlock import lock_carried
    from kirin_core.motion.resample import onto_whole_frames_clip
    clip = _generated("A dog gallops forward.")
    bl = clip.body_length()
    locked = lock_carried(clip, clip.contacts, clip.paw_targets)
    low = lambda c: float(c.joint_positions()[..., 2].min()) / bl  # noqa: E731
    assert low(locked) > -0.002                                        # at 20 fps the lock keeps the floor ...
    assert low(resample(locked, 24.0)) > -0.01                         # ... re-timed after, within 1 %
    timed = onto_whole_frames_clip(clip, 24.0)
    assert low(lock_carried(timed, timed.contacts, timed.paw_targets)) > -0.002
