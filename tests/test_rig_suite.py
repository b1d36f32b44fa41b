"""The auto-rig robustness suite (`kirin eval rig --suite`, issue 18 §1): its generated cases really are what they
say, and the suite measures the real rig with a template built without the species under test."""
import numpy as np
import pytest

from kirin_core.body.skeleton import JOINT_INDEX as JI

suite = pytest.importorskip("kirin_core.eval.rig_suite")
from kirin_core.eval.rig_suite.assets import _asset  # noqa: E402
from kirin_core.eval.rig_suite.posed import case_pose_grazing  # noqa: E402
from kirin_core.eval.rig_suite.templates import _TEMPLATES  # noqa: E402
from kirin_core.eval.rig_suite.transformed import case_rotation_scale  # noqa: E402


def _data_or_skip():
    from kirin_core.data.quaternius import data_dir
    if not (data_dir() / "Horse.glb").exists():
        pytest.skip("shared Quaternius data missing")


@pytest.fixture(scope="module")
def horse_free_template():
    """The template built from the six other species (~20 s), built once for the module; run_suite finds it in the
    suite's in-memory cache."""
    _data_or_skip()
    return suite.template_without("horse")


def test_added_geometry_is_extra_triangles_at_the_head():
    _data_or_skip()
    a = _asset("horse")
    cases = {c.perturbation: c for c in suite.generate_cases("horse", ("loo", "antlers", "horns", "tusks",
                                                                        "long_ears", "mane", "saddle"))}
    base = cases["loo"]
    np.testing.assert_array_equal(base.vertices, a.vertices)
    head, bl = a.joints[JI["Head"]], a.body_length
    for name in ("antlers", "horns", "tusks", "long_ears", "mane"):
        c = cases[name]
        extra = c.source < 0
        assert extra.sum() > 40 and len(c.vertices) == len(a.vertices) + extra.sum(), name
        assert len(c.faces) > len(a.faces), name
        # The animal is untouched; the added part sits near the head, within 0.4 body lengths of the Head joint.
        np.testing.assert_array_equal(c.vertices[~extra], a.vertices)
        d = np.linalg.norm(c.vertices[extra] - head, axis=1)
        assert np.median(d) < 0.4 * bl, name
    # Antlers and horns rise above the head; tusks come out in front of the mouth.
    assert cases["antlers"].vertices[cases["antlers"].source < 0, 2].max() > a.vertices[:, 2].max() + 0.15 * bl
    assert cases["horns"].vertices[cases["horns"].source < 0, 2].max() > a.vertices[:, 2].max()
    tusk = cases["tusks"].vertices[cases["tusks"].source < 0]
    assert tusk[:, 1].min() < a.joints[JI["Mouth"], 1]
    # The saddle sits on the torso (around the mid-back joint), not at the head.
    sad = cases["saddle"].vertices[cases["saddle"].source < 0]
    assert abs(np.median(sad[:, 1]) - a.joints[JI["spine1"], 1]) < 0.15 * bl
    assert sad[:, 2].max() > a.joints[JI["spine1"], 2]


def test_rotation_case_landmarks_move_with_the_mesh():
    _data_or_skip()
    a = _asset("wolf")
    cases = case_rotation_scale(a)
    assert len(cases) == 3
    lengths = []
    for c in cases:
        # The same similarity maps mesh and landmarks: solve it from the vertices, apply it to the artist joints.
        X = np.c_[a.vertices, np.ones(len(a.vertices))]
        M, *_ = np.linalg.lstsq(X, c.vertices, rcond=None)
        np.testing.assert_allclose(np.c_[a.joints, np.ones(35)] @ M, c.landmarks, atol=1e-9 * c.body_length + 1e-12)
        s = np.cbrt(abs(np.linalg.det(M[:3])))
        R = M[:3].T / s
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
        assert np.linalg.det(R) > 0
        assert c.body_length == pytest.approx(s * a.body_length)
        assert np.linalg.norm(c.landmarks - c.landmarks.mean(0)) > 0
        lengths.append(c.body_length)
    # One case per band of 1 cm .. 100 m.
    assert 0.01 <= lengths[0] <= 0.1 and 0.1 <= lengths[1] <= 10.0 and 10.0 <= lengths[2] <= 100.0
    # Deterministic.
    again = case_rotation_scale(a)
    np.testing.assert_array_equal(again[1].vertices, cases[1].vertices)


def test_posed_case_is_the_asset_skinned_by_its_own_clip():
    _data_or_skip()
    a = _asset("horse")
    (c,) = case_pose_grazing(a)
    assert c.note.startswith("Eating")
    # Grazing: the muzzle is low, the artist's head vertices went down with it, and the legs stayed put.
    assert c.landmarks[JI["Mouth"], 2] < 0.4 * a.joints[JI["Mouth"], 2]
    head_v = a.dominant(("Head", "Mouth"))
    assert c.vertices[head_v, 2].mean() < 0.5 * a.vertices[head_v, 2].mean()
    feet = a.dominant(("LFoot", "RFoot", "LFootBack", "RFootBack"))
    assert np.abs(c.vertices[feet] - a.vertices[feet]).max() < 0.1 * a.body_length
    # Every posed landmark is close to the posed surface (the mesh and the joints were posed by the same frame).
    from scipy.spatial import cKDTree
    d, _ = cKDTree(c.vertices).query(c.landmarks)
    d0, _ = cKDTree(a.vertices).query(a.joints)
    assert d.max() < 2.0 * d0.max() + 0.02 * a.body_length


@pytest.mark.slow
def test_non_quadrupeds_are_made_and_the_sphere_is_refused_by_the_rig(horse_free_template):
    cases = {c.name: c for c in suite.non_quadruped_cases()}
    assert set(cases) == {"biped", "bird", "sphere"}
    for c in cases.values():
        assert c.landmarks is None and c.expect == "refuse" and len(c.faces) > 100
    row = suite.evaluate_case(cases["sphere"], horse_free_template, "without horse")
    assert row.refused and row.confidence < suite.REFUSE_CONFIDENCE


def test_lying_horse_legs_do_not_bleed_into_each_other(horse_free_template):
    # The horse lying on its side, its legs stacked: the fitted lower legs crossed the mesh's. Before the limb
    # pieces were reattached to the leg they hang from, 14 % of its vertices carried another leg's weight; before
    # the fit was polished part by part on those labels, its joints were 3.9 % of its length off (agreement 80 %).
    (case,) = suite.generate_cases("horse", ("pose_lying",))
    row = suite.evaluate_case(case, horse_free_template, "without horse")
    assert row.orientation_ok and not row.refused
    assert row.bleed_pct < 1.0
    assert row.joint_error_pct < 3.3 and row.agreement_pct > 83.0


@pytest.mark.slow
def test_quick_suite_rigs_the_horse_with_a_template_without_it(horse_free_template):
    rows = suite.run_suite(quick=True)
    assert {r.template for r in rows} == {"without horse"}
    assert _TEMPLATES[tuple(s for s in ("alpaca", "cow", "deer", "husky", "shiba_inu", "wolf"))] \
        is horse_free_template
    assert "horse" not in horse_free_template.presets
    loo = next(r for r in rows if r.perturbation == "loo")
    assert np.isfinite(loo.joint_error_pct) and 0.0 < loo.joint_error_pct < 100.0
    assert 0.0 <= loo.agreement_pct <= 100.0 and np.isfinite(loo.bleed_pct)
    assert loo.orientation_ok is not None
    # The plain leave-one-out row measures what `kirin eval rig --held-out` measures on the same template.
    from kirin_core.eval.rig_benchmarks import real_benchmark
    (ref,) = real_benchmark(horse_free_template, species=("horse",))
    assert loo.joint_error_pct == pytest.approx(ref.joint_error_pct, rel=1e-9)
    assert loo.agreement_pct == pytest.approx(ref.dominant_agreement_resolved_pct, rel=1e-9)
    assert loo.bleed_pct == pytest.approx(ref.cross_leg_bleed_pct, rel=1e-9)
    sphere = next(r for r in rows if r.perturbation == "sphere")
    assert sphere.refused
    md = suite.format_markdown(rows)
    assert "| leave-one-species-out | loo | 1 |" in md and "sphere" in md
    import json
    doc = json.loads(suite.to_json(rows))
    assert len(doc["rows"]) == len(rows) and doc["summary"][0]["perturbation"] == "loo"
