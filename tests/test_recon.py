"""Reconstruction (kirin_core.recon): torch twins vs numpy, the paper's camera and scale formula, the loss pieces,
bad input, and a quick end-to-end synthetic run (refinement must improve the initial estimate)."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from kirin_core.body import rotations as R_np
from kirin_core.body import torch_ops as T
from kirin_core.body.kinematics import forward_kinematics, skinning_transforms
from kirin_core.body.skinning import linear_blend_skinning
from kirin_core.errors import KirinError
from kirin_core.recon.camera import project, project_torch
from kirin_core.recon.inputs import VideoInputs, load_video_dir, save_video_dir, validate
from kirin_core.recon.keypoints import KEYPOINT_SETS, mapping_matrix
from kirin_core.recon.refine import BodyPoints, RefineConfig, projection_torch, smoothness_torch
from kirin_core.recon.translation import (PAPER_TRANSLATION, TranslationConfig, anchor_offsets, anchor_vertices,
                                         crop_depth_factor, gaussian_smooth, local_linear_smooth, scale_factor,
                                         scale_factor_model_depth, tracker_queries, tracker_translation)

RNG = np.random.default_rng(0)


@pytest.fixture(scope="module")
def model():
    from kirin_core.body.model import load_default_model
    return load_default_model()


# ---- torch twins --------------------------------------------------------------------------------------------------
def test_geodesic_symmetric_zero_and_pi():
    a = R_np.random_rotations((50,), RNG)
    b = R_np.random_rotations((50,), RNG)
    ta, tb = torch.tensor(a), torch.tensor(b)
    d_ab, d_ba = T.geodesic_angle(ta, tb), T.geodesic_angle(tb, ta)
    assert torch.allclose(d_ab, d_ba, atol=1e-12)
    assert np.allclose(d_ab.numpy(), R_np.geodesic_angle(a, b), atol=1e-12)
    assert torch.all(T.geodesic_angle(ta, ta) == 0)
    axis = RNG.normal(size=(20, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    half = torch.tensor(R_np.axis_angle_to_matrix(np.pi * axis)) @ ta[:20]
    assert torch.allclose(T.geodesic_angle(ta[:20], half), torch.full((20,), np.pi, dtype=torch.float64), atol=1e-7)
    # the eps variant used by the loss has finite gradients at equal rotations
    x = ta.clone().requires_grad_(True)
    (T.geodesic_angle(x, ta, 1e-12) ** 2).sum().backward()
    assert torch.all(torch.isfinite(x.grad))


def test_sixd_orthonormal_and_equal_to_numpy():
    r = RNG.normal(size=(200, 6))
    m = T.sixd_to_matrix(torch.tensor(r))
    eye = torch.eye(3, dtype=torch.float64).expand(200, 3, 3)
    assert torch.allclose(m.transpose(-1, -2) @ m, eye, atol=1e-12)
    assert torch.allclose(torch.linalg.det(m), torch.ones(200, dtype=torch.float64), atol=1e-12)
    assert np.allclose(m.numpy(), R_np.sixd_to_matrix(r), atol=1e-14)
    rot = R_np.random_rotations((30,), RNG)
    assert np.allclose(T.sixd_to_matrix(T.matrix_to_6d(torch.tensor(rot))).numpy(), rot, atol=1e-12)


def test_fk_and_lbs_equal_numpy(model):
    rot = R_np.random_rotations((4, 35), RNG, 0.6)
    rest = model.rest_joints(model.preset("cow"))
    tr = RNG.normal(size=(4, 3))
    g_np, p_np = forward_kinematics(rot, rest, tr)
    g_t, p_t = T.forward_kinematics(torch.tensor(rot), torch.tensor(rest), torch.tensor(tr))
    assert np.allclose(g_t.numpy(), g_np, atol=1e-13) and np.allclose(p_t.numpy(), p_np, atol=1e-13)
    st = skinning_transforms(g_np, p_np, rest)
    assert np.allclose(T.skinning_transforms(g_t, p_t, torch.tensor(rest)).numpy(), st, atol=1e-13)
    v = model.shaped_vertices(model.preset("cow"))[:300]
    w = model.weights[:300]
    out = T.linear_blend_skinning(torch.tensor(v), torch.tensor(w), torch.tensor(st)).numpy()
    assert np.allclose(out, linear_blend_skinning(v, w, st), atol=1e-12)


def test_body_points_torch_equals_numpy_and_full_mesh(model):
    bp = BodyPoints(model, "animer26")
    rot = R_np.random_rotations((3, 35), RNG, 0.4)
    beta = RNG.normal(size=model.num_shapes) * 0.5
    a = bp.numpy(rot, beta)
    b = bp.torch(torch.tensor(rot), torch.tensor(beta)).numpy()
    assert np.allclose(a, b, atol=1e-12)
    v, j = model.pose(rot, beta)
    _, kp = model.keypoint_positions(v)
    bank = np.concatenate([j, kp], axis=1)
    assert np.allclose(a, np.einsum("kb,tbc->tkc", mapping_matrix("animer26", model), bank), atol=1e-12)


def test_keypoint_sets_sizes(model):
    assert {k: len(v) for k, v in KEYPOINT_SETS.items()} == {"ap10k": 17, "animer26": 26, "kirin16": 16}
    for name in KEYPOINT_SETS:
        assert np.allclose(mapping_matrix(name, model).sum(1), 1.0)


# ---- camera, scale, losses ----------------------------------------------------------------------------------------
def test_projection_with_paper_intrinsics():
    # K = diag(1000, 1000, 1): a point at (0.1, -0.2, 4) projects 25 px right, 50 px up of the crop centre
    uv = project(np.array([0.1, -0.2, 4.0]), (256, 256))
    assert np.allclose(uv, [128 + 25.0, 128 - 50.0])
    pts = RNG.normal(size=(5, 7, 3)) + [0, 0, 6]
    assert np.allclose(project_torch(torch.tensor(pts), (320, 200)).numpy(), project(pts, (320, 200)))
    assert np.allclose(project(np.array([0.0, 0.0, 5.0]), (320, 200)), [160, 100])


def test_scale_formula():
    # s = s_smal / (½(c/fx + c/fy) · mean depth)
    s = scale_factor(1.2, crop_size=200.0, fx=800.0, fy=1000.0, depths=np.array([3.0, 5.0]))
    assert s == pytest.approx(1.2 / (0.5 * (200 / 800 + 200 / 1000) * 4.0))
    with pytest.raises(KirinError):
        scale_factor(1.0, 100.0, 900.0, 900.0, np.array([]))


def test_model_depth_scale_is_the_paper_formula_with_the_crop_window_at_model_depth():
    # s = ½(c/fx + c/fy)·mean Z / (½(c/fx + c/fy)·mean d): the paper's with s_smal = the window's width at depth Z
    Z, d = np.array([6.0, 6.4]), np.array([2.6, 2.8])
    s = scale_factor_model_depth(200.0, 800.0, 1000.0, Z, d)
    window = 0.5 * (200 / 800 + 200 / 1000) * Z.mean()
    assert s == pytest.approx(scale_factor(window, 200.0, 800.0, 1000.0, d)) == pytest.approx(Z.mean() / d.mean())
    with pytest.raises(KirinError):
        scale_factor_model_depth(200.0, 900.0, 900.0, np.array([1.0]), np.array([]))
    with pytest.raises(KirinError):
        scale_factor_model_depth(200.0, 900.0, 900.0, np.array([-1.0]), np.array([2.0]))
    # the crop camera's depth over the metric depth: f_crop · box / (f_video · crop pixels)
    assert crop_depth_factor(np.array([0, 0, 180.0, 180.0]), (256, 256), (900.0, 900.0)) == \
        pytest.approx(1000 * 180 / (900 * 256))
    with pytest.raises(KirinError, match="scale"):
        TranslationConfig(scale="crop")
    with pytest.raises(KirinError, match="anchor"):
        TranslationConfig(anchor="yes")


def test_local_linear_smoothing_keeps_a_moving_paths_ends():
    t = np.arange(40.0)
    line = np.stack([0.05 * t, -0.02 * t, np.full_like(t, 0.3)], -1)
    assert np.allclose(local_linear_smooth(line, 2.0), line, atol=1e-12)
    held = gaussian_smooth(line, 2.0)                          # edge-held: the ends pulled inwards
    assert held[0, 0] > 0.03 and held[-1, 0] < line[-1, 0] - 0.03
    noise = RNG.normal(size=(60, 3))                           # the interior is the Gaussian smoothing
    assert np.allclose(local_linear_smooth(noise, 2.0)[6:-6], gaussian_smooth(noise, 2.0)[6:-6], atol=1e-12)
    assert np.array_equal(local_linear_smooth(line[:2], 2.0), line[:2])


def test_anchors_and_offsets(model):
    beta = model.preset("dog")
    rest = model.rest_joints(beta)
    rot = R_np.random_rotations((6, 35), RNG, 0.15)
    rot[:, 1:] = rot[:1, 1:]                                   # a rigid body: only the root turns
    verts, _ = model.pose(rot, beta)
    from kirin_core.body.kinematics import forward_kinematics
    g_rot, g_pos = forward_kinematics(rot, rest)
    cam = np.array([0.0, 0.0, 8.0])
    uv = project(verts[0] + cam, (256, 256))
    front = np.flatnonzero(verts[0, :, 2] < np.percentile(verts[0, :, 2], 5))[:5]   # vertices nearest the camera
    a = anchor_vertices(uv[front], verts[0] + cam, model.faces, (256, 256), tol=0.03, max_px=3.0)
    assert np.all(a >= 0)
    assert np.all(np.linalg.norm(uv[a] - uv[front], axis=1) < 1.0)
    assert np.all(anchor_vertices(np.array([[-50.0, -50.0]]), verts[0] + cam, model.faces, (256, 256), 0.03, 3.0) < 0)
    # legs and torso vertices alike: for a rigid body the three modes agree with the true offset
    legs = [int(np.flatnonzero(np.argmax(model.weights, 1) == j)[0]) for j in (0, 9, 19, 16)]
    true = verts[:, legs] - g_pos[:, :1]
    for mode in ("articulated", "rigid", "hybrid"):
        assert np.allclose(anchor_offsets(mode, np.array(legs), verts, g_rot, g_pos, model.weights), true, atol=1e-9)


def test_root_path_without_anchors_falls_back_to_the_papers_variant(model):
    from kirin_core.recon.translation import root_path
    T_ = 4
    beta = model.preset("dog")
    rot = np.broadcast_to(np.eye(3), (T_, 35, 3, 3)).copy()
    tracks = np.tile(np.array([0.1, 0.0, 3.0]), (1, T_, 1)) + np.arange(T_)[None, :, None] * [0.05, 0, 0]
    info = {"body_tracks": tracks, "body_uv0_crop": np.array([[-500.0, -500.0]]), "depths0": [3.0]}
    t_tr = tracks.mean(0)
    box = np.array([0, 0, 180.0, 180.0])
    path = root_path(t_tr, info, model, rot, beta, np.array([0, 0, 8.0]), (256, 256), box, (900.0, 900.0),
                     np.eye(3), rot[:, 0], 20.0)
    assert info["anchored_points"] == 0 and info["anchor"] == "none" and info["scale_method"] == "paper"
    assert "anchor_fallback" in info and "scale_fallback" in info
    assert np.allclose(path, info["scale_paper"] * t_tr)


def test_projection_loss_normalised_and_smoothness_orders():
    pred = torch.zeros(2, 3, 2, dtype=torch.float64)
    tgt = torch.ones(2, 3, 2, dtype=torch.float64)
    w = torch.tensor([[1.0, 0.0, 1.0], [0.5, 0.5, 0.0]], dtype=torch.float64)
    # frame 1: (2 + 2)/(2 + ε); frame 2: (1 + 1)/(1 + ε)
    assert float(projection_torch(pred, tgt, w)) == pytest.approx(4 / (2 + 1e-6) + 2 / (1 + 1e-6))
    one = torch.eye(3, dtype=torch.float64).expand(1, 35, 3, 3)
    assert float(smoothness_torch(one)) == 0.0                          # T = 1: no terms
    turn = torch.tensor(R_np.axis_angle_to_matrix(np.array([0, 0, 0.1])))
    two = torch.stack([torch.eye(3, dtype=torch.float64), turn])[:, None].expand(2, 35, 3, 3)
    assert float(smoothness_torch(two)) == pytest.approx(35 * 0.01, rel=1e-6)   # first order only
    # constant angular velocity: the second-order term vanishes
    three = torch.stack([torch.eye(3, dtype=torch.float64), turn, turn @ turn])[:, None].expand(3, 35, 3, 3)
    assert float(smoothness_torch(three)) == pytest.approx(2 * 35 * 0.01, rel=1e-6)


# ---- bad input ----------------------------------------------------------------------------------------------------
def _inputs(T_=3, K=17, size=64):
    rot = np.broadcast_to(np.eye(3), (T_, 35, 3, 3)).copy()
    kp = np.concatenate([RNG.uniform(10, 50, (T_, K, 2)), np.ones((T_, K, 1))], -1)
    return VideoInputs(betas=np.zeros((T_, 5)), poses=rot, cam_t=np.tile([0, 0, 8.0], (T_, 1)), keypoints=kp,
                       masks=np.ones((T_, size, size), bool), crop_size=(size, size))


def test_bad_inputs_one_sentence(model):
    S = model.num_shapes
    validate(_inputs(), S)
    bad = _inputs(K=16)
    with pytest.raises(KirinError, match="17"):
        validate(bad, S)
    bad = _inputs()
    bad.keypoints[1, 2, 0] = np.nan
    with pytest.raises(KirinError, match="NaN"):
        validate(bad, S)
    bad = _inputs()
    bad.masks = np.ones((3, 32, 32), bool)
    with pytest.raises(KirinError, match="resolution"):
        validate(bad, S)
    bad = _inputs()
    bad.masks = np.ones((2, 64, 64), bool)
    with pytest.raises(KirinError, match="missing"):
        validate(bad, S)
    bad = _inputs()
    bad.keypoints = bad.keypoints[:2]
    with pytest.raises(KirinError, match="missing"):
        validate(bad, S)


def test_missing_mask_png(tmp_path, model):
    inp = _inputs()
    inp.keypoint_set = "ap10k"
    d = save_video_dir(inp, tmp_path / "v")
    (d / "masks" / "000001.png").unlink()
    with pytest.raises(KirinError, match="frame 1 is missing"):
        load_video_dir(d, model.num_shapes)


def test_no_tracked_point_in_mask_falls_back():
    mask = np.zeros((64, 64), bool)
    mask[20:40, 20:40] = True
    pts = np.zeros((4, 5, 3))
    pts[..., 2] = 5.0
    pts[:, :, 0] = np.array([-2.0, -1.9, 2.0, 1.9])[:, None]      # all far off the animal
    t, info = tracker_translation(pts, np.ones((4, 5), bool), mask, np.array([0, 0, 64, 64.0]), (100.0, 100.0),
                                  (32.0, 32.0), 20.0)
    assert t is None and "inside the animal mask" in info["fallback"] and "tracker_queries" in info["fallback"]


# A small animal in a 960×540 frame whose mask holds no node of the 10×10 grid (nodes at x = 48 + 96 i,
# y = 27 + 54 j): original pixels x 440–520, y 250–290, seen through a 160 px crop box at 64² (0.4 crop px / px).
_FRAME, _BOX = (960, 540), np.array([400.0, 200.0, 160.0, 160.0])


def _small_mask():
    mask = np.zeros((64, 64), bool)
    mask[20:36, 16:48] = True
    return mask


def _tracks_at(uv, moving, T_=6, depth=5.0):
    """Static tracks at pixels uv (n, 2) at a depth, the ``moving`` ones going +x by 0.01 per frame."""
    n = len(uv)
    pts = np.zeros((n, T_, 3))
    pts[..., 0] = ((uv[:, 0] - 480.0) * depth / 900.0)[:, None] + np.where(moving, 0.01, 0.0)[:, None] * np.arange(T_)
    pts[..., 1] = ((uv[:, 1] - 270.0) * depth / 900.0)[:, None]
    pts[..., 2] = depth
    p2d = np.broadcast_to(uv[:, None], (n, T_, 2)).copy()
    return pts, np.ones((n, T_), bool), p2d


def test_tracker_queries_keep_the_grid_and_add_points_inside_a_small_mask():
    from kirin_core.recon.translation import MIN_BODY_POINTS, grid_queries, on_body
    mask = _small_mask()
    grid = grid_queries(*_FRAME)
    assert not on_body(grid, mask, _BOX).any()                    # the paper's grid misses the animal
    q, info = tracker_queries(_FRAME, mask, _BOX)
    assert info["queries"] == "grid+mask_box" and info["grid_nodes_on_animal"] == 0
    assert np.array_equal(q[:100], grid)                          # the grid stays whole (ground tracks)
    extra = q[100:]
    assert len(extra) == info["mask_box_points"] >= MIN_BODY_POINTS and on_body(extra, mask, _BOX).all()
    # a large animal: the grid alone
    big = np.zeros((64, 64), bool)
    big[2:62, 2:62] = True
    q2, info2 = tracker_queries(_FRAME, big, _BOX)
    assert info2 == {"queries": "grid", "grid_nodes_on_animal": 6} and np.array_equal(q2, grid)
    # a thin ring that a 10 × 10 grid over its box misses: the box grid is densified until it has enough points
    yy, xx = np.mgrid[:64, :64]
    ring = np.abs(np.hypot(xx - 31.7, yy - 32.3) - 25) < 1.5
    q3, info3 = tracker_queries(_FRAME, ring, _BOX)
    assert info3["mask_box_grid"] == 20 and info3["mask_box_points"] >= MIN_BODY_POINTS
    assert on_body(q3[100:], ring, _BOX).all()


def test_tracker_translation_selects_among_the_given_tracks_and_says_which_path():
    mask = _small_mask()
    q, _ = tracker_queries(_FRAME, mask, _BOX)
    body = np.zeros(len(q), bool)
    body[100:] = True
    pts, vis, p2d = _tracks_at(q, body)
    args = (mask, _BOX, (900.0, 900.0), (480.0, 270.0), 20.0)
    # tracks from the plain grid: nothing on the animal, no translation, and the report names the fix
    t, info = tracker_translation(pts[:100], vis[:100], *args, points_2d=p2d[:100], frame_size=_FRAME)
    assert t is None and "tracker_queries" in info["fallback"] and info["body_queries"] == "grid (too few)"
    # tracks from tracker_queries: the mask-box points are the body, the path is reported
    t, info = tracker_translation(pts, vis, *args, points_2d=p2d, frame_size=_FRAME)
    assert info["body_points"] == list(range(100, len(q))) and info["body_selection"] == "eroded mask"
    assert info["body_queries"] == "denser" and info["grid_nodes_on_animal"] == 0
    assert "10×10 query grid has 0 points" in info["queries_note"] and "few_body_points" not in info
    assert np.allclose(np.diff(t[:, 0]), 0.01, atol=1e-9)         # the body's motion, no drift taken off
    # without the frame size the path is unknown but the selection is the same
    _, info_u = tracker_translation(pts, vis, *args, points_2d=p2d)
    assert info_u["body_queries"] == "unknown" and info_u["body_points"] == info["body_points"]
    # fewer than MIN_BODY_POINTS: used, with a warning
    keep = np.r_[np.arange(100), 100, 101]
    t, info = tracker_translation(pts[keep], vis[keep], *args, points_2d=p2d[keep], frame_size=_FRAME)
    assert t is not None and info["body_point_count"] == 2 and "only 2 tracked points" in info["few_body_points"]
    # only boundary points (inside the mask, outside its one-pixel erosion): the un-eroded mask is used
    edge_crop = np.stack([np.arange(17, 47, 4) + 0.5, np.full(8, 20.5)], -1)       # the mask's top row
    edge = _BOX[:2] + edge_crop / 0.4
    pts_e, vis_e, p2d_e = _tracks_at(np.concatenate([q[:100], edge]), np.r_[np.zeros(100, bool), np.ones(8, bool)])
    t, info = tracker_translation(pts_e, vis_e, *args, points_2d=p2d_e, frame_size=_FRAME)
    assert info["body_selection"] == "mask" and info["eroded_mask_points"] == 0 and info["body_point_count"] == 8
    assert "inside the mask itself" in info["selection_note"]


def _cat_scene(model, seed, old_shape=False, seconds=5.0):
    """The synthetic benchmark's cat scene; ``old_shape``: with the absolute shape offset make_scene drew before
    shape_offset (preset + 0.3 · N(0, 1)), i.e. the scenes of the bug report (seeds 11 and 14)."""
    from kirin_core.recon.synthetic import make_scene
    beta = None
    if old_shape:
        beta = model.preset("cat") + 0.3 * np.random.default_rng([seed, 11]).normal(0, 1.0, model.num_shapes)
    return make_scene(seed, seconds=seconds, category="cat", model=model, beta=beta)


@pytest.mark.parametrize("seed,old_shape", [(11, True), (14, True), (11, False), (14, False)])
def test_small_cat_scenes_get_a_global_translation(model, seed, old_shape):
    """The cat scenes 11 and 14: the paper's 10×10 grid puts no tracked point inside the eroded mask (as reported:
    the clip got no translation; now at most one on the mask's edge, with a warning), the fallback queries put
    20–45 there, and with the true pose the root path is within 1 % of its length (0.2–0.5 % measured)."""
    import dataclasses
    from kirin_core.recon.bench import translation_error
    from kirin_core.recon.pipeline import _principal, reconstruct
    from kirin_core.recon.translation import MIN_BODY_POINTS
    inp, truth = _cat_scene(model, seed, old_shape)
    q = truth["track_queries"]
    assert q["queries"] == "grid+mask_box" and q["grid_nodes_on_animal"] < MIN_BODY_POINTS
    grid_only = truth["track_query"] < 100
    t, info = tracker_translation(inp.tracks[grid_only], inp.track_visibility[grid_only], inp.masks[0],
                                  inp.crop_boxes[0], inp.focal, _principal(inp), inp.fps, frame_size=inp.frame_size)
    assert t is None or info["body_point_count"] < MIN_BODY_POINTS    # (seed 11: one point on the mask's edge)
    inp = dataclasses.replace(inp, poses=truth["rotmats_cam"],
                              betas=np.broadcast_to(truth["beta"], inp.betas.shape).copy())
    clip, rep = reconstruct(inp, model, RefineConfig(epochs=0))
    tr = rep["translation"]
    assert tr["body_queries"] == "denser" and tr["body_point_count"] >= MIN_BODY_POINTS
    assert tr["anchor"] == "hybrid" and tr["scale_method"] == "model_depth"
    assert any("denser queries" in w for w in rep["warnings"]) and not any("no global" in w for w in rep["warnings"])
    te = translation_error(clip, truth["clip"])
    assert te["mean_pct"] < 1.0 and te["end_pct"] < 1.0


@pytest.mark.slow
@pytest.mark.parametrize("seed", [11, 14])
def test_small_cat_scenes_refined_translation_within_5_percent(model, seed):
    """The reported cat scenes refined as the paper does (20 × 50 Adam steps, ~20–30 s each): mean and end-point
    error of the root path within 5 % of its length (measured 0.9 / 1.5 % and 1.9 / 3.5 %; before the fallback no
    translation at all, 44 / 94 % and 44 / 90 %)."""
    from kirin_core.recon.bench import translation_error
    from kirin_core.recon.pipeline import reconstruct
    inp, truth = _cat_scene(model, seed, old_shape=True)
    clip, rep = reconstruct(inp, model, RefineConfig())
    assert rep["translation"]["body_queries"] == "denser"
    te = translation_error(clip, truth["clip"])
    assert te["mean_pct"] <= 5.0 and te["end_pct"] <= 5.0


def test_scene_shapes_stand_and_keep_large_animals_as_before(model):
    """make_scene(2, category="cat") failed in the synthesiser ("no legs standing below…"): its absolute shape
    offset put the cat's shoulders below its paws. shape_offset scales the offset by body length for small animals
    (dogs and larger: unchanged, bit for bit) and the scene builds."""
    from kirin_core.body.legs import LEG_CHAIN_INDEX
    from kirin_core.data.synth.morphology import morphology
    from kirin_core.recon.synthetic import SHAPE_NOISE, make_scene, shape_offset
    old = model.preset("cat") + SHAPE_NOISE * np.random.default_rng([2, 11]).normal(0, 1.0, model.num_shapes)
    with pytest.raises(KirinError, match="does not stand"):
        morphology(model.rest_joints(old))
    inp, truth = make_scene(2, seconds=0.5, category="cat", model=model)
    assert inp.num_frames == 11
    for name in ("dog", "horse"):
        z = np.random.default_rng(5).normal(0, 1.0, model.num_shapes)
        assert np.array_equal(shape_offset(model, model.preset(name), z), model.preset(name) + SHAPE_NOISE * z)
    for name in ("cat", "rabbit", "racoon"):
        for seed in range(30):
            z = np.random.default_rng([seed, 11]).normal(0, 1.0, model.num_shapes)
            r = model.rest_joints(shape_offset(model, model.preset(name), z))
            assert np.all(r[LEG_CHAIN_INDEX[:, 0], 2] > r[LEG_CHAIN_INDEX[:, 3], 2]), (name, seed)


# ---- end to end (quick) -------------------------------------------------------------------------------------------
def test_quick_synthetic_refinement_improves(model, tmp_path):
    from kirin_core.recon.bench import translation_error
    from kirin_core.recon.metrics import evaluate
    from kirin_core.recon.pipeline import reconstruct
    from kirin_core.recon.synthetic import make_scene
    inp, truth = make_scene(3, seconds=1.0, model=model)
    d = save_video_dir(inp, tmp_path / "video")
    inp2 = load_video_dir(d, model.num_shapes)
    clip, rep = reconstruct(inp2, model, RefineConfig(epochs=20, iters_per_epoch=6))
    assert np.all(np.isfinite(clip.rotations)) and clip.num_frames == inp.num_frames
    res = rep["_refined"]
    pts = BodyPoints(model, inp.keypoint_set)
    vis = np.ones(truth["kp2d"].shape[:2], bool)
    args = (inp.cam_t, inp.crop_size, truth["kp2d"], vis, None, None, truth["rotmats_cam"], truth["beta"])
    ini = evaluate(model, pts, inp2.poses, inp2.betas, *args)
    ref = evaluate(model, pts, res.rotmats, res.beta, *args)
    assert ref["PCK@0.05"] > 1.3 * ini["PCK@0.05"]
    assert ref["MPJVE"] < 0.7 * ini["MPJVE"]
    assert ref["MPJPE%"] < ini["MPJPE%"]
    assert rep["loss"][-1] < rep["loss"][0]
    assert np.isfinite(translation_error(clip, truth["clip"])["mean_pct"])


def test_global_translation_anchored_points_true_pose(model):
    """The translation module alone (the true pose, no refinement): on the default horse scene with the tracker
    queried on the paper's plain 10×10 grid the tracked points' mean (the paper) leaves the root's path by ~10 % of
    its length at the end point — the 1–3 body points the grid leaves are up to ~1.2 m from the root and turn with
    the animal — while the anchored points follow it within 2 % (they are used, with a warning; a thigh point is
    carried rigidly with the hip, which drifts a little: 0.8 % mean, 1.6 % end on the current template)."""
    import dataclasses
    from kirin_core.recon.bench import translation_error
    from kirin_core.recon.pipeline import reconstruct
    from kirin_core.recon.synthetic import TRACK_SCALE, make_scene
    inp, truth = make_scene(1, seconds=5.0, category="horse", model=model, queries="grid")
    inp = dataclasses.replace(inp, poses=truth["rotmats_cam"],
                              betas=np.broadcast_to(truth["beta"], inp.betas.shape).copy())
    clip, rep = reconstruct(inp, model, RefineConfig(epochs=0))
    te = translation_error(clip, truth["clip"])
    assert te["mean_pct"] < 2.0 and te["end_pct"] < 2.0
    assert rep["translation"]["scale"] * TRACK_SCALE == pytest.approx(1.0, abs=0.01)
    clip_p, _ = reconstruct(inp, model, RefineConfig(epochs=0), translation=PAPER_TRANSLATION,
                            refined=rep["_refined"])
    assert translation_error(clip_p, truth["clip"])["end_pct"] > 5.0


def test_global_translation_within_5_percent_of_path_length(model):
    """Refined end to end on a small synthetic scene (2 s, quick refinement): both the mean and the end-point error of
    the root path are within 5 % of the path length (the issue's bound), and the scale is within 3 % of the truth."""
    from kirin_core.recon.bench import translation_error
    from kirin_core.recon.pipeline import reconstruct
    from kirin_core.recon.synthetic import TRACK_SCALE, make_scene
    inp, truth = make_scene(1, seconds=2.0, category="horse", model=model)
    clip, rep = reconstruct(inp, model, RefineConfig(epochs=20, iters_per_epoch=5))
    tr = rep["translation"]
    assert tr["anchor"] == "hybrid" and tr["scale_method"] == "model_depth" and tr["anchored_points"] >= 1
    assert tr["scale"] * TRACK_SCALE == pytest.approx(1.0, abs=0.03)
    te = translation_error(clip, truth["clip"])
    assert te["mean_pct"] <= 5.0 and te["end_pct"] <= 5.0
    clip_p, _ = reconstruct(inp, model, translation=PAPER_TRANSLATION, refined=rep["_refined"])
    assert translation_error(clip_p, truth["clip"])["end_pct"] > te["end_pct"]


def test_short_videos_length_1_and_2(model):
    from kirin_core.recon.pipeline import reconstruct
    for n in (1, 2):
        inp = _inputs(T_=n, size=256)
        inp.masks[:] = True
        inp.keypoint_set = "ap10k"
        validate(inp, model.num_shapes)
        clip, rep = reconstruct(inp, model, RefineConfig(epochs=2, iters_per_epoch=2))
        assert clip.num_frames == n and np.all(np.isfinite(clip.rotations))
        assert rep["warnings"]                                  # no tracks: in-place fallback, reported


def test_recon_dataset_resumes_and_skips_failures(model, tmp_path):
    from kirin_core.recon.commands import build_dataset
    from kirin_core.recon.synthetic import make_scene
    inp, _ = make_scene(5, seconds=0.6, model=model)
    inp.name = "good"
    good = save_video_dir(inp, tmp_path / "good")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "meta.json").write_text(json.dumps({"format": "kirin-recon-video", "version": 1, "name": "bad"}))
    caps = {"good": ["a dog walks"] * 6}
    cfg = RefineConfig(epochs=1, iters_per_epoch=2)
    s1 = build_dataset([good, bad], caps, tmp_path / "ds", model, cfg, progress=False, test_fraction=0.0)
    assert s1["new"] == 1 and s1["failed"] == 1 and (tmp_path / "ds" / "stats.npz").is_file()
    s2 = build_dataset([good, bad], caps, tmp_path / "ds", model, cfg, progress=False, test_fraction=0.0)
    assert s2["new"] == 0 and s2["clips"] == 1
    from kirin_core.data.dataset import read_index
    e = read_index(tmp_path / "ds")[0]
    assert e["captions"] == caps["good"] and e["file"].startswith("clips/")
    # A folder holding another dataset, or anything else, is refused before a video is read (nothing written).
    other = tmp_path / "other"
    other.mkdir()
    (other / "dataset.json").write_text(json.dumps({"format": "kirin-dataset", "seed": 3, "clips": 10}))
    with pytest.raises(KirinError, match="already holds a different dataset"):
        build_dataset([good], caps, other, model, cfg, progress=False)
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "notes.txt").write_text("mine")
    with pytest.raises(KirinError, match="not empty and holds no Kirin dataset"):
        build_dataset([good], caps, tmp_path / "junk", model, cfg, progress=False)
    assert sorted(p.name for p in other.iterdir()) == ["dataset.json"]
    assert sorted(p.name for p in (tmp_path / "junk").iterdir()) == ["notes.txt"]
