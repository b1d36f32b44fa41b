"""The gait clock: per-frame phase from paw contacts, the stride-frequency model, training batches carrying the clock,
a clock model warm-started from one without (same function at first), its ONNX graph and seeded sampling parity."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")

from kirin_core.motion.gait_phase import (StrideModel, phase_clock, phase_features, predicted_clock,  # noqa: E402
                                          touchdowns)


def _contacts(stride: int, duty: int, first: int, frames: int) -> np.ndarray:
    c = np.zeros(frames, dtype=bool)
    for s in range(first, frames, stride):
        c[s:s + duty] = True
    return c


def test_phase_clock_from_contacts():
    c = _contacts(10, 5, 3, 60)                     # touch-downs at 3, 13, 23 …, 20 fps → 0.5 s strides
    assert list(touchdowns(c)) == [3, 13, 23, 33, 43, 53]
    assert phase_clock(c, 20.0)[13] == 0.0
    assert phase_clock(c, 20.0)[18] == pytest.approx(0.5)
    assert phase_clock(c, 20.0)[0] == pytest.approx(0.7)          # extrapolated back from the first stride
    # standing, a gait starting more than a stride after the window start, a lone step, an implausible stride
    assert np.isnan(phase_clock(np.ones(60, bool), 20.0)[0])
    late = np.zeros(80, bool)
    late[40:] = _contacts(10, 5, 0, 40)
    assert np.isnan(phase_clock(late, 20.0)[0]) and phase_clock(late, 20.0)[35] == pytest.approx(0.5)
    assert np.isnan(phase_clock(_contacts(100, 5, 3, 60), 20.0)[0])
    assert np.isnan(phase_clock(_contacts(2, 1, 0, 60), 20.0)[0])
    clock = phase_clock(c, 20.0)
    np.testing.assert_allclose(clock[13:23], np.arange(10) / 10)            # linear within a stride
    assert not np.isnan(clock).any()                                         # 0…2 back, 53…59 forward extended
    assert np.isnan(phase_clock(late, 20.0)[:30]).all() and not np.isnan(phase_clock(late, 20.0)[30:]).any()
    f = phase_features(np.array([0.0, 0.25, 0.5, np.nan]))
    np.testing.assert_allclose(f, [[1, 0], [0, 1], [-1, 0], [0, 0]], atol=1e-12)


def test_stride_model_fits_and_drives_the_clock():
    """Fitted on strides that follow a dimensionless law, the model predicts it for another leg length; the clock
    advances at that rate from the drawn phase and is off where the animal stands."""
    rng = np.random.default_rng(0)
    leg = rng.uniform(0.2, 1.2, 400)
    froude = rng.uniform(0.1, 1.5, 400)
    speed = froude * np.sqrt(9.81 * leg)
    freq = 0.6 * froude ** 0.4 / np.sqrt(leg / 9.81)
    m = StrideModel.fit(np.stack([freq, speed, leg], 1))
    v = 0.8 * np.sqrt(9.81 * 0.5)
    assert m.frequency(np.array([v]), 0.5)[0] == pytest.approx(0.6 * 0.8 ** 0.4 / np.sqrt(0.5 / 9.81), rel=0.05)
    assert StrideModel.from_dict(m.to_dict()).to_dict() == m.to_dict()
    sp = np.concatenate([np.zeros(20), np.full(60, v)])
    ph, fl = predicted_clock(sp, 0.5, 0.3, m, 20.0, smooth_s=0.05)
    assert ph[0] == pytest.approx(0.3) and np.all(fl[:19] == 0) and np.all(fl[21:] == 1)
    step = np.mod(np.diff(ph[30:]), 1.0)
    np.testing.assert_allclose(step, m.frequency(np.array([v]), 0.5)[0] / 20.0, rtol=1e-9)
    # an individual's stride rate scales the advance; each variation of a seed draws its own, as the data's
    # animals do (the synthesiser's Individual draws from the same law)
    ph2, _ = predicted_clock(sp, 0.5, 0.3, m, 20.0, smooth_s=0.05, rate=1.1)
    np.testing.assert_allclose(np.mod(np.diff(ph2[30:]), 1.0), 1.1 * step, rtol=1e-9)
    from kirin_core.data.synth.individual import Individual
    from kirin_core.diffusion.sampler import draw_stride_rates
    from kirin_core.motion.gait_phase import STRIDE_RATE_RANGE, STRIDE_RATE_SD
    rates = draw_stride_rates(3, 400)
    assert np.array_equal(rates, draw_stride_rates(3, 400)) and not np.array_equal(rates, draw_stride_rates(4, 400))
    assert STRIDE_RATE_RANGE[0] <= rates.min() and rates.max() <= STRIDE_RATE_RANGE[1]
    assert abs(rates.std() - STRIDE_RATE_SD) < 0.01
    synth = np.array([Individual.draw(s).stride_rate for s in range(400)])
    assert abs(synth.std() - rates.std()) < 0.01
    from kirin_core.errors import KirinError
    with pytest.raises(KirinError):
        StrideModel.from_dict({"log_froude": [0.0]})
    with pytest.raises(KirinError, match="all alike"):
        StrideModel.fit(np.tile([[2.0, 1.0, 0.5]], (100, 1)))


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A tiny dataset and a tiny model WITHOUT the phase input, trained a few steps."""
    from tiny_denoiser import train_tiny
    d = tmp_path_factory.mktemp("phase")
    return d, train_tiny(d, 6)


def test_batches_carry_the_crops_phase(base):
    from kirin_core.diffusion.training_data import TrainingData
    from kirin_core.motion.features import SLICES
    d, cfg = base
    data = TrainingData(cfg.dataset, "hash", progress=False)
    rng = np.random.default_rng(3)
    b = data.batch(rng, 16, 60, 0.2, 0.2, p_phase=0.0)
    t_max = b["x0"].shape[1]
    assert b["phase"].shape == (16, t_max, 2) and b["phase_flag"].shape == (16, t_max)
    on = b["phase_flag"] > 0
    assert on.sum() > 100 and np.all(b["frame_mask"][on] == 1)
    np.testing.assert_allclose(np.linalg.norm(b["phase"][on], axis=-1), 1.0, atol=1e-6)
    # each crop's clock is its own contacts' clock where the crop holds whole strides
    cs = SLICES["foot_contacts"].start
    checked = 0
    for j in range(16):
        n = int(b["frame_mask"][j].sum())
        contact = b["x0"][j, :n, cs] * data.stats.std[cs] + data.stats.mean[cs] > 0.5
        td = touchdowns(contact)
        if len(td) < 2:
            continue
        own = phase_clock(contact, 20.0)[td[0]:td[-1]]
        whole = ~np.isnan(own)       # frames of whole strides in the crop (a contact flicker is no stride)
        if whole.sum() < 4:
            continue
        np.testing.assert_allclose(b["phase"][j, td[0]:td[-1]][whole], phase_features(own[whole]), atol=1e-5)
        checked += 1
    assert checked >= 4
    assert len(data.stride_model().log_froude) >= 2
    # without p_phase the batch is the one a model without phase gets (same draws, no phase keys)
    plain = data.batch(np.random.default_rng(3), 16, 60, 0.2, 0.2)
    assert "phase" not in plain and np.array_equal(plain["x0"], b["x0"])
    assert np.all(data.batch(np.random.default_rng(4), 64, 60, 0, 0, p_phase=1.0)["phase_flag"] == 0)
    assert np.all(data.batch(np.random.default_rng(4), 16, 60, 0, 0, p_phase=0.0)["phase_flag"][:, 0] >= 0)


def test_feature_weights_leave_the_data_measurements_alone(base):
    """Feature weights change the units the model is trained in, not the data: the stride model (speeds), the gait
    clock (contacts) and the jump apexes are measured the same with a root-velocity weight 3 as without. (Decoded
    with the reweighted statistics, the speeds were squeezed towards their mean and the clock switched off below
    √Froude 0.32, so a run's walks stood.)"""
    from kirin_core.diffusion.training_data import TrainingData
    d, cfg = base
    plain = TrainingData(cfg.dataset, "hash", progress=False)
    heavy = TrainingData(cfg.dataset, "hash", progress=False,
                         feature_weights={"root_velocity": 3.0, "foot_contacts": 2.0, "root_height": 2.0})
    assert not np.allclose(heavy.stats.std, plain.stats.std)
    a, b = plain.stride_model(), heavy.stride_model()
    np.testing.assert_allclose(b.log_froude, a.log_froude, atol=1e-9)
    np.testing.assert_allclose(b.log_freq, a.log_freq, atol=1e-9)
    assert b.min_froude == pytest.approx(a.min_froude)
    np.testing.assert_array_equal(np.isnan(heavy.clock), np.isnan(plain.clock))
    assert all(np.array_equal(x, y) for x, y in zip(heavy.flight_apexes(), plain.flight_apexes()))


@pytest.fixture(scope="module")
def phase_model(base):
    from kirin_core.diffusion.train import TrainConfig, train
    d, cfg = base
    raw = {**cfg.to_dict(), "out": str(d / "phase_run"), "model": {**cfg.model, "phase": True},
           "init_from": str(Path(cfg.out) / "latest.pt"), "steps": 4, "checkpoint_every": 4}
    train(TrainConfig.from_dict(raw), progress=False)
    return d, Path(raw["out"]) / "latest.pt"


def test_warm_start_adds_phase_without_changing_the_function(base):
    from tiny_denoiser import step_args, warm_started
    d, cfg = base
    old, new = warm_started(Path(cfg.out) / "latest.pt", phase=True)
    args, ph = step_args(torch.Generator().manual_seed(0))
    with torch.no_grad():
        y_old = old(*args)
        y_new = new(*args, ph, torch.ones(2, 15))
    assert torch.allclose(y_old, y_new, atol=1e-6)


def test_phase_model_trains_exports_and_samples_the_same_on_both_paths(phase_model, tmp_path):
    from kirin_core.diffusion.conditions import HashTextEncoder, stack_text
    from kirin_core.diffusion.export_onnx import export_model
    from kirin_core.diffusion.onnx_model import load_model
    from kirin_core.diffusion.sampler import Conditions, clock_feed, draw_phases, guided_batch, sample_features
    from kirin_core.diffusion.train import TorchStep, load_checkpoint_model
    d, ckpt = phase_model
    model, stats, meta = load_checkpoint_model(ckpt)
    assert model.config.phase and meta["gait_clock"]
    # after training the clock changes the prediction (the input is live)
    z, m = stack_text(HashTextEncoder().encode_tokens(["a dog trots forward"]))
    rng = np.random.default_rng(0)
    ph = np.mod(np.array([0.1, 0.6])[:, None] + np.arange(30)[None] / 9.0, 1.0)
    feed = dict(guided_batch(Conditions(z, m, None), 2), **clock_feed(ph, np.ones((2, 30))),
                x_t=rng.standard_normal((4, 30, 425)).astype(np.float32), t=np.full(4, 800.0, np.float32),
                frame_mask=np.ones((4, 30), np.float32))
    ts = TorchStep(model, meta["gait_clock"])
    assert ts.takes_phase
    y = ts(feed)
    feed2 = dict(feed, phase=feed["phase"][[1, 0, 3, 2]])
    assert not np.allclose(y, ts(feed2))
    onnx_path, _ = export_model(model, stats, tmp_path / "den",
                                extra={"encoders": "hash", "gait_clock": meta["gait_clock"]})
    om = load_model(onnx_path, threads=1)
    assert om.takes_phase
    assert float(np.abs(om(feed) - y).max()) < 1e-4
    cond = Conditions(z, m, None)
    fo = om.sample(cond, 30, seed=3, variations=2, steps=8)
    ft = sample_features(ts, stats, cond, 30, seed=3, variations=2, steps=8)
    assert np.abs(fo - ft).max() < 1e-3 and np.array_equal(fo, om.sample(cond, 30, seed=3, variations=2, steps=8))
    # a json without the stride model is refused with one sentence
    from kirin_core.errors import KirinError
    from tiny_denoiser import copy_without
    with pytest.raises(KirinError, match="gait-clock"):
        load_model(copy_without(onnx_path, "gait_clock", tmp_path))
    assert not np.allclose(draw_phases(3, 2), draw_phases(4, 2)) and np.all((draw_phases(3, 5) >= 0)
                                                                             & (draw_phases(3, 5) < 1))
