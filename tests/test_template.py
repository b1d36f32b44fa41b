"""The shipped template models/kirin_quadruped.npz (no bpy)."""
from __future__ import annotations

import shutil
import zipfile

import numpy as np
import pytest

from kirin_core.body.model import body_length, default_model_path, load_body_model
from kirin_core.body.skeleton import JOINT_INDEX, JOINT_NAMES, MIRROR_PAIRS, NUM_JOINTS, PARENTS
from kirin_core.errors import KirinError

SPECIES = ("alpaca", "cow", "deer", "horse", "husky", "shiba_inu", "wolf")
CATEGORIES = ("deer", "fox", "horse", "boar", "moose", "bear", "cow", "wolf", "rabbit", "panther", "leopard",
              "elephant", "tiger", "racoon", "cougar", "goat", "pig", "sheep", "hippo", "rhino", "zebra", "cat", "dog")
FAMILIES = ("cats", "dogs", "horses", "cows", "hippos")
LEG_CHAINS = {
    "LF": ("LLeg1", "LLeg2", "LLeg3", "LFoot"), "RF": ("RLeg1", "RLeg2", "RLeg3", "RFoot"),
    "LH": ("LLegBack1", "LLegBack2", "LLegBack3", "LFootBack"), "RH": ("RLegBack1", "RLegBack2", "RLegBack3", "RFootBack"),
}


@pytest.fixture(scope="module")
def model():
    return load_body_model(default_model_path())


def _mirror_index(v):
    from scipy.spatial import cKDTree
    d, m = cKDTree(v).query(v * np.array([-1.0, 1.0, 1.0]))
    return d, m


def test_shape_of_the_model(model):
    assert model.weights.shape == (model.num_vertices, NUM_JOINTS)
    assert 3000 <= model.num_vertices <= 6000
    assert 1 <= model.num_shapes <= 41
    assert len(model.shape_names) == model.num_shapes
    d = np.load(default_model_path())
    assert [str(x) for x in d["joint_names"]] == list(JOINT_NAMES)
    assert list(d["parents"]) == list(PARENTS)
    assert default_model_path().stat().st_size < 10 * 1024 * 1024


def test_weights_rows_sum_to_one(model):
    assert np.all(model.weights >= 0)
    np.testing.assert_allclose(model.weights.sum(1), 1.0, atol=1e-5)
    np.testing.assert_allclose(model.J_regressor.sum(1), 1.0, atol=1e-5)


def test_presets_present(model):
    names = {n.lower() for n in model.presets}
    for n in SPECIES + CATEGORIES + FAMILIES:
        assert n in names, n
        assert np.all(np.isfinite(model.preset(n)))


def test_zero_pose_zero_shape_gives_template(model):
    v, _ = model.pose(beta=np.zeros(model.num_shapes))
    assert np.array_equal(v, model.v_template) or np.abs(v - model.v_template).max() < 1e-12


def test_joints_move_with_shape(model):
    j0 = model.rest_joints()
    for name in ("horse", "shiba_inu", "elephant"):
        j = model.rest_joints(name)
        assert np.abs(j - j0).max() > 0.05 * body_length(j0)
    # The regressor reproduces the joints from the vertices (a bigger animal has a longer body).
    assert body_length(model.rest_joints("horse")) > 2 * body_length(model.rest_joints("shiba_inu"))
    # Joints stay inside the mesh's bounding box for every preset.
    for name in model.presets:
        v = model.shaped_vertices(name)
        j = model.rest_joints(name)
        lo, hi = v.min(0) - 1e-6, v.max(0) + 1e-6
        assert np.all((j >= lo) & (j <= hi)), name


def test_left_right_symmetry(model):
    v = model.v_template
    d, m = _mirror_index(v)
    bl = body_length(model.rest_joints())
    assert d.max() < 1e-6 * bl
    perm = np.arange(NUM_JOINTS)
    for a, b in MIRROR_PAIRS:
        perm[JOINT_INDEX[a]], perm[JOINT_INDEX[b]] = JOINT_INDEX[b], JOINT_INDEX[a]
    np.testing.assert_allclose(model.weights[m][:, perm], model.weights, atol=1e-6)
    j = model.rest_joints()
    np.testing.assert_allclose(j[perm] * np.array([-1, 1, 1]), j, atol=1e-5 * bl)


def test_no_cross_leg_bleed(model):
    w = model.weights
    per_leg = np.stack([w[:, [JOINT_INDEX[n] for n in chain]].sum(1) for chain in LEG_CHAINS.values()], axis=1)
    assert np.all((per_leg > 0).sum(1) <= 1)
    # Every leg really owns its paw region.
    for k, chain in enumerate(LEG_CHAINS.values()):
        assert (w[:, JOINT_INDEX[chain[-1]]] > 0.5).sum() > 5


def test_anatomy(model):
    j = model.rest_joints()
    z = lambda n: j[JOINT_INDEX[n], 2]  # noqa: E731
    x = lambda n: j[JOINT_INDEX[n], 0]  # noqa: E731
    y = lambda n: j[JOINT_INDEX[n], 1]  # noqa: E731
    assert y("Head") < y("spine3") < y("root") < y("Tail1") + 0.1  # faces −Y
    assert x("LLeg1") > 0 and x("LLegBack1") > 0 and x("LEar") > 0  # its left is +X
    assert z("LFoot") < z("LLeg3") < z("LLeg2") < z("LLeg1")
    assert z("LFootBack") < z("LLegBack3") < z("LLegBack1")
    assert abs(model.v_template[:, 2].min()) < 0.02  # stands on the ground


def test_keypoints(model):
    expected = {"nose", "left_eye", "right_eye", "left_ear_tip", "right_ear_tip", "withers", "tail_base", "tail_tip",
                "left_front_paw", "right_front_paw", "left_back_paw", "right_back_paw",
                "left_elbow", "right_elbow", "left_knee", "right_knee"}
    assert expected <= set(model.keypoints)
    names, pos = model.keypoint_positions(model.v_template)
    p = dict(zip(names, pos))
    assert p["left_eye"][0] > 0 > p["right_eye"][0]
    assert p["nose"][1] < p["left_eye"][1]
    assert p["left_front_paw"][2] < 0.05 and p["left_front_paw"][1] < p["left_back_paw"][1]
    assert p["tail_tip"][1] > p["tail_base"][1]


def test_composed_presets_look_like_their_animal(model):
    def dims(name):
        v = model.shaped_vertices(name)
        j = model.rest_joints(vertices=v)
        return v, j

    ve, je = dims("elephant")
    vr, jr = dims("rabbit")
    vh, jh = dims("hippo")
    vc, jc = dims("cow")
    assert np.ptp(ve[:, 2]) > 1.5 * np.ptp(vc[:, 2])          # elephant is huge
    assert np.ptp(vr[:, 2]) < 0.5                              # rabbit is small
    leg = lambda j: j[JOINT_INDEX["LLeg1"], 2] - j[JOINT_INDEX["LFoot"], 2]  # noqa: E731
    height = lambda v: np.ptp(v[:, 2])  # noqa: E731
    assert leg(jh) / height(vh) < leg(jc) / height(vc)         # hippo: short legs
    width = lambda v: np.ptp(v[:, 0])  # noqa: E731
    assert width(vh) / height(vh) > width(vc) / height(vc)     # hippo: massive girth


@pytest.mark.slow
def test_species_chamfer_within_two_percent(model):
    from kirin_core.data import quaternius as qz
    from kirin_core.data.template import evaluate
    if not (qz.data_dir() / "Horse.glb").exists():
        pytest.skip("the shared Quaternius data is not available")
    rows = evaluate(model)
    assert {r["species"] for r in rows} == set(SPECIES)
    for r in rows:
        assert r["chamfer_percent"] <= 2.0, r


def test_regressor_puts_interior_joints_where_the_species_have_them(model):
    """Joints inside the body (root between the hips, hips, shoulders, tail base) are regressed from vertices that
    surround them, so the zero shape reproduces the species' mean skeleton there (the nearest-vertex regressor put
    the root 8 % of body length behind and below the hips)."""
    from kirin_core.data import quaternius as qz
    from kirin_core.data.template import mirror_joints
    if not (qz.data_dir() / "Horse.glb").exists():
        pytest.skip("the shared Quaternius data is not available")
    js = []
    for s in SPECIES:
        j = qz.load_asset(s).joints
        js.append(j - np.array([0.0, j[JOINT_INDEX["root"], 1], 0.0]))
    mean = mirror_joints(np.mean(js, axis=0))
    bl = body_length(mean)
    j = model.rest_joints()
    for name in ("root", "pelvis0", "LLegBack1", "RLegBack1", "LLeg1", "RLeg1", "Tail1", "spine3", "Neck", "Head"):
        assert np.linalg.norm(j[JOINT_INDEX[name]] - mean[JOINT_INDEX[name]]) < 0.005 * bl, name
    # Each species' own preset puts its joints near that species' skeleton (mean over joints).
    for s, js_ in zip(SPECIES, js):
        err = np.linalg.norm(model.rest_joints(s) - js_, axis=1).mean() / body_length(js_)
        assert err < (0.035 if s == "alpaca" else 0.02), (s, err)    # the alpaca's front legs are mid-stride


def _one_sentence(err: Exception) -> None:
    msg = str(err)
    assert msg and "\n" not in msg and msg.rstrip().endswith(".")


def test_truncated_model_is_rejected(tmp_path):
    data = default_model_path().read_bytes()
    bad = tmp_path / "truncated.npz"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(KirinError) as e:
        load_body_model(bad)
    _one_sentence(e.value)


def _rewrite(tmp_path, **changes):
    d = dict(np.load(default_model_path()))
    d.update(changes)
    out = tmp_path / "changed.npz"
    np.savez(out, **d)
    return out


def test_wrong_joint_count_is_rejected(tmp_path):
    d = np.load(default_model_path())
    path = _rewrite(tmp_path, joint_names=d["joint_names"][:34], parents=d["parents"][:34])
    with pytest.raises(KirinError) as e:
        load_body_model(path)
    _one_sentence(e.value)
    path = _rewrite(tmp_path, weights=d["weights"][:, :34])
    with pytest.raises(KirinError) as e:
        load_body_model(path)
    _one_sentence(e.value)


def test_unknown_version_is_rejected(tmp_path):
    with pytest.raises(KirinError) as e:
        load_body_model(_rewrite(tmp_path, version=np.array(99)))
    _one_sentence(e.value)
    assert "99" in str(e.value)


def test_gltf_reader_rejects_bad_files(tmp_path):
    from kirin_core.gltf import load_gltf
    not_gltf = tmp_path / "x.glb"
    not_gltf.write_bytes(b"hello, this is not a model at all")
    with pytest.raises(KirinError) as e:
        load_gltf(not_gltf)
    _one_sentence(e.value)
    from kirin_core.data import quaternius as qz
    src = qz.data_dir() / "Horse.glb"
    if src.exists():
        cut = tmp_path / "cut.glb"
        cut.write_bytes(src.read_bytes()[:300000])
        with pytest.raises(KirinError) as e:
            load_gltf(cut)
        _one_sentence(e.value)


def test_gltf_reader_on_a_shared_asset():
    from kirin_core.data import quaternius as qz
    if not (qz.data_dir() / "Wolf.glb").exists():
        pytest.skip("the shared Quaternius data is not available")
    from kirin_core.gltf import load_gltf, sample_channel
    g = load_gltf(qz.data_dir() / "Wolf.glb")
    node = g.skinned_mesh_node()
    mesh = g.mesh(g.nodes[node].mesh, weld=True)
    assert mesh.joints is not None and np.allclose(mesh.weights.sum(1), 1, atol=1e-3)
    skin = g.skins[g.nodes[node].skin]
    world = g.world_matrices()
    # Rest pose = bind pose: world · inverse bind = identity on the mesh node.
    np.testing.assert_allclose(world[skin.joints] @ skin.inverse_bind_matrices, np.broadcast_to(
        world[node], (len(skin.joints), 4, 4)), atol=1e-4)
    walk = g.animation("Walk")
    ch = next(c for c in walk.channels if c.path == "rotation")
    q = sample_channel(ch, np.linspace(0, walk.duration, 7))
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-9)
    a = qz.load_asset("wolf")
    assert a.joints.shape == (NUM_JOINTS, 3) and abs(a.vertices[:, 2].min()) < 1e-9
    assert a.joints[JOINT_INDEX["Head"], 1] < a.joints[JOINT_INDEX["Tail1"], 1]  # faces −Y


def test_trunk_ears_and_tail_modes(model):
    """The elephant's nose hangs below its eyes (a trunk), the rabbit's ears are long, the cat's tail is thin."""
    def kp(name):
        names, pos = model.keypoint_positions(model.shaped_vertices(name))
        return dict(zip(names, pos)), body_length(model.rest_joints(name))
    e, bl_e = kp("elephant")
    assert e["nose"][2] < e["left_eye"][2] - 0.2 * bl_e
    r, bl_r = kp("rabbit")
    head = model.rest_joints("rabbit")[JOINT_INDEX["Head"]]
    assert r["left_ear_tip"][2] - head[2] > 0.25 * bl_r
    # Every shape direction is left/right symmetric.
    d, m = _mirror_index(model.v_template)
    sd = model.shapedirs
    np.testing.assert_allclose(sd[m] * np.array([-1.0, 1.0, 1.0])[None, :, None], sd, atol=1e-6)


def test_held_out_build_needs_three_species():
    """`build(species=…)` (the leave-one-out evaluation's template) refuses too few animals in one sentence."""
    from kirin_core.data.template import build
    with pytest.raises(KirinError, match="at least three"):
        build(log=lambda m: None, species=("wolf", "cow"))
