"""Reconstruction that recovers the pose (issue 24): the pose/shape split of MPJPE, the leg angular-speed measures,
Kirin's refinement on a tiny fast scene, and bad input."""
from __future__ import annotations

import numpy as np
import pytest

from kirin_core.body.rotations import axis_angle_to_matrix
from kirin_core.body.skeleton import JOINT_INDEX, NUM_JOINTS, PARENTS
from kirin_core.errors import KirinError
from kirin_core.recon.metrics import (LEG_BONES, bone_angular_velocity, leg_speed, pose_shape_mpjpe,
                                      worst_decile)


@pytest.fixture(scope="module")
def model():
    from kirin_core.body.model import load_default_model
    return load_default_model()


def _still(T: int = 4) -> np.ndarray:
    return np.broadcast_to(np.eye(3), (T, NUM_JOINTS, 3, 3)).copy()


def test_pose_only_error_is_zero_for_true_poses_and_known_for_a_bent_tail_tip(model):
    beta = model.preset("dog")
    R = _still()
    zero = pose_shape_mpjpe(model, R, beta, R, beta)
    assert zero["MPJPE%"] == zero["pose%"] == zero["shape%"] == 0.0
    # Tail6 turned by θ about an axis perpendicular to its bone moves only Tail7, by 2 sin(θ/2)·|bone|.
    rest = model.rest_joints(beta)
    t6, t7 = JOINT_INDEX["Tail6"], JOINT_INDEX["Tail7"]
    assert PARENTS[t7] == t6 and t7 not in PARENTS
    bone = rest[t7] - rest[t6]
    axis = np.cross(bone, [0.0, 0.0, 1.0])
    axis /= np.linalg.norm(axis)
    theta = 0.4
    est = R.copy()
    est[:, t6] = axis_angle_to_matrix(theta * axis)
    bl = np.linalg.norm(rest[32] - rest[25])
    want = 100 * 2 * np.sin(theta / 2) * np.linalg.norm(bone) / (NUM_JOINTS * bl)
    other = beta + 0.2
    got = pose_shape_mpjpe(model, est, other, R, beta)
    assert got["pose%"] == pytest.approx(want, rel=1e-9)          # scored on the true shape: the shape is out
    assert got["shape%"] > 0.1 and got["MPJPE%"] > got["pose%"]   # the true poses on the wrong shape
    assert pose_shape_mpjpe(model, R, other, R, beta)["pose%"] == 0.0


def test_leg_angular_speed_ratio_and_gain_on_known_motion(model):
    beta = model.preset("dog")
    T, w = 12, 0.05
    ang = w * np.arange(T)
    j = JOINT_INDEX["LLeg1"]
    truth, half = _still(T), _still(T)
    truth[:, j] = axis_angle_to_matrix(ang[:, None] * np.array([1.0, 0.0, 0.0]))
    half[:, j] = axis_angle_to_matrix(0.5 * ang[:, None] * np.array([1.0, 0.0, 0.0]))
    vel = bone_angular_velocity(model, truth, beta)
    rest = model.rest_joints(beta)
    for b, (p, c) in enumerate(LEG_BONES):
        d = rest[c] - rest[p]
        d /= np.linalg.norm(d)
        moves = p in (j, JOINT_INDEX["LLeg2"], JOINT_INDEX["LLeg3"])
        # a unit vector turned by w about x changes direction by φ, cos φ = cos w + (1 − cos w) d_x²
        phi = np.arccos(np.cos(w) + (1 - np.cos(w)) * d[0] ** 2) if moves else 0.0
        np.testing.assert_allclose(np.linalg.norm(vel[:, b], axis=-1), phi, atol=1e-9)
    s = leg_speed(model, half, beta, truth, beta)
    assert s["speed"] == pytest.approx(0.5, abs=1e-3) and s["gain"] == pytest.approx(0.5, abs=1e-3)
    still = leg_speed(model, _still(T), beta, truth, beta)
    assert still["speed"] == 0.0 and still["gain"] == 0.0
    assert worst_decile(np.arange(20.0)) == 0.5 and worst_decile(np.array([3.0])) == 3.0


def test_kirin_refinement_improves_the_pose_of_a_tiny_trot(model):
    from kirin_core.recon.bench import _score, bench_scene, translation_error
    from kirin_core.recon.pipeline import reconstruct
    from kirin_core.recon.refine import BodyPoints, RefineConfig
    inp, truth = bench_scene("trot", model, seconds=1.5)
    pts = BodyPoints(model, inp.keypoint_set)
    clip, rep = reconstruct(inp, model, RefineConfig(method="kirin", steps=60))
    res = rep["_refined"]
    assert res.cam_t is not None and translation_error(clip, truth["clip"])["mean_pct"] < 5.0
    ini = _score(model, pts, inp, truth, inp.poses, inp.betas)
    ref = _score(model, pts, inp, truth, res.rotmats, res.beta, res.cam_t)
    assert ref["pose%"] < 0.8 * ini["pose%"]
    assert ref["shape%"] < ini["shape%"]
    assert ref["leg_gain"] > 0.7 and ref["leg_speed"] > 0.7          # the legs keep moving
    assert ref["IoU_worst10"] > ini["IoU_worst10"] and ref["KT-PCK@0.05"] > ini["KT-PCK@0.05"]


def test_bad_refinement_and_benchmark_input_is_one_sentence(model):
    from kirin_core.recon.bench import bench_scene
    from kirin_core.recon.refine import BodyPoints, RefineConfig, refine
    pts = BodyPoints(model, "ap10k")
    T, K = 3, pts.num_keypoints
    args = (pts, _still(T), np.zeros((T, model.num_shapes)), np.tile([0.0, 0.0, 5.0], (T, 1)),
            np.full((T, K, 2), 32.0), np.ones((T, K)), (64, 64))
    for cfg, kw, word in ((RefineConfig(method="fast"), {}, "method"),
                          (RefineConfig(method="kirin", steps=1), {"masks": np.ones((T + 1, 64, 64), bool)}, "mask"),
                          (RefineConfig(method="kirin", steps=1), {"box_sides": np.ones(T + 2)}, "box")):
        with pytest.raises(KirinError) as e:
            refine(*args, cfg, **kw)
        msg = str(e.value)
        assert word in msg and msg.count(". ") == 0 and msg.endswith(".")
    with pytest.raises(KirinError, match="Unknown benchmark scene"):
        bench_scene("moonwalk", model)


def test_leg_label_hypotheses_undo_a_swapped_pair_and_leave_the_rest():
    import torch
    from kirin_core.recon.keypoints import leg_pairs
    from kirin_core.recon.prior import swap_legs
    pairs = leg_pairs("ap10k")
    T, K = 5, 17
    rng = np.random.default_rng(0)
    pred = torch.as_tensor(rng.uniform(0, 256, (T, K, 2)))
    k2 = pred + torch.as_tensor(rng.normal(0, 1.0, (T, K, 2)))
    w = torch.ones(T, K)
    bad = k2.clone()
    fore, hind = pairs["fore"], pairs["hind"]
    bad[1, fore.ravel()] = k2[1, fore[:, ::-1].ravel()]
    bad[3, hind.ravel()] = k2[3, hind[:, ::-1].ravel()]
    fixed, w2, made = swap_legs(pred, bad, w, pairs, sigma_px=2.0, margin=1.0)
    assert made.tolist() == [[False, False], [True, False], [False, False], [False, True], [False, False]]
    assert torch.equal(fixed, k2) and torch.equal(w2, w)
