"""Snaps eased out of generated motion (issue 17): where a joint jerks far beyond anything in our data the pose is
eased over the frames around it; the pose it goes to, the root's path, motion without snaps and held frames are
kept. On the shipped denoiser, the head-swivel draws of a held-out-style look prompt come out within the data's
99th percentile."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kirin_core.motion.desnap import (BODY_COLUMNS, SNAP_LIMIT, SNAP_TARGET, ease_draws, ease_snaps, held_frames,
                                      snap_frames)
from kirin_core.motion.features import SLICES

ROOT = Path(__file__).resolve().parents[1]


def _synth(segments, seed=5):
    from kirin_core.body.model import load_default_model
    from kirin_core.data.synth import Segment, synthesize
    from kirin_core.motion.features import encode
    rest = load_default_model().rest_joints("dog")
    return encode(synthesize([Segment(*s) for s in segments], rest, seed=seed).clip)


def _peak(f):
    from kirin_core.diffusion.rerank import peak_jerk
    return float(peak_jerk(f[None])[0])


def _rest(f):
    from kirin_core.body.model import load_default_model
    from kirin_core.motion.generated import rest_from_features
    return rest_from_features(f, load_default_model().rest_joints(None))


@pytest.fixture(scope="module")
def snapped():
    """A real synthesised stand whose body jumps to the top of a rear in one frame at frame 30 and stays there."""
    stand = _synth([("idle", 3.0)])[:60]
    rear = _synth([("rear_up", 3.0)])
    f = stand.copy()
    for block in ("rotations_6d", "joint_positions", "joint_velocities"):
        f[30:, SLICES[block]] = rear[len(rear) // 2, SLICES[block]]
    return stand, f


def test_a_snap_is_eased_to_the_same_pose(snapped):
    stand, f = snapped
    assert _peak(f) > 1.5 * SNAP_LIMIT
    g, eased, peak = ease_snaps(f, _rest(f))
    assert eased and _peak(g) <= SNAP_TARGET + 0.05, _peak(g)
    assert peak == pytest.approx(_peak(g))                         # the peak it hands the jerk guard
    near = np.flatnonzero(np.any(np.abs(g - f) > 1e-12, axis=1))
    assert near.min() >= 15 and near.max() <= 45                    # only the frames around the snap move ...
    np.testing.assert_array_equal(g[:, ~np.isin(np.arange(f.shape[1]), BODY_COLUMNS)],
                                  f[:, ~np.isin(np.arange(f.shape[1]), BODY_COLUMNS)])   # ... and only the body
    np.testing.assert_allclose(g[50:], f[50:])                      # the pose the snap goes to is kept


def test_motion_without_snaps_and_held_frames_are_kept(snapped):
    trot = _synth([("trot", 3.0)])
    g, eased, _ = ease_snaps(trot, _rest(trot))
    assert not eased and g is not None and np.array_equal(g, trot)
    stand, f = snapped
    held = np.zeros(len(f))
    held[25:35] = 1.0                                               # a join held across the snap
    g, _, _ = ease_snaps(f, _rest(f), held)
    np.testing.assert_array_equal(g[25:35], f[25:35])
    assert held_frames(None, 10) is None
    mask = np.zeros((60, 425))
    mask[:, SLICES["root_velocity"]] = 1.0                          # a path holds the root only: the body is free
    assert not held_frames(mask, 60).any()
    assert held_frames(np.ones((60, 1)), 60).all()
    assert snap_frames(np.array([0.0, 2.0, 0.0]), 5).tolist() == [False, True, True, True, False]


def test_the_shipped_networks_head_snaps_are_eased():
    """"a wolf surveys the area, head swivelling" (seed 0): two of its eight draws swing the head at 4× the data's
    99th percentile; eased, every draw is within the data's own level, and the generator hands out eased draws."""
    if not (ROOT / "models" / "kirin_denoiser.onnx").exists():
        pytest.skip("the shipped denoiser is not in models/")
    from kirin_core.diffusion.generate import Generator
    from kirin_core.diffusion.rerank import peak_jerk
    gen = Generator(threads=1)
    cond = gen.conditions("a wolf surveys the area, head swivelling", None, lambda m: None)
    raw = gen.denoiser.sample(cond, 100, seed=0, variations=2, candidates=4)
    eased, peaks = ease_draws(raw)
    # (measured on the drawn skeleton; the eased draw implies one a fraction of a percent apart)
    np.testing.assert_allclose(peaks, peak_jerk(eased), rtol=0.01)
    before, after = peak_jerk(raw), peak_jerk(eased)
    snapped = before > SNAP_LIMIT                      # draws under the limit are left as drawn
    assert before.max() > 3.0 and after[snapped].max() <= SNAP_TARGET, after
    assert np.array_equal(eased[~snapped], raw[~snapped])
    picked = gen.features(cond, 5.0, seed=0, variations=2, candidates=4)
    assert all(any(np.array_equal(p, e) for e in eased) for p in picked)
