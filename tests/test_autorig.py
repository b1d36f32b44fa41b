"""Auto-rig on synthetic ground truth: a posed, re-oriented, rescaled toy model is fitted, skinned and animated."""
import numpy as np
import pytest

from kirin_core.body.model import body_length
from kirin_core.body.rotations import axis_angle_to_matrix
from kirin_core.rig.autorig import retarget_scale, rig_mesh
from kirin_core.rig.fit import axis_rotations
from kirin_core.rig.mesh_io import check_mesh

LIMB_JOINTS = [7, 8, 9, 11, 12, 13, 17, 18, 19, 21, 22, 23, 15, 16, 25]


def _random_pose(rng, scale):
    rot = np.broadcast_to(np.eye(3), (35, 3, 3)).copy()
    for j in LIMB_JOINTS:
        rot[j] = axis_angle_to_matrix(rng.normal(size=3) * scale)
    return rot


@pytest.fixture(scope="module")
def rigged_case():
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).parent))
    from toy_model import make_toy_model

    model = make_toy_model()
    rng = np.random.default_rng(7)
    beta = rng.normal(size=model.num_shapes) * 0.6
    bind = _random_pose(rng, 0.12)
    verts, joints = model.pose(bind, beta)
    A = axis_rotations()[5] @ axis_angle_to_matrix(np.array([0.0, 0.0, 0.7]))
    s, t = 2.5, np.array([3.0, -1.0, 0.5])
    mesh = check_mesh(s * verts @ A.T + t, model.faces, "synthetic")
    rig = rig_mesh(mesh, model)
    return model, beta, bind, A, s, t, joints, rig


def test_fit_recovers_joints_and_orientation(rigged_case):
    model, beta, bind, A, s, t, joints, rig = rigged_case
    true_joints = s * joints @ A.T + t
    err = np.linalg.norm(rig.fit.joints - true_joints, axis=1).mean() / body_length(true_joints)
    assert err < 0.02
    assert np.abs(rig.fit.rotation - A).max() < 0.1
    assert rig.fit.residual < 0.02 and rig.fit.confidence > 0.9 and not rig.warnings
    np.testing.assert_allclose(rig.weights.sum(1), 1.0, atol=1e-5)
    assert ((rig.weights > 0).sum(1) <= 4).all()
    canon = rig.canonical_vertices()
    assert abs(canon[:, 2].min()) < 1e-9
    # Facing −Y: the nose (Mouth side) is at the most negative y.
    nose = canon[np.argmin(canon[:, 1])]
    assert nose[2] > 0.3 * canon[:, 2].max()


def test_animation_follows_ground_truth(rigged_case):
    model, beta, bind, A, s, t, joints, rig = rigged_case
    rng = np.random.default_rng(3)
    motion = np.stack([_random_pose(rng, 0.3) for _ in range(3)])
    # Ground truth: the same model posed by the motion, placed like the asset.
    gt, gt_joints = model.pose(motion, beta)
    gt = s * gt @ A.T + t
    got = rig.animate(motion, np.broadcast_to(rig.bind_translation, (3, 3)))    # the root where the mesh's is
    bl = body_length(s * joints @ A.T + t)
    err = np.linalg.norm(got - gt, axis=-1).mean() / bl
    assert err < 0.03, err
    # The bind pose itself reproduces the asset (animate with θ_bind, the root at the bind root).
    back = rig.animate(rig.bind_rotmats[None], rig.bind_translation[None])[0]
    assert np.abs(back - rig.vertices).max() / bl < 1e-9


def test_retarget_scale_is_leg_length_ratio(toy_model):
    j = toy_model.rest_joints()
    assert retarget_scale(2.0 * j, j) == pytest.approx(2.0)


def test_bind_relative_identity_is_the_bind_pose(rigged_case):
    *_, joints, rig = rigged_case
    ident = np.broadcast_to(np.eye(3), (2, 35, 3, 3))
    theta = rig.from_bind_relative(ident)
    np.testing.assert_allclose(theta, np.broadcast_to(rig.bind_rotmats, theta.shape), atol=1e-12)
    back = rig.animate(theta, np.broadcast_to(rig.bind_translation, (2, 3)))
    assert np.abs(back - rig.vertices).max() < 1e-9 * rig.fit.body_length


def test_non_quadrupeds_get_a_warning_not_a_silent_rig():
    import trimesh
    from kirin_core.body.model import default_model_path, load_default_model
    if not default_model_path().exists():
        pytest.skip("template not built")
    model = load_default_model()
    for shape in (trimesh.creation.icosphere(3), trimesh.creation.box((1.8, 4.5, 1.4))):
        rig = rig_mesh(check_mesh(shape.vertices, shape.faces, "shape"), model)
        assert any("does not look like a quadruped" in w for w in rig.warnings)
        assert rig.fit.confidence < 0.5
    v = model.shaped_vertices("wolf")
    rig = rig_mesh(check_mesh(v, model.faces, "wolf"), model)
    assert not rig.warnings and rig.fit.confidence > 0.9
