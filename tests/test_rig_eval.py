"""The auto-rig evaluation's pieces: strain measure, re-triangulation, and one real mesh against the artist rig."""
import os

import numpy as np
import pytest

from kirin_core.body.rotations import axis_angle_to_matrix
from kirin_core.eval.rig_deformation import edge_strain_p95, edges_of
from kirin_core.eval.rig_benchmarks import (SHARED_GROUPS, group_weights, real_benchmark, resolved_group_map,
                                            retriangulate)


def test_edge_strain_is_zero_for_rigid_motion_and_measures_scale(toy_model):
    v = toy_model.v_template
    e = edges_of(toy_model.faces)
    R = axis_angle_to_matrix(np.array([0.3, -0.2, 1.0]))
    rigid = np.stack([v @ R.T + 1.0, v])
    assert edge_strain_p95(v, rigid, e) < 1e-12
    assert edge_strain_p95(v, (1.1 * v)[None], e) == pytest.approx(0.1)


def test_retriangulate_gives_another_topology_near_target(toy_model):
    v, f = retriangulate(toy_model.v_template, toy_model.faces, 5000)
    assert 4500 < len(v) < 5500 and len(f) > len(toy_model.faces)
    # Subdivided surface stays on the original's scale.
    assert np.abs(v.max(0) - toy_model.v_template.max(0)).max() < 0.05


def test_group_weights_partition_sums_to_one(toy_model):
    g = group_weights(toy_model.weights)
    np.testing.assert_allclose(g.sum(1), 1.0, atol=1e-6)


def test_groups_an_artist_rig_lacks_are_compared_as_their_parent(toy_model):
    w = np.asarray(toy_model.weights)
    assert np.array_equal(resolved_group_map(w), np.arange(len(SHARED_GROUPS)))
    from kirin_core.body.skeleton import JOINT_INDEX
    no_ears = w.copy()
    no_ears[:, [JOINT_INDEX["LEar"], JOINT_INDEX["REar"]]] = 0.0   # a rig without ear bones (the cow's)
    m = resolved_group_map(no_ears)
    head = SHARED_GROUPS.index(("Head", "Mouth"))
    assert m[SHARED_GROUPS.index(("LEar",))] == head and m[SHARED_GROUPS.index(("REar",))] == head
    assert sum(m != np.arange(len(SHARED_GROUPS))) == 2


@pytest.mark.slow
def test_real_horse_mesh_against_artist_rig():
    from kirin_core.body.model import default_model_path, load_default_model
    from kirin_core.data.quaternius import data_dir
    if not (data_dir() / "Horse.glb").exists() or not default_model_path().exists():
        pytest.skip("shared data or template missing")
    (row,) = real_benchmark(load_default_model(), species=("horse",))
    assert row.joint_error_pct < 5.0
    assert row.cross_leg_bleed_pct < 1.0
    assert row.cross_leg_bleed_pct <= row.cross_leg_bleed_paper_pct


@pytest.mark.slow
def test_held_out_horse_is_rigged_by_a_template_built_without_it(monkeypatch):
    """The held-out evaluation really leaves the animal out (no horse preset in the template it rigs with) and still
    rigs the horse within the issue's joint and bleed bounds (measured 3.1 % and 0.18 %)."""
    import kirin_core.eval.rig_benchmarks as ev
    from kirin_core.data.quaternius import data_dir
    if not (data_dir() / "Horse.glb").exists():
        pytest.skip("shared data missing")
    used = []
    plain = ev.real_benchmark

    def spy(model, species=None, progress=None):
        used.append(model)
        return plain(model, species=species, progress=progress)
    monkeypatch.setattr(ev, "real_benchmark", spy)
    (row,) = ev.held_out_benchmark(("horse",))
    assert len(used) == 1 and "horse" not in used[0].presets and "deer" in used[0].presets
    assert row.species == "horse"
    assert row.joint_error_pct < 5.0 and row.cross_leg_bleed_pct < 1.0
