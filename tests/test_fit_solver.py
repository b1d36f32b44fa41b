"""The fit's solver (issue 18 §5, kirin_core/rig/fit_solver.py): the parameter-major analytic Jacobian against central
differences of the posed template, for the rest pose and with the bind pose free; the batched orientation ranking
against one Chamfer evaluation per hypothesis."""
from __future__ import annotations

import numpy as np
import pytest

from kirin_core.body.rotations import axis_angle_to_matrix
from kirin_core.body.skeleton import NUM_JOINTS
from kirin_core.rig import fit, fit_solver


@pytest.fixture(scope="module")
def model():
    from kirin_core.body.model import default_model_path, load_default_model
    if not default_model_path().exists():
        pytest.skip("the shipped template is not built")
    return load_default_model()


def _posed(prob, beta, rot, s, R):
    x, *_ = prob.pose(beta, rot)
    return s * x @ R.T


@pytest.mark.parametrize("free_pose", [False, True])
def test_jacobian_matches_central_differences(model, free_pose):
    prob = fit_solver._Problem(model, fit.FitConfig(n_template=150))
    rng = np.random.default_rng(4)
    beta = rng.normal(size=prob.S) * 0.5
    rot = np.broadcast_to(np.eye(3), (NUM_JOINTS, 3, 3)).copy()
    if free_pose:                                   # a bent bind pose: every block of the Jacobian is exercised
        rot[prob.pose_joints] = axis_angle_to_matrix(rng.normal(size=(len(prob.pose_joints), 3)) * 0.3)
    s, R = 1.7, axis_angle_to_matrix(np.array([0.3, -1.1, 0.5]))
    xa, J, g_rot = fit_solver._jacobian(prob, beta, rot, s, R, free_pose)
    np.testing.assert_allclose(xa, _posed(prob, beta, rot, s, R), atol=1e-12)
    S, eps = prob.S, 1e-6
    assert J.shape == (7 + S + (3 * len(prob.pose_joints) if free_pose else 0), 3, len(prob.idx))

    def moved(k, h):
        if k == 0:
            return _posed(prob, beta, rot, s * np.exp(h), R)
        if k < 4:
            return _posed(prob, beta, rot, s, axis_angle_to_matrix(h * np.eye(3)[k - 1]) @ R)
        if k < 7:
            return _posed(prob, beta, rot, s, R) + h * np.eye(3)[k - 4]
        if k < 7 + S:
            return _posed(prob, beta + h * np.eye(S)[k - 7], rot, s, R)
        delta = np.zeros(3 * len(prob.pose_joints))
        delta[k - 7 - S] = h
        return _posed(prob, beta, fit_solver._apply_pose_update(rot, g_rot, prob.pose_joints, delta.reshape(-1, 3)),
                      s, R)

    for k in range(J.shape[0]):
        numeric = (moved(k, eps) - moved(k, -eps)) / (2 * eps)
        np.testing.assert_allclose(J[k].T, numeric, atol=2e-6 * max(1.0, np.abs(numeric).max()), err_msg=f"column {k}")


def test_batched_ranking_equals_one_chamfer_per_orientation(model):
    cfg = fit.FitConfig(n_template=300)
    prob = fit_solver._Problem(model, cfg)
    rng = np.random.default_rng(5)
    pts = model.shaped_vertices("horse")[rng.choice(model.num_vertices, 500, replace=False)]
    pts = pts @ axis_angle_to_matrix(np.array([0.4, 0.2, 2.0])).T * 3.0 + np.array([1.0, -2.0, 0.5])
    tree = fit_solver.point_tree(pts, once=True)
    hyps = fit.orientation_hypotheses(pts)
    rest = np.broadcast_to(np.eye(3), (NUM_JOINTS, 3, 3)).copy()
    one_by_one = []
    for R0 in hyps:
        s0, _, t0 = fit_solver._moment_similarity(prob, np.zeros(prob.S), rest, R0, pts)
        d_tx, _, d_xt, _ = fit_solver._chamfer(s0 * prob.v0 @ R0.T + t0, pts, tree)
        one_by_one.append((d_tx ** 2).mean() + (d_xt ** 2).mean())
    batched = fit._rank_orientations(prob, prob.v0, rest, hyps, pts, tree)
    np.testing.assert_allclose(batched, one_by_one, rtol=1e-9)
    assert list(np.argsort(batched)) == list(np.argsort(one_by_one))


def test_part_chamfer_matches_each_part_within_itself():
    """Two parts that touch: nearest neighbours by part never cross to the other part; a part one side lacks is
    matched to everything."""
    from kirin_core.rig.fit_solver import _chamfer, point_tree
    rng = np.random.default_rng(4)
    a = rng.normal(size=(200, 3)) * 0.1
    b = a + [0.02, 0.0, 0.0]                              # part 2 lies 2 cm from part 1, nearer than its own points
    target = np.r_[a + [0.021, 0, 0], b - [0.021, 0, 0]]  # the target's parts swapped in space
    t_regions = np.r_[np.full(200, 1), np.full(200, 2)]
    xa = np.r_[a, b, rng.normal(size=(20, 3))]
    x_regions = np.r_[np.full(200, 1), np.full(200, 2), np.full(20, 5)]
    d_tx, nn_t, d_xt, nn_x = _chamfer(xa, target, None, (x_regions, t_regions))
    assert (t_regions[nn_t[:400]] == x_regions[:400]).all()
    assert (x_regions[nn_x] == t_regions).all()
    # part 5 has no counterpart: matched to the whole target, as without parts
    d_plain, nn_plain = point_tree(target).query(xa[400:])
    np.testing.assert_array_equal(nn_t[400:], nn_plain)
    # without parts the swapped target is matched across
    _, nn_t0, _, _ = _chamfer(xa, target, point_tree(target, once=True))
    assert (t_regions[nn_t0[:400]] != x_regions[:400]).mean() > 0.5


def test_normal_matching_pairs_surfaces_that_face_alike(model):
    """A template point on a wall next to a floor: the nearest point is on the floor, the normal-aware match is on
    the wall (whichever way the target's normals point); the posed normals of the rest template are its own."""
    from kirin_core.rig.fit_solver import _normal_chamfer, _Problem
    from kirin_core.rig.mesh_io import vertex_normals
    g = np.arange(-10, 11) * 0.02
    floor = np.stack(np.meshgrid(g, g, [0.0]), -1).reshape(-1, 3) + [0.3, 0.0, 0.0]     # z = 0, normal ±z
    wall = np.stack(np.meshgrid([0.3], g, g + 0.2), -1).reshape(-1, 3)                  # x = 0.3, normal ±x
    target = np.r_[floor, wall]
    n_floor = len(floor)
    normals = np.r_[np.tile([0.0, 0.0, 1.0], (n_floor, 1)), np.tile([-1.0, 0.0, 0.0], (len(wall), 1))]  # flipped
    prob = _Problem(model, fit.FitConfig(n_template=200))
    prob.match_normals(target, normals, weight=0.2)
    xa = np.array([[0.33, 0.0, 0.01]])                                           # 3 cm off the wall, 1 cm above floor
    xn = np.array([[1.0, 0.0, 0.0]])
    _, nn_t, _, _ = _normal_chamfer(xa, xn, len(target), prob.normal_match)
    assert nn_t[0] >= n_floor                                                    # a wall point
    _, nn_plain = fit_solver.point_tree(target).query(xa)
    assert nn_plain[0] < n_floor                                                 # nearest: the floor
    rest = np.broadcast_to(np.eye(3), (NUM_JOINTS, 3, 3))
    n0 = vertex_normals(model.v_template, model.faces)[prob.idx]
    np.testing.assert_allclose(prob.posed_normals(rest, np.eye(3)), n0, atol=1e-9)
    turn = axis_angle_to_matrix(np.array([0.0, 0.0, 0.7]))
    np.testing.assert_allclose(prob.posed_normals(rest, turn), n0 @ turn.T, atol=1e-9)


def test_fit_with_normals_rigs_a_held_out_animal_within_bound():
    """The husky rigged with a template built without it, through rig_mesh (which passes the surface normals):
    oriented right and its joints within the held-out bound, the match by normals on or off."""
    from kirin_core.body.model import body_length
    from kirin_core.data import quaternius as qz
    from kirin_core.data.template import build
    from kirin_core.rig.autorig import rig_mesh
    from kirin_core.rig.mesh_io import check_mesh
    model, _ = build(log=lambda m: None, species=tuple(s for s in qz.SPECIES if s != "husky"))
    a = qz.load_asset("husky")
    mesh = check_mesh(a.vertices, a.faces, "husky")
    err = {}
    for w in (0.0, 0.1):
        r = rig_mesh(mesh, model, fit_config=fit.FitConfig(w_normal=w))
        err[w] = float(np.linalg.norm(r.fit.joints - a.joints, axis=1).mean() / body_length(a.joints))
        assert r.fit.confidence > 0.5
    assert err[0.1] < 0.045 and err[0.0] < 0.045


def test_an_unknown_normal_stage_is_refused(model):
    """A misspelt FitConfig.normal_stages is one error, not silently the pose-free matching."""
    with pytest.raises(ValueError, match="normal_stages"):
        fit.fit_template(model, np.random.default_rng(0).normal(size=(300, 3)), fit.FitConfig(normal_stages="polsh"))
