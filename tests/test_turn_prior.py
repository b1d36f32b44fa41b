"""The turn prior (kirin_core.motion.turns): a text-conditioned draw of a turn's net angle and the projection that
holds every sampling step to it — fitted on captions, saved with checkpoints and exported models, and driving the
shipped model's sampler so "turns right" is one turn, not several revolutions."""
from __future__ import annotations

import numpy as np
import pytest

from kirin_core.diffusion.direct import root_track
from kirin_core.errors import KirinError
from kirin_core.motion.features import FEATURE_DIM, SLICES
from kirin_core.motion.generated import FPS
from kirin_core.motion.turns import (MAX_SCALE, TURN_CLASSES, TURN_EDGES, TurnPrior, turn_label,
                                     turn_projection)

YV = SLICES["root_yaw_velocity"].start


def _net_turn(feats: np.ndarray) -> np.ndarray:
    yaw, _ = root_track(feats, (0.0, 0.0, 0.0))
    return yaw[..., -1] - yaw[..., 0]


def test_labels_follow_the_captions_turn_bands():
    from kirin_core.data.captions.measuring import CIRCLE_DEG, SLIGHT_DEG, TURN_MIN_DEG, UTURN_DEG
    bands = (TURN_MIN_DEG, SLIGHT_DEG, UTURN_DEG, CIRCLE_DEG)
    assert TURN_EDGES == tuple(-b for b in reversed(bands)) + bands
    assert list(turn_label([-400, -180, -90, -40, 0, 10, 40, 90, 180, 400])) == [0, 1, 2, 3, 4, 4, 5, 6, 7, 8]
    assert TURN_CLASSES == len(TURN_EDGES) + 1


def test_prior_learns_the_words_direction_and_size_and_round_trips():
    rng = np.random.default_rng(0)
    n = 900
    x = rng.standard_normal((n, 12))
    heading = np.where(x[:, 0] > 0.6, 90.0 + 20 * rng.standard_normal(n),          # "turns left"
                       np.where(x[:, 0] < -0.6, -360.0 + 5 * rng.standard_normal(n), 0.0))   # "circles right"
    prior = TurnPrior.fit(x, heading, iters=300)
    left, circle, straight = np.r_[3.0, np.zeros(11)], np.r_[-3.0, np.zeros(11)], np.zeros(12)
    assert prior.probabilities(left)[turn_label(90.0)] > 0.8
    assert prior.probabilities(circle)[turn_label(-360.0)] > 0.8
    assert prior.probabilities(straight)[turn_label(0.0)] > 0.8
    draws = np.degrees([prior.draw(left, np.random.default_rng(i)) for i in range(30)])
    q = prior.quartiles[turn_label(90.0)]
    assert (draws >= q[0] - 1e-9).mean() > 0.8 and (draws <= q[2] + 1e-9).mean() > 0.8 and np.ptp(draws) > 5
    assert abs(q[1] - 90.0) < 5
    np.testing.assert_allclose(prior.probabilities(None), np.bincount(turn_label(heading), minlength=TURN_CLASSES) / n)
    back = TurnPrior.from_dict(prior.to_dict())
    np.testing.assert_allclose(back.probabilities(left), prior.probabilities(left))
    np.testing.assert_allclose(back.quartiles, prior.quartiles)
    with pytest.raises(KirinError, match="turn prior"):
        TurnPrior.from_dict({**prior.to_dict(), "edges": [0.0]})
    with pytest.raises(KirinError, match="turn prior"):
        TurnPrior.from_dict({})
    with pytest.raises(KirinError, match="finite"):
        TurnPrior.fit(x[:2], [0.0, np.nan])


def test_projection_scales_the_networks_turn_to_the_drawn_size_in_its_own_direction_and_keeps_its_sway():
    t = 61
    f = np.zeros((3, t, FEATURE_DIM))
    f[0, 20:40, YV] = 3.0                                    # 3 rad/s for 1 s: an over-turn of 172°
    sway = 0.3 * np.sin(np.arange(t) / 3.0)
    f[1, :, YV] = sway                                       # a small sway, no real turn
    f[2, 10:50, YV] = -2.0                                   # a hard turn the other way than drawn
    targets = np.radians([60.0, 30.0, 90.0])
    g = turn_projection(targets, FPS)(f)
    np.testing.assert_allclose(_net_turn(g), targets * [1, 1, -1], atol=1e-9)   # its own direction, the size drawn
    assert np.allclose(g[0, :20, YV], 0) and np.allclose(g[0, 40:t - 1, YV], 0)   # the turn keeps its timing
    assert np.ptp(g[0, 20:40, YV]) < 1e-9 and g[0, 25, YV] > 0
    own = sway[:t - 1] - sway[:t - 1].mean()
    np.testing.assert_allclose(g[1, :t - 1, YV] - g[1, :t - 1, YV].mean(), own, atol=1e-9)       # sway kept
    np.testing.assert_allclose(g[2, :t - 1, YV], f[2, :t - 1, YV] * np.radians(90.0) / 4.0, atol=1e-9)
    np.testing.assert_allclose(g[:, t - 1], f[:, t - 1])     # the frame the decoder does not integrate is kept
    np.testing.assert_allclose(np.delete(g, YV, axis=-1), np.delete(f, YV, axis=-1))  # nothing else changes
    # a turn the asked way but far short is scaled by at most MAX_SCALE, the rest spread evenly
    h = np.zeros((1, t, FEATURE_DIM))
    h[0, 20:30, YV] = 0.5                                    # 14°
    big = turn_projection(np.radians([90.0]), FPS)(h)
    np.testing.assert_allclose(_net_turn(big), np.radians([90.0]), atol=1e-9)
    rest = big[0, 0, YV]
    np.testing.assert_allclose(big[0, 20:30, YV], MAX_SCALE * 0.5 + rest, atol=1e-9)


def test_projection_on_free_frames_leaves_the_held_ones_and_turns_the_rest_by_the_drawn_size():
    t = 61
    f = np.zeros((2, t, FEATURE_DIM))
    f[:, :20, YV] = 1.5                                      # the held tail of the window before: its own turn
    f[0, 30:45, YV] = 4.0                                    # this window's over-turn
    free = np.zeros((2, t), bool)
    free[:, 20:] = True
    targets = np.radians([45.0, -30.0])
    g = turn_projection(targets, FPS, free)(f)
    np.testing.assert_allclose(g[:, :20], f[:, :20])          # held frames untouched
    np.testing.assert_allclose(g[:, 20:t - 1, YV].sum(-1) / FPS, targets * [1, 1], atol=1e-9)
    assert np.allclose(g[0, 20:30, YV], 0) and np.ptp(g[0, 30:45, YV]) < 1e-9   # the turn keeps its timing
    np.testing.assert_allclose(g[1, 20:t - 1, YV], np.radians(-30.0) / ((t - 21) / FPS))   # no turn of its own: even
    everywhere = turn_projection(targets, FPS, np.ones((2, t), bool))(f)
    np.testing.assert_allclose(everywhere, turn_projection(targets, FPS)(f))


def test_training_checkpoints_and_exports_carry_the_prior(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("onnx")
    from kirin_core.diffusion.conditions import HashTextEncoder, stack_text
    from kirin_core.diffusion.export_onnx import checkpoint_extra, export_model
    from kirin_core.diffusion.onnx_model import load_model
    from kirin_core.diffusion.sampler import Conditions, TURN_STREAM, pooled_text
    from kirin_core.diffusion.train import TorchStep, load_checkpoint_model
    from kirin_core.diffusion.training_data import TrainingData
    from tiny_denoiser import copy_without, train_tiny
    cfg = train_tiny(tmp_path, 2)
    data = TrainingData(cfg.dataset, "hash", progress=False)
    heads = data.headings()
    assert heads.shape == (len(data),) and np.all(np.isfinite(heads))
    model, stats, meta = load_checkpoint_model(f"{cfg.out}/latest.pt")
    assert TurnPrior.from_dict(meta["turn_prior"]).quartiles.shape == (TURN_CLASSES, 3)
    extra = checkpoint_extra(model, meta, "the tiny checkpoint")
    assert extra["turn_prior"] == meta["turn_prior"] and "turn_prior" not in extra["provenance"]
    onnx_path, _ = export_model(model, stats, tmp_path / "den", extra={**extra, "encoders": "hash"})
    om = load_model(onnx_path, threads=1)
    assert om.turn_prior is not None
    z, m = stack_text(HashTextEncoder().encode_tokens(["a dog trots and turns left"]))
    cond = Conditions(z, m, None)
    f = om.sample(cond, 30, seed=4, variations=2, steps=6)
    rng = np.random.default_rng([4, TURN_STREAM])
    drawn = [om.turn_prior.draw(pooled_text(cond), rng) for _ in range(2)]
    np.testing.assert_allclose(_net_turn(f), drawn, atol=1e-6)
    ts = TorchStep(model, meta.get("gait_clock"), meta.get("flight_prior"), meta["turn_prior"])
    from kirin_core.diffusion.sampler import sample_features
    assert np.abs(sample_features(ts, stats, cond, 30, seed=4, variations=2, steps=6) - f).max() < 1e-3
    # a model exported before it had one samples unheld; a broken one is refused in one sentence
    assert load_model(copy_without(onnx_path, "turn_prior", tmp_path), threads=1).turn_prior is None
    import json
    meta_json = json.loads(onnx_path.with_suffix(".json").read_text())
    meta_json["turn_prior"] = {"weight": [[0.0]]}
    onnx_path.with_suffix(".json").write_text(json.dumps(meta_json))
    with pytest.raises(KirinError, match="turn-prior settings"):
        load_model(onnx_path, threads=1)
