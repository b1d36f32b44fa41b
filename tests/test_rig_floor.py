"""The floor stays the floor (issue 18 §4): an auto-rigged asset animated by a 10-second walk, trot and gallop keeps
its lowest paw on the floor it stood on (within 1 % of its height), whatever tilt the fit came out with, and the
placement carries no tilt (only the asset's own up axis)."""
import numpy as np
import pytest

from kirin_core.body.model import load_default_model
from kirin_core.body.rotations import axis_angle_to_matrix
from kirin_core.data.synth.engine import synthesize
from kirin_core.data.synth.program import Segment
from kirin_core.motion.retarget import clip_onto_skeleton
from kirin_core.rig.autorig import asset_up, rig_mesh
from kirin_core.rig.mesh_io import check_mesh

GAITS = (("walk", "dog"), ("trot", "dog"), ("rotary_gallop", "dog"))


@pytest.fixture(scope="module")
def model():
    return load_default_model()


def _lowest_heights(rig, model, up: np.ndarray, seconds: float = 10.0) -> dict[str, tuple[np.ndarray, float]]:
    """Per gait: (frames,) the lowest mesh point's height along ``up`` over the animation (every other frame), and
    how far the motion itself takes the fitted template's own soles under its floor (relative to its height: the
    synthesiser's gallop dips a paw ~0.5 %, which is the motion's doing, not the rig's)."""
    out = {}
    tmpl = model.shaped_vertices(rig.beta)
    for gait, category in GAITS:
        clip = synthesize([Segment(gait, seconds, speed=0.5)], model.rest_joints(rig.beta), category=category,
                          seed=3).clip
        rot, root = clip_onto_skeleton(clip, rig.rest_joints, lock=True)
        own, _ = model.pose(rot[::2], rig.beta, root[::2])
        own_dip = float(min(0.0, own[..., 2].min() - tmpl[:, 2].min()) / np.ptp(tmpl[:, 2]))
        out[gait] = ((rig.animate(rot[::2], root[::2]) @ up).min(axis=1), own_dip)
    return out


def _check_floor(heights: dict[str, tuple[np.ndarray, float]], floor: float, height: float) -> None:
    for gait, (low, own_dip) in heights.items():
        rel = (low - floor) / height
        # never into the floor (beyond the motion's own dip), and planted on it (not drifting): the median frame
        # touches it
        assert rel.min() > -0.01 + own_dip, (gait, rel.min(), own_dip)
        assert abs(np.median(rel)) < 0.01 if gait != "rotary_gallop" else np.quantile(rel, 0.2) < 0.01, \
            (gait, np.median(rel))
        # no drift: the last second stands where the first did
        assert abs(np.median(rel[-10:]) - np.median(rel[:10])) < 0.01, (gait, rel[:10], rel[-10:])


@pytest.mark.parametrize("preset", ["dogs", "horses"])
def test_a_preset_mesh_keeps_its_paws_on_its_floor(model, preset):
    v = model.shaped_vertices(model.preset(preset))
    verts = 1.7 * v @ axis_angle_to_matrix(np.array([0.0, 0.0, 0.8])).T + np.array([0.4, -1.2, 0.25])
    rig = rig_mesh(check_mesh(verts, model.faces, preset), model)
    # the placement is level: the rig frame's up is the asset's Z, exactly
    np.testing.assert_allclose(rig.placement[:3, 2] / rig.scale, [0.0, 0.0, 1.0], atol=1e-12)
    # ... while the fit itself came out tilted (so this is not a test that cannot fail)
    assert np.degrees(np.arccos(rig.fit.rotation[2, 2])) > 0.3
    height = np.ptp(verts[:, 2])
    _check_floor(_lowest_heights(rig, model, np.array([0.0, 0.0, 1.0])), verts[:, 2].min(), height)


def test_a_y_up_artist_mesh_keeps_its_paws_on_its_floor(model):
    """A real artist's mesh (the Quaternius horse), turned Y-up as some exporters leave it: its floor is the
    asset's −Y-facing plane under it, not the fit's slightly tilted ground."""
    from kirin_core.data import quaternius
    asset = quaternius.load_asset("horse")
    to_y_up = axis_angle_to_matrix(np.array([-np.pi / 2, 0.0, 0.0]))       # asset Z → −Y... i.e. up is +Y
    verts = asset.vertices @ to_y_up.T
    up = to_y_up @ np.array([0.0, 0.0, 1.0])
    rig = rig_mesh(check_mesh(verts, asset.faces, "horse"), model)
    np.testing.assert_allclose(rig.placement[:3, 2] / rig.scale, up, atol=1e-12)
    height = np.ptp(verts @ up)
    _check_floor(_lowest_heights(rig, model, up), (verts @ up).min(), height)


def test_the_level_placement_binds_the_mesh_where_the_fit_put_it(model):
    """Moving the tilt into the root and the floor into the bind offset changes nothing on the mesh: the template
    posed by the rig's bind pose lands on the fitted template's vertices in the asset frame."""
    v = model.shaped_vertices(model.preset("cats"))
    verts = 3.0 * v @ axis_angle_to_matrix(np.array([0.05, 0.02, 2.0])).T
    rig = rig_mesh(check_mesh(verts, model.faces, "cat"), model)
    posed, _ = model.pose(rig.bind_rotmats, rig.beta, rig.bind_translation)
    np.testing.assert_allclose(rig.to_asset_frame(posed), rig.fit.vertices, atol=1e-9 * rig.fit.body_length)


def test_asset_up_snaps_only_near_an_axis():
    tilt = axis_angle_to_matrix(np.array([np.radians(6.0), 0.0, 0.0]))
    np.testing.assert_allclose(asset_up(tilt[:, 2]), [0.0, 0.0, 1.0])
    np.testing.assert_allclose(asset_up(-tilt[:, 1]), [0.0, -1.0, 0.0])
    far = axis_angle_to_matrix(np.array([np.radians(40.0), 0.0, 0.0]))[:, 2]
    np.testing.assert_allclose(asset_up(far), far)
