"""The motion clip type and its .npz format."""
from __future__ import annotations

import numpy as np
import pytest

from kirin_core.body.kinematics import bone_lengths, forward_kinematics
from kirin_core.body.skeleton import NUM_JOINTS
from kirin_core.errors import KirinError
from kirin_core.motion.clip import FORMAT_VERSION, MotionClip, load_clip
from motion_helpers import smooth_clip
from toy_model import toy_rest_joints


def test_save_load_round_trip(tmp_path):
    clip = smooth_clip(1, num_frames=30, captions=["a dog walks to the left", "it turns"])
    clip.beta = np.arange(4.0)
    clip.category, clip.source, clip.licence = "dog", "tests", "CC0"
    path = clip.save(tmp_path / "c.npz")
    back = load_clip(path)
    assert back.fps == clip.fps and back.num_frames == 30
    np.testing.assert_array_equal(back.rotations, clip.rotations)
    np.testing.assert_array_equal(back.root_translation, clip.root_translation)
    np.testing.assert_array_equal(back.rest_joints, clip.rest_joints)
    np.testing.assert_array_equal(back.beta, clip.beta)
    assert back.captions == clip.captions
    assert (back.category, back.source, back.licence, back.name) == ("dog", "tests", "CC0", clip.name)
    # no β and no captions also round-trip
    bare = MotionClip.rest(toy_rest_joints(), 3)
    back = load_clip(bare.save(tmp_path / "bare.npz"))
    assert back.beta is None and back.captions == []


def test_contacts_and_paw_targets_travel_with_the_clip(tmp_path):
    """A generated clip's contacts and paw targets are saved (format version 2; without them version 1, which an
    older Kirin reads), kept by copies of the same motion, dropped by copies that move it, and checked."""
    from kirin_core.motion.footlock import FOOT_IDS
    clip = smooth_clip(1, num_frames=30)
    p1 = clip.save(tmp_path / "v1.npz")
    assert int(np.load(p1)["version"]) == 1 and load_clip(p1).contacts is None
    contacts = np.zeros((30, 4), bool)
    contacts[5:15, 0] = contacts[10:25, 3] = True
    paws = clip.joint_positions()[:, list(FOOT_IDS)]
    carried = clip.copy(contacts=contacts, paw_targets=paws)
    p2 = carried.save(tmp_path / "v2.npz")
    assert int(np.load(p2)["version"]) == 2
    back = load_clip(p2)
    assert back.contacts.dtype == bool
    np.testing.assert_array_equal(back.contacts, contacts)
    np.testing.assert_array_equal(back.paw_targets, paws)
    assert carried.copy(captions=["x"]).contacts is not None
    moved = carried.copy(root_translation=carried.root_translation + 1.0)
    assert moved.contacts is None and moved.paw_targets is None
    kept = carried.copy(rotations=carried.rotations, contacts=contacts)
    assert kept.contacts is not None and kept.paw_targets is None
    with pytest.raises(KirinError, match="foot contacts of shape"):
        clip.copy(contacts=np.zeros((29, 4)))
    with pytest.raises(KirinError, match="no foot contacts"):
        clip.copy(paw_targets=paws)
    with pytest.raises(KirinError, match="paw targets"):
        clip.copy(contacts=contacts, paw_targets=np.full_like(paws, np.nan))


def test_save_is_atomic_and_never_overwrites(tmp_path):
    clip = smooth_clip(2, num_frames=5)
    p = clip.save(tmp_path / "c.npz")
    with pytest.raises(KirinError, match="already exists"):
        clip.save(p)
    clip.save(p, overwrite=True)
    assert [x.name for x in tmp_path.iterdir()] == ["c.npz"]     # no temporary left behind


def test_positions_come_from_fk_and_bones_keep_their_length():
    clip = smooth_clip(3, num_frames=40)
    _, pos = forward_kinematics(clip.rotation_matrices(), clip.rest_joints, clip.root_translation)
    np.testing.assert_allclose(clip.joint_positions(), pos)
    lengths = bone_lengths(clip.joint_positions())
    np.testing.assert_allclose(lengths, np.broadcast_to(bone_lengths(clip.rest_joints), lengths.shape), atol=1e-12)
    rest = MotionClip.rest(toy_rest_joints(), 2)
    np.testing.assert_allclose(rest.joint_positions()[1], toy_rest_joints())


def _write(path, **arrays):
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize("change, message", [
    (dict(version=np.array(FORMAT_VERSION + 1)), "version"),
    (dict(format=np.array("something-else")), "not a Kirin motion-clip"),
    (dict(rotations=np.ones((4, 24, 4))), "joints"),
    (dict(rest_joints=np.ones((24, 3))), "rest joints"),
    (dict(joint_names=np.array(["a"] * 24)), "joints"),
    (dict(root_translation=np.full((4, 3), np.nan)), "NaN"),
    (dict(rotations=np.zeros((4, NUM_JOINTS, 4))), "zero-length"),
    (dict(fps=np.array(-5.0)), "fps"),
])
def test_loader_rejects_bad_files(tmp_path, change, message):
    arrays = MotionClip.rest(toy_rest_joints(), 4).to_arrays()
    arrays.update(change)
    with pytest.raises(KirinError, match=message) as err:
        load_clip(_write(tmp_path / "bad.npz", **arrays))
    assert "\n" not in str(err.value)


def test_loader_rejects_truncated_and_missing_files(tmp_path):
    p = smooth_clip(4, num_frames=50).save(tmp_path / "c.npz")
    data = p.read_bytes()
    for n in (10, len(data) // 2, len(data) - 30):
        q = tmp_path / f"t{n}.npz"
        q.write_bytes(data[:n])
        with pytest.raises(KirinError, match="truncated or corrupt"):
            load_clip(q)
    with pytest.raises(KirinError, match="does not exist"):
        load_clip(tmp_path / "nope.npz")
    arrays = MotionClip.rest(toy_rest_joints(), 4).to_arrays()
    del arrays["rotations"]
    with pytest.raises(KirinError, match="lacks"):
        load_clip(_write(tmp_path / "m.npz", **arrays))


def test_constructor_validates():
    with pytest.raises(KirinError, match="frames"):
        MotionClip(fps=20, rotations=np.zeros((0, NUM_JOINTS, 4)), root_translation=np.zeros((0, 3)),
                   rest_joints=toy_rest_joints())
    with pytest.raises(KirinError, match="root translation"):
        MotionClip(fps=20, rotations=np.tile([1.0, 0, 0, 0], (3, NUM_JOINTS, 1)), root_translation=np.zeros((2, 3)),
                   rest_joints=toy_rest_joints())
    q = np.tile([2.0, 0, 0, 0], (3, NUM_JOINTS, 1))
    clip = MotionClip(fps=20, rotations=q, root_translation=np.zeros((3, 3)), rest_joints=toy_rest_joints())
    np.testing.assert_allclose(np.linalg.norm(clip.rotations, axis=-1), 1.0)
