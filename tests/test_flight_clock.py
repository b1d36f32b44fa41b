"""The flight clock: jump apexes read from motion (the jump probe's flight criterion), the text-conditioned prior that
draws them at sampling time, training batches carrying the clock, a flight model warm-started from one without (same
function at first), its ONNX graph and seeded sampling parity with the torch sampler, and the flight guidance's extra rows."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")

from kirin_core.errors import KirinError  # noqa: E402
from kirin_core.fileio import load_torch_data  # noqa: E402
from kirin_core.motion.events import (APEX_SIGMA, PRIOR_BINS, FlightPrior, feature_apexes,  # noqa: E402
                                      flight_apexes, flight_frames, flight_signal, prior_label)


def test_flight_needs_the_pelvis_and_all_paws_up_and_merges_close_runs():
    t = np.arange(60)
    h = np.full(60, 0.5)
    paws = np.zeros((60, 4))
    h[20:27] += 0.2 * np.sin(np.pi * (t[20:27] - 20) / 6)          # a jump: pelvis and paws up together
    paws[20:27] += 0.15 * np.sin(np.pi * (t[20:27] - 20) / 6)[:, None]
    h[40:45] += 0.2                                                   # a rear: pelvis up, hind paws on the floor
    paws[40:45, :2] += 0.2
    rise, fl = flight_frames(h, paws, 1.0)
    assert fl[22:25].all() and not fl[40:45].any() and not fl[:20].any()
    assert list(flight_apexes(rise, fl)) == [23]
    gap = fl.copy()
    gap[23] = False                                                   # a one-frame dip inside a flight: one jump
    assert len(flight_apexes(rise, gap)) == 1
    two = np.zeros(60, bool)
    two[[5, 6, 30, 31]] = True                                        # far apart: two jumps
    assert len(flight_apexes(rise, two)) == 2
    assert len(flight_apexes(rise, np.zeros(60, bool))) == 0


def test_flight_signal_and_prior_labels():
    s = flight_signal(np.array([10, 40]), 60)
    assert s.shape == (60,) and s.dtype == np.float32
    assert s[10] == pytest.approx(1.0) and s[40] == pytest.approx(1.0) and s[25] < 1e-3
    assert s[10 + int(APEX_SIGMA)] == pytest.approx(np.exp(-0.5), abs=1e-6)
    assert not flight_signal(np.zeros(0, np.int64), 30).any()
    assert prior_label(np.zeros(0), 80) == 0
    assert prior_label(np.array([0]), 80) == 1 and prior_label(np.array([79]), 80) == PRIOR_BINS


def test_apexes_from_features_find_a_synthesised_jump_and_not_a_sit_or_a_trot():
    from kirin_core.body.model import load_default_model
    from kirin_core.data.synth import Segment, synthesize
    from kirin_core.eval.motion_eval import probe_value
    from kirin_core.motion.features import encode
    m = load_default_model()
    rest = m.rest_joints(m.preset("dog"))
    jump = synthesize([Segment("trot", 1.5, speed=0.8), Segment("jump_forward", 2.0)], rest, seed=0).clip
    ap = feature_apexes(encode(jump))
    assert len(ap) == 1 and 30 <= ap[0] < jump.num_frames
    h = jump.root_positions()[:, 2]
    assert abs(int(np.argmax(h)) - int(ap[0])) <= 2                 # the apex is the highest pelvis
    assert probe_value("jump", jump)[1]
    for segs in ([Segment("idle", 0.5), Segment("sit", 2.5)], [Segment("trot", 3.0, speed=0.8)]):
        clip = synthesize(segs, rest, seed=0).clip
        assert len(feature_apexes(encode(clip))) == 0 and not probe_value("jump", clip)[1]


def test_prior_learns_text_to_jump_and_its_time_and_round_trips():
    rng = np.random.default_rng(0)
    n = 600
    x = rng.standard_normal((n, 16))
    labels = np.where(x[:, 0] > 0.5, 1 + (x[:, 1] > 0).astype(int) * (PRIOR_BINS - 1), 0)   # jump early / late
    prior = FlightPrior.fit(x, labels, iters=300)
    jump_late = np.r_[3.0, 3.0, np.zeros(14)]
    still = np.r_[-3.0, 0.0, np.zeros(14)]
    assert prior.probabilities(jump_late)[PRIOR_BINS] > 0.8 and prior.probabilities(still)[0] > 0.9
    np.testing.assert_allclose(prior.probabilities(None), np.bincount(labels, minlength=1 + PRIOR_BINS) / n)
    draws = [prior.draw(jump_late, 80, np.random.default_rng(i)) for i in range(20)]
    assert sum(len(d) == 1 for d in draws) >= 16 and all(d[0] >= 70 for d in draws if len(d))
    assert all(len(prior.draw(still, 80, np.random.default_rng(i))) == 0 for i in range(10))
    back = FlightPrior.from_dict(prior.to_dict())
    np.testing.assert_allclose(back.probabilities(jump_late), prior.probabilities(jump_late))
    with pytest.raises(KirinError, match="flight prior"):
        FlightPrior.from_dict({"weight": [[0.0]], "bias": [0.0], "marginal": [1.0], "bins": PRIOR_BINS})
    with pytest.raises(KirinError, match="flight prior"):
        FlightPrior.from_dict({})


@pytest.fixture(scope="module")
def flight_model(tmp_path_factory):
    """A tiny dataset, a tiny gait-clock model trained a few steps, and the flight model warm-started from it."""
    from kirin_core.diffusion.train import TrainConfig, train
    from tiny_denoiser import train_tiny
    d = tmp_path_factory.mktemp("flight")
    cfg = train_tiny(d, 4, phase=True)
    raw = {**cfg.to_dict(), "out": str(d / "flight_run"), "model": {**cfg.model, "flight": True},
           "init_from": str(Path(cfg.out) / "latest.pt"), "steps": 6, "checkpoint_every": 6, "flight_lr_scale": 10.0}
    train(TrainConfig.from_dict(raw), progress=False)
    state = load_torch_data(Path(raw["out"]) / "latest.pt", "checkpoint")
    assert [len(g["params"]) for g in state["opt"]["param_groups"]] == [
        sum(1 for n, _ in state["model"].items() if not n.startswith("flight_mlp.")), 4]     # its own fast group
    with pytest.raises(KirinError, match="flight_lr_scale"):
        TrainConfig.from_dict({**raw, "flight_lr_scale": 0})
    return d, cfg, Path(raw["out"]) / "latest.pt"


def test_batches_carry_the_crops_flight_clock(flight_model):
    from kirin_core.diffusion.training_data import TrainingData
    d, cfg, _ = flight_model
    data = TrainingData(cfg.dataset, "hash", progress=False)
    b = data.batch(np.random.default_rng(3), 16, 60, 0.2, 0.2, p_phase=0.1, p_flight=0.0)
    assert b["flight"].shape == b["frame_mask"].shape == b["flight_flag"].shape
    np.testing.assert_array_equal(b["flight_flag"], b["frame_mask"])    # known on every real frame, not on padding
    assert np.all((b["flight"] >= 0) & (b["flight"] <= 1))
    assert len(data.flight_apexes()) == len(data) and len(data.flight) == len(data.features)
    # the flight keys come after every other draw: the rest of the batch is the one a gait-clock model gets
    plain = data.batch(np.random.default_rng(3), 16, 60, 0.2, 0.2, p_phase=0.1)
    assert "flight" not in plain and all(np.array_equal(plain[k], b[k]) for k in plain)
    assert not data.batch(np.random.default_rng(4), 16, 60, 0, 0, p_flight=1.0)["flight_flag"].any()
    prior = data.flight_prior()
    assert prior.probabilities(None).sum() == pytest.approx(1.0)


def test_warm_start_adds_the_flight_clock_without_changing_the_function(flight_model):
    from kirin_core.diffusion.denoiser import Denoiser, DenoiserConfig
    from kirin_core.diffusion.train import load_checkpoint, load_checkpoint_model, warm_start
    from tiny_denoiser import step_args, warm_started
    d, cfg, flight_ckpt = flight_model
    ckpt = Path(cfg.out) / "latest.pt"
    old, new = warm_started(ckpt, flight=True)
    g = torch.Generator().manual_seed(0)
    args, ph = step_args(g)
    with torch.no_grad():
        y_old = old(*args, ph, torch.ones(2, 15))
        y_new = new(*args, ph, torch.ones(2, 15), torch.rand(2, 15, generator=g), torch.ones(2, 15))
    assert torch.allclose(y_old, y_new, atol=1e-6)
    # and back: a model without the flight input starts from a flight model's other weights
    plain = Denoiser(DenoiserConfig.from_dict(load_checkpoint(ckpt)["model_config"]))
    warm_start(plain, flight_ckpt, load_checkpoint_model(ckpt)[1], plain.config)
    assert not hasattr(plain, "flight_mlp")


def test_flight_model_exports_and_samples_the_same_on_both_paths(flight_model, tmp_path):
    from kirin_core.diffusion.conditions import HashTextEncoder, stack_text
    from kirin_core.diffusion.export_onnx import export_model
    from kirin_core.diffusion.onnx_model import load_model
    from kirin_core.diffusion.sampler import Conditions, clock_feed, flight_feed, guided_batch, sample_features
    from kirin_core.diffusion.train import TorchStep, load_checkpoint_model
    from tiny_denoiser import copy_without
    _, _, ckpt = flight_model
    model, stats, meta = load_checkpoint_model(ckpt)
    assert model.config.flight and meta["flight_prior"] and meta["gait_clock"]
    z, m = stack_text(HashTextEncoder().encode_tokens(["a dog runs and jumps forward"]))
    cond = Conditions(z, m, None)
    ts = TorchStep(model, meta["gait_clock"], meta["flight_prior"])
    assert ts.takes_flight
    rng = np.random.default_rng(0)
    feed = dict(guided_batch(cond, 2), **clock_feed(rng.random((2, 30)), np.ones((2, 30))),
                flight=np.tile(flight_signal(np.array([8, 20]), 30), (4, 1)), flight_flag=np.ones((4, 30), np.float32),
                x_t=rng.standard_normal((4, 30, 425)).astype(np.float32), t=np.full(4, 800.0, np.float32),
                frame_mask=np.ones((4, 30), np.float32))
    y = ts(feed)
    assert not np.allclose(y, ts(dict(feed, flight=np.zeros((4, 30), np.float32))))   # the input is live
    onnx_path, _ = export_model(model, stats, tmp_path / "den", extra={
        "encoders": "hash", "gait_clock": meta["gait_clock"], "flight_prior": meta["flight_prior"]})
    om = load_model(onnx_path, threads=1)
    assert om.takes_flight and om.takes_phase
    assert float(np.abs(om(feed) - y).max()) < 1e-4
    fo = om.sample(cond, 30, seed=3, variations=2, steps=8)
    ft = sample_features(ts, stats, cond, 30, seed=3, variations=2, steps=8)
    assert np.abs(fo - ft).max() < 1e-3 and np.array_equal(fo, om.sample(cond, 30, seed=3, variations=2, steps=8))
    # the drawn clock: the same in a variation's conditional and unconditional row, fixed by the seed
    f1 = flight_feed(om.flight_prior, cond, 30, 3, 4)
    assert np.array_equal(f1["flight"][:4], f1["flight"][4:]) and f1["flight_flag"].all()
    assert np.array_equal(f1["flight"], flight_feed(om.flight_prior, cond, 30, 3, 4)["flight"])
    # a json without the prior is refused with one sentence
    with pytest.raises(KirinError, match="flight-prior"):
        load_model(copy_without(onnx_path, "flight_prior", tmp_path))
    with pytest.raises(KirinError, match="flight"):
        export_model(model, stats, tmp_path / "nop", extra={"encoders": "hash", "gait_clock": meta["gait_clock"]})


class _RecordingStep:
    """A stand-in denoiser that records every feed and answers x̂0 = x_t/2 + the flight signal where flagged."""
    takes_phase, takes_flight = False, True

    def __init__(self, prior: FlightPrior):
        self.flight_prior, self.feeds = prior, []

    def __call__(self, feed: dict) -> np.ndarray:
        self.feeds.append({k: np.array(v) for k, v in feed.items()})
        return feed["x_t"] * 0.5 + (feed["flight"] * feed["flight_flag"])[..., None]


def test_flight_guidance_adds_a_clockless_row_per_jumper_at_the_noisy_steps_only():
    from kirin_core.diffusion.conditions import IMAGE_DIM, TEXT_DIM
    from kirin_core.diffusion.sampler import FLIGHT_GUIDANCE_FROM, Conditions, sample_features
    from kirin_core.motion.features import FEATURE_DIM, FeatureStats
    k, frames = 6, 24
    prior = FlightPrior(weight=np.zeros((TEXT_DIM, 1 + PRIOR_BINS)), bias=np.zeros(1 + PRIOR_BINS),
                        marginal=np.r_[0.5, np.full(PRIOR_BINS, 0.5 / PRIOR_BINS)])      # image only: the marginal
    cond = Conditions(None, None, np.ones(IMAGE_DIM, np.float32))
    stats = FeatureStats(np.zeros(FEATURE_DIM), np.ones(FEATURE_DIM))
    runs = {}
    for w in (0.0, 4.0):
        step = _RecordingStep(prior)
        runs[w] = step, sample_features(step, stats, cond, frames, seed=5, variations=k, steps=10,
                                        flight_guidance=w)
    step, guided = runs[4.0]
    jumpers = np.flatnonzero(step.feeds[0]["flight"][:k].max(axis=1) > 0)
    assert 0 < jumpers.size < k                       # the seed draws both kinds of variation
    sizes = [len(f["x_t"]) for f in step.feeds]
    noisy = [float(f["t"][0]) >= FLIGHT_GUIDANCE_FROM * 1000 for f in step.feeds]
    assert any(noisy) and not all(noisy)
    assert sizes == [2 * k + jumpers.size if n else 2 * k for n in noisy]
    first = step.feeds[0]
    extra = slice(2 * k, None)
    assert not first["flight_flag"][extra].any() and not first["flight"][extra].any()   # … without the clock
    np.testing.assert_array_equal(first["x_t"][extra], first["x_t"][jumpers])             # … of the jumpers' x_t
    np.testing.assert_array_equal(first["img_flag"][extra], np.ones(jumpers.size))        # … and condition
    np.testing.assert_array_equal(first["flight"][jumpers], first["flight"][k + jumpers])
    assert all(len(f["x_t"]) == 2 * k for f in runs[0.0][0].feeds)                        # w = 0: no extra rows
    plain = runs[0.0][1]
    others = np.setdiff1d(np.arange(k), jumpers)
    np.testing.assert_array_equal(guided[others], plain[others])      # variations without a jump: untouched
    assert np.abs(guided[jumpers] - plain[jumpers]).max() > 1e-3      # the jumpers: pushed towards their clock
    with pytest.raises(KirinError, match="flight guidance"):
        sample_features(step, stats, cond, frames, flight_guidance=-1.0)
