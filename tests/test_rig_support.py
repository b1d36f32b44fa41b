"""A display base or a ground patch under the animal (issue 18 suite: every such mesh was fitted on its side, joint
error 52–117 %) is found, left out of the fit, and the animal rigged upright as without it."""
import numpy as np
import pytest
import trimesh

from kirin_core.body.model import body_length, load_default_model
from kirin_core.rig.autorig import rig_mesh
from kirin_core.rig.fit import support_points
from kirin_core.rig.mesh_io import check_mesh, sample_surface


@pytest.fixture(scope="module")
def horse():
    from kirin_core.data import quaternius
    return quaternius.load_asset("horse")


def _with_plate(v, f, thickness=0.04, grow=1.3):
    lo, hi = v.min(0), v.max(0)
    h = hi[2] - lo[2]
    box = trimesh.creation.box((grow * (hi[0] - lo[0]) + 0.1 * h, 1.15 * (hi[1] - lo[1]), thickness * h))
    centre = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2] + 0.01 * h - 0.5 * thickness * h]
    bv = np.asarray(box.vertices) + centre
    return np.concatenate([v, bv]), np.concatenate([f, np.asarray(box.faces) + len(v)])


def test_a_plate_is_found_and_a_plain_animal_has_none(horse):
    v, f = _with_plate(horse.vertices, horse.faces)
    mask, up, top = support_points(sample_surface(v, f, 3000, seed=0))
    assert up is not None and up @ [0.0, 0.0, 1.0] > 0.99 and mask.mean() > 0.3
    assert top < horse.vertices[:, 2].min() + 0.05 * np.ptp(horse.vertices[:, 2])
    _, none, _ = support_points(sample_surface(horse.vertices, horse.faces, 3000, seed=0))
    assert none is None


def test_an_animal_on_a_plate_is_rigged_upright(horse):
    v, f = _with_plate(horse.vertices, horse.faces)
    rig = rig_mesh(check_mesh(v, f, "horse on a plate"), load_default_model())
    err = np.linalg.norm(rig.fit.joints - horse.joints, axis=1).mean() / body_length(horse.joints)
    assert err < 0.06, err
    assert rig.fit.rotation[:, 2] @ [0.0, 0.0, 1.0] > np.cos(np.radians(15.0))
    assert any("flat base" in w for w in rig.warnings)




def test_a_separate_support_piece_is_no_paw():
    """A base that is its own piece of the mesh is left out whole, also where it pokes above the cut (the suite's
    husky on a ground patch floated 37 % of its height because of one such vertex); a base fused with the animal
    keeps the cut."""
    from kirin_core.rig.autorig import _off_support
    faces = np.array([[0, 1, 2], [1, 2, 3], [4, 5, 6], [5, 6, 7], [6, 7, 8]])     # piece 0–3, piece 4–8
    animal = np.array([True, True, True, False, False, False, False, False, True])  # vertex 8: ground above the cut
    np.testing.assert_array_equal(_off_support(animal, faces), [True, True, True, False] + [False] * 5)
    fused = np.array([[0, 1, 2], [1, 2, 3], [3, 4, 5], [4, 5, 6], [5, 6, 7], [6, 7, 8]])
    np.testing.assert_array_equal(_off_support(animal, fused), animal)              # one piece: the cut only
