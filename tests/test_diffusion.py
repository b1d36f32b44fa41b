"""Diffusion: schedule maths, denoiser masks, tiny training (resume, EMA, checkpoints), ONNX one-step and sampling
parity with torch, seeded sampling, the generate command's bad-input sentences. Tiny models only (seconds)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")

from kirin_core.errors import KirinError  # noqa: E402
from kirin_core.diffusion import gaussian as G  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


# ---- schedule maths -----------------------------------------------------------------------------------------
def test_cosine_schedule_and_respacing():
    s = G.make_schedule(1000)
    assert s.num_steps == 1000 and np.all(np.diff(s.alphas_cumprod) < 0)
    assert 0.99 < s.alphas_cumprod[0] <= 1 and s.alphas_cumprod[-1] < 1e-3
    r = G.make_schedule(1000, 50)
    assert r.num_steps == 50 and r.timestep_map[0] == 0 and r.timestep_map[-1] == 999
    np.testing.assert_allclose(r.alphas_cumprod, s.alphas_cumprod[r.timestep_map])
    # the respaced betas reproduce the kept ᾱ
    np.testing.assert_allclose(np.cumprod(1 - r.betas), r.alphas_cumprod, rtol=1e-10)
    with pytest.raises(KirinError):
        G.make_schedule(1000, 0)


def test_posterior_and_last_step_return_x0():
    s = G.make_schedule(1000, 20)
    rng = np.random.default_rng(0)
    x0, xt, noise = rng.standard_normal((3, 2, 5, 7))
    np.testing.assert_allclose(s.ddpm_step(x0, xt, 0, noise), x0, atol=1e-12)
    np.testing.assert_allclose(s.ddim_step(x0, xt, 0, noise), x0, atol=1e-12)
    # DDIM with a perfect x0 predictor walks to x0 deterministically
    x0_true = rng.standard_normal((1, 4, 3))
    out = G.sample_loop(lambda x, t: np.broadcast_to(x0_true, x.shape), (1, 4, 3), s, np.random.default_rng(1),
                        method="ddim")
    np.testing.assert_allclose(out, x0_true, atol=1e-9)


def test_deterministic_ddim_draws_only_x_t_and_ddpm_draws_every_step():
    """DDIM with η = 0 reads no noise after x_T, so it draws none (the speed of a generation); the result is the one
    a loop drawing every step's noise gives, and DDPM still draws one per step."""
    s = G.make_schedule(1000, 10)
    shape = (2, 5, 3)

    def denoise(x, t):                      # a predictor that depends on x_t, so every step matters
        return np.tanh(x) * 0.5 + 0.01 * t[:, None, None]
    ref_rng = np.random.default_rng(4)
    x = ref_rng.standard_normal(shape)
    for t in range(s.num_steps - 1, -1, -1):
        x0 = denoise(x.astype(np.float32), np.full(2, s.timestep_map[t])).astype(np.float64)
        x = s.ddim_step(x0, x, t, ref_rng.standard_normal(shape))
    rng = np.random.default_rng(4)
    np.testing.assert_allclose(G.sample_loop(denoise, shape, s, rng, method="ddim"), x, atol=1e-12)
    after = np.random.default_rng(4)
    after.standard_normal(shape)                                 # x_T only
    assert rng.random() == after.random()
    for method, eta in (("ddpm", 0.0), ("ddim", 1.0)):          # these add noise, so they draw it every step
        rng = np.random.default_rng(4)
        G.sample_loop(denoise, shape, s, rng, method=method, eta=eta)
        after = np.random.default_rng(4)
        for _ in range(s.num_steps + 1):
            after.standard_normal(shape)
        assert rng.random() == after.random()


def test_q_sample_statistics_and_guidance():
    s = G.make_schedule(1000)
    x0 = np.ones((4000, 1))
    t = np.full(4000, 500)
    xt = s.q_sample(x0, t, np.random.default_rng(0).standard_normal(x0.shape))
    assert abs(xt.mean() - s.sqrt_ac[500]) < 0.05 and abs(xt.std() - s.sqrt_1m_ac[500]) < 0.05
    np.testing.assert_allclose(G.guide(np.array([2.0]), np.array([1.0]), 1.5), [3.5])
    # the rescale pulls the guided rows back to the conditional rows' spread (φ 1: exactly), φ 0 is plain guidance
    rng = np.random.default_rng(2)
    c, u = rng.standard_normal((2, 3, 20, 7)) * np.array([1.0, 0.5])[:, None, None, None]
    plain = G.guide(c, u, 1.5)
    np.testing.assert_allclose(G.guide(c, u, 1.5, 0.0), plain)
    full = G.guide(c, u, 1.5, 1.0)
    np.testing.assert_allclose(full.std(axis=(1, 2)), c.std(axis=(1, 2)), rtol=1e-12)
    half = G.guide(c, u, 1.5, 0.5)
    np.testing.assert_allclose(half, 0.5 * full + 0.5 * plain)
    assert np.all(full.std(axis=(1, 2)) < plain.std(axis=(1, 2)))


# ---- denoiser -----------------------------------------------------------------------------------------------
def _tiny_model(seed=0):
    from kirin_core.diffusion.denoiser import Denoiser, DenoiserConfig
    torch.manual_seed(seed)
    return Denoiser(DenoiserConfig(d_model=32, layers=2, heads=2, ff=64, dropout=0.0)).eval()


def test_padding_frames_and_tokens_do_not_leak():
    m = _tiny_model()
    g = torch.Generator().manual_seed(0)
    x = torch.randn(1, 10, 425, generator=g)
    zt = torch.randn(1, 6, 384, generator=g)
    tm = torch.tensor([[1, 1, 1, 0, 0, 0]], dtype=torch.float32)
    zi, fl = torch.randn(1, 1280, generator=g), torch.ones(1)
    t = torch.tensor([100.0])
    with torch.no_grad():
        a = m(x, t, zt, tm, zi, fl)
        zt2 = zt.clone()
        zt2[:, 3:] = 99.0                                    # garbage in padded tokens
        b = m(x, t, zt2, tm, zi, fl)
        x2 = torch.cat([x, torch.randn(1, 5, 425, generator=g) * 50], 1)
        fm = torch.cat([torch.ones(1, 10), torch.zeros(1, 5)], 1)
        c = m(x2, t, zt, tm, zi, fl, fm)[:, :10]            # padded frames do not change real ones
        none1 = m(x, t, zt, torch.zeros_like(tm), zi, fl)    # no text → the null token, finite
        none2 = m(x, t, zt * 7, torch.zeros_like(tm), zi * 0, torch.zeros(1))
        none3 = m(x, t, zt * 3, torch.zeros_like(tm), zi * 5, torch.zeros(1))
    assert torch.allclose(a, b, atol=1e-5) and torch.allclose(a, c, atol=1e-4)
    assert torch.isfinite(none1).all() and torch.allclose(none2, none3, atol=1e-6)   # ∅ ignores dropped inputs


# ---- tiny training + ONNX parity ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    from kirin_core.data.dataset import build
    from kirin_core.diffusion.train import TrainConfig, train
    d = tmp_path_factory.mktemp("diff")
    build(d / "ds", 24, progress=False)
    cfg = TrainConfig.load(ROOT / "configs" / "tiny.json")
    cfg.dataset, cfg.out = str(d / "ds"), str(d / "run")
    cfg.steps = 12
    cfg.checkpoint_every = 6
    res = train(cfg, progress=False)
    return d, cfg, res


def test_training_checkpoints_resume_and_determinism(trained, tmp_path):
    from kirin_core.diffusion.train import TrainConfig, load_checkpoint, train
    d, cfg, res = trained
    assert res["step"] == 12 and np.isfinite(res["loss"])
    assert (Path(cfg.out) / "latest.pt").is_file() and (Path(cfg.out) / "step_0000006.pt").is_file()
    assert sum(1 for _ in open(Path(cfg.out) / "log.jsonl")) >= 2
    # resume: 6 steps, then 6 more == 12 in one go (batches/noise are a function of seed and step)
    cfg2 = TrainConfig.from_dict({**cfg.to_dict(), "out": str(tmp_path / "r2")})
    train(cfg2, progress=False, max_steps=6)
    assert load_checkpoint(tmp_path / "r2" / "latest.pt")["step"] == 6
    train(cfg2, progress=False)
    a = load_checkpoint(Path(cfg.out) / "latest.pt")["ema"]
    b = load_checkpoint(tmp_path / "r2" / "latest.pt")["ema"]
    assert max(float((a[k] - b[k]).abs().max()) for k in a) < 1e-5


def test_feature_weights_and_warm_start(trained, tmp_path):
    """A run with feature weights starting from a checkpoint: the refitted network computes the same motion as the
    old one (in the new units), batches are rescaled, and bad weights are one sentence."""
    import torch
    from kirin_core.diffusion.train import TrainConfig, load_checkpoint, load_checkpoint_model, train
    from kirin_core.motion.features import SLICES, block_weights
    d, cfg, _ = trained
    ckpt = Path(cfg.out) / "latest.pt"
    weights = {"joint_positions": 2.0, "rotations_6d": 1.5}
    cfg2 = TrainConfig.from_dict({**cfg.to_dict(), "out": str(tmp_path / "w"), "feature_weights": weights,
                                  "init_from": str(ckpt)})
    train(cfg2, progress=False, max_steps=1)                         # a warm-started run trains and saves
    w = block_weights(weights)
    np.testing.assert_allclose(load_checkpoint(tmp_path / "w" / "latest.pt")["stats_std"],
                               load_checkpoint(ckpt)["stats_std"] / w)
    from kirin_core.diffusion.denoiser import Denoiser, DenoiserConfig
    from kirin_core.diffusion.train import warm_start
    old_m, old_stats, _ = load_checkpoint_model(ckpt)
    mcfg = DenoiserConfig.from_dict(load_checkpoint(ckpt)["model_config"])
    new_m = Denoiser(mcfg)
    warm_start(new_m, ckpt, old_stats.reweighted(weights), mcfg)
    new_m.eval()
    rng = np.random.default_rng(0)
    x_old = rng.standard_normal((2, 15, 425)).astype(np.float32)
    x_new = x_old * w.astype(np.float32)                            # same motion, new units
    args = (torch.tensor([10.0, 500.0]), torch.zeros(2, 3, 384), torch.ones(2, 3), torch.zeros(2, 1280),
            torch.zeros(2))
    with torch.no_grad():
        y_old = old_m(torch.from_numpy(x_old), *args).numpy()
        y_new = new_m(torch.from_numpy(x_new), *args).numpy()
    np.testing.assert_allclose(y_new, y_old * w, rtol=1e-4, atol=1e-4)
    assert SLICES["joint_positions"].start > 0
    with pytest.raises(KirinError, match="Unknown feature block"):
        TrainConfig.from_dict({**cfg.to_dict(), "feature_weights": {"legs": 2}})
    with pytest.raises(KirinError, match="must be a positive number"):
        TrainConfig.from_dict({**cfg.to_dict(), "feature_weights": {"rotations_6d": 0}})


def test_train_config_errors(tmp_path):
    from kirin_core.diffusion.train import TrainConfig
    p = tmp_path / "c.json"
    p.write_text(json.dumps({"dataset": "x", "bogus": 1}))
    with pytest.raises(KirinError, match="Unknown training config keys"):
        TrainConfig.load(p)
    p.write_text("{not json")
    with pytest.raises(KirinError):
        TrainConfig.load(p)
    p2 = tmp_path / "c.toml"
    p2.write_text('dataset = "ds"\nsteps = 5\n[model]\nd_model = 32\n')
    c = TrainConfig.load(p2)
    assert c.steps == 5 and c.model["d_model"] == 32 and Path(c.dataset).is_absolute()


def test_oversample_draws_the_named_clips_more_often(trained):
    """``oversample``: a clip whose segments match is drawn about that many times as often inside its length
    bucket; the weights follow segment names and "gait>name" (that segment right after a gait); bad factors refused."""
    from kirin_core.diffusion.train import TrainConfig
    from kirin_core.diffusion.training_data import TrainingData, clip_weights
    d, cfg, _ = trained
    entries = [{"segments": [{"name": "trot"}, {"name": "jump_over"}]}, {"segments": [{"name": "jump_over"}]},
               {"segments": [{"name": "sit"}, {"name": "jump_over"}]}, {"segments": [{"name": "walk"}]}]
    w = clip_weights(entries, {"gait>jump_over": 4, "jump_over": 1.5})
    assert w.tolist() == [4.0, 1.5, 1.5, 1.0] and clip_weights(entries, {}) is None
    back = entries + [{"segments": [{"name": "walk", "backward": True}]}]
    assert clip_weights(back, {"backward": 3, "sit": 2}).tolist() == [1.0, 1.0, 2.0, 1.0, 3.0]
    data = TrainingData(cfg.dataset, cfg.encoders, progress=False)
    lens = data.lengths()
    target = int(np.argsort(lens, kind="stable")[len(lens) // 2])   # a clip in the middle of the length order
    first = data.features[int(data.offsets[target])]

    def share(weights):
        data.clip_weights = weights
        hits = n = 0
        for s in range(300):
            b = data.batch(np.random.default_rng(s), 4, 400, 0.0, 0.0)
            hits += int(np.sum(np.all(b["x0"][:, 0] == first, axis=1)))
            n += 4
        return hits / n
    weights = np.ones(len(lens))
    weights[target] = 20.0
    assert share(weights) > 4 * max(share(None), 1 / 400)
    data.clip_weights = None
    with pytest.raises(KirinError, match="oversample factor"):
        TrainConfig.from_dict({**cfg.to_dict(), "oversample": {"jump_over": 0}})


@pytest.fixture(scope="module")
def exported(trained):
    from kirin_core.diffusion.export_onnx import export_model
    from kirin_core.diffusion.train import load_checkpoint_model
    d, cfg, _ = trained
    model, stats, meta = load_checkpoint_model(Path(cfg.out) / "latest.pt")
    onnx_path, _ = export_model(model, stats, d / "den", extra={"encoders": "hash"})
    return model, stats, onnx_path


def _cond(seed=1, image=True):
    from kirin_core.diffusion.conditions import HashTextEncoder, stack_text
    from kirin_core.diffusion.sampler import Conditions
    z, m = stack_text(HashTextEncoder().encode_tokens(["a wolf trots forward and turns left"]))
    zi = np.random.default_rng(seed).standard_normal(1280).astype(np.float32) if image else None
    return Conditions(z, m, zi)


def test_onnx_one_step_parity(exported):
    from kirin_core.diffusion.onnx_model import load_model
    from kirin_core.diffusion.sampler import guided_batch
    from kirin_core.diffusion.train import TorchStep
    model, _, path = exported
    om = load_model(path, threads=1)
    rng = np.random.default_rng(0)
    feed = dict(guided_batch(_cond(), 2), x_t=rng.standard_normal((4, 33, 425)).astype(np.float32),
                t=np.array([0, 250, 999, 17], np.float32), frame_mask=np.ones((4, 33), np.float32))
    diff = float(np.abs(om(feed) - TorchStep(model)(feed)).max())
    assert diff < 1e-4, diff


@pytest.mark.parametrize("mode", ["text+image", "text", "image"])
def test_seeded_sampling_parity_onnx_vs_torch(exported, mode):
    from kirin_core.body.model import body_length, load_default_model
    from kirin_core.diffusion.onnx_model import load_model
    from kirin_core.diffusion.sampler import Conditions, sample_features
    from kirin_core.motion.generated import decode_features
    from kirin_core.diffusion.train import TorchStep
    model, stats, path = exported
    c = _cond()
    cond = {"text+image": c, "text": Conditions(c.z_text, c.text_mask, None), "image": Conditions(None, None, c.z_img)}[mode]
    assert cond.mode == mode
    om = load_model(path, threads=1)
    fo = om.sample(cond, 40, seed=5, guidance=2.0, variations=2, steps=10)
    ft = sample_features(TorchStep(model), stats, cond, 40, seed=5, guidance=2.0, variations=2, steps=10)
    again = om.sample(cond, 40, seed=5, guidance=2.0, variations=2, steps=10)
    other = om.sample(cond, 40, seed=6, guidance=2.0, variations=2, steps=10)
    assert np.array_equal(fo, again) and not np.allclose(fo, other)        # seed → identical motion
    assert not np.allclose(fo[0], fo[1])                                    # variations differ
    rest = load_default_model().rest_joints("wolf")
    bl = float(body_length(rest))
    for k in range(2):
        po = decode_features(fo[k], rest).joint_positions()
        pt = decode_features(ft[k], rest).joint_positions()
        assert np.abs(po - pt).max() / bl < 1e-3


def test_model_json_records_the_default_sampler(exported, tmp_path):
    """The sampler a model was evaluated with travels in its json (schedule.method) and is what `sample` runs
    unless told otherwise; an explicit method still wins."""
    import json
    import shutil
    from kirin_core.diffusion.onnx_model import load_model
    _, _, path = exported
    om = load_model(path, threads=1)
    assert om.meta["schedule"]["method"] == "ddpm"
    c = _cond()
    ddpm = om.sample(c, 30, seed=2, steps=8)
    ddim = om.sample(c, 30, seed=2, steps=8, method="ddim")
    assert not np.allclose(ddpm, ddim)
    meta = json.loads(path.with_suffix(".json").read_text())
    meta["schedule"]["method"] = "ddim"
    other = tmp_path / "den.onnx"
    shutil.copy(path, other)
    other.with_suffix(".json").write_text(json.dumps(meta))
    om2 = load_model(other, threads=1)
    np.testing.assert_array_equal(om2.sample(c, 30, seed=2, steps=8), ddim)
    np.testing.assert_array_equal(om2.sample(c, 30, seed=2, steps=8, method="ddpm"), ddpm)
    # the guidance rescale travels in the json too (absent: none)
    meta["guidance_rescale"] = 0.7
    other.with_suffix(".json").write_text(json.dumps(meta))
    om3 = load_model(other, threads=1)
    rescaled = om3.sample(c, 30, seed=2, steps=8)
    assert not np.allclose(rescaled, ddim)
    from kirin_core.diffusion.sampler import sample_features
    np.testing.assert_array_equal(rescaled, sample_features(om3, om3.stats, c, 30, seed=2, steps=8, method="ddim",
                                                            guidance_rescale=0.7))
    with pytest.raises(KirinError, match="guidance rescale must be from 0 to 1"):
        sample_features(om3, om3.stats, c, 30, seed=2, steps=8, guidance_rescale=1.5)


def test_rest_from_features_recovers_bone_lengths():
    from kirin_core.body.model import load_default_model
    from kirin_core.body.skeleton import PARENTS
    from kirin_core.motion.generated import rest_from_features
    from kirin_core.motion.clip import MotionClip
    from kirin_core.motion.features import encode
    bm = load_default_model()
    rest_e = bm.rest_joints("elephant")
    clip = MotionClip(20.0, np.tile([1.0, 0, 0, 0], (5, 35, 1)), np.zeros((5, 3)), rest_e)
    feats = encode(clip)
    r = rest_from_features(feats, bm.rest_joints(None))
    from kirin_core.body.skeleton import FOOT_JOINTS, JOINT_INDEX
    from kirin_core.motion.generated import decode_features
    feet = [JOINT_INDEX[n] for n in FOOT_JOINTS]
    legs = {j for f in feet for j in (f, PARENTS[f], PARENTS[PARENTS[f]])}
    for j, p in enumerate(PARENTS):
        if p >= 0 and j not in legs:                        # bones other than the legs' lower three: exact
            assert abs(np.linalg.norm(r[j] - r[p]) - np.linalg.norm(rest_e[j] - rest_e[p])) < 1e-6
        elif p >= 0:                                        # legs: sized so the paws hang where the features say
            assert abs(np.linalg.norm(r[j] - r[p]) / np.linalg.norm(rest_e[j] - rest_e[p]) - 1) < 0.1
    dec = decode_features(feats, r).joint_positions()
    drop = (dec[:, :1, 2] - dec[:, feet, 2]).mean(0)
    np.testing.assert_allclose(drop, rest_e[0, 2] - rest_e[feet, 2], rtol=1e-6)


def test_rest_from_features_sizes_legs_where_they_stand_not_in_a_tucked_flight():
    """A generated block whose paws hang far below where the rotations tuck them while airborne (what the network
    gave on "The horse jumps over an obstacle.") must not stretch the legs: legs are sized on planted, straight
    frames, left and right alike."""
    from kirin_core.body.model import load_default_model
    from kirin_core.body.skeleton import FOOT_JOINTS, JOINT_INDEX, PARENTS
    from kirin_core.data.synth import Segment, synthesize
    from kirin_core.motion.generated import rest_from_features
    from kirin_core.motion.events import feature_flight
    from kirin_core.motion.features import SLICES, encode
    bm = load_default_model()
    rest = bm.rest_joints(bm.preset("dog"))
    clip = synthesize([Segment("trot", 1.5, speed=0.8), Segment("jump_forward", 2.0)], rest, seed=0).clip
    f = encode(clip)
    feet = [JOINT_INDEX[n] for n in FOOT_JOINTS]

    def leg(r, foot):
        return sum(np.linalg.norm(r[j] - r[PARENTS[j]]) for j in (foot, PARENTS[foot], PARENTS[PARENTS[foot]]))

    base = rest_from_features(f, rest)
    for foot in feet:
        assert abs(leg(base, foot) / leg(rest, foot) - 1) < 0.02           # a real clip: the real legs
    g = f.copy()
    pos = g[:, SLICES["joint_positions"]].reshape(len(g), -1, 3)
    air = np.convolve(feature_flight(f)[1], np.ones(9), mode="same") > 0    # the flight and 4 frames around it
    assert 8 <= air.sum() < 0.3 * len(f)
    bl = float(np.linalg.norm(rest[JOINT_INDEX["Mouth"]] - rest[JOINT_INDEX["Tail1"]]))
    for i, foot in enumerate(feet):                                         # the block's paws hang low there
        pos[air & (g[:, SLICES["foot_contacts"].start + i] < 0.5), foot - 1, 2] -= 0.3 * bl
    g[:, SLICES["joint_positions"]] = pos.reshape(len(g), -1)
    r = rest_from_features(g, rest)
    for foot in feet:
        assert abs(leg(r, foot) / leg(rest, foot) - 1) < 0.05, foot
    assert abs(leg(r, feet[0]) - leg(r, feet[1])) < 1e-9 and abs(leg(r, feet[2]) - leg(r, feet[3])) < 1e-9


def test_rest_from_features_gives_back_a_real_sitting_clips_own_skeleton():
    """The rest pose is read from the rotations and the joint-position block together (each bone's offset in its
    parent's frame): decoding a real clip's features with another template — the mean template for a cat that sits,
    then lies down — gives the clip's own bones and joints back (with the template's bone directions its legs came
    out at 0.81 / 0.72 of their length and its tail went through the floor)."""
    from kirin_core.body.model import load_default_model
    from kirin_core.body.skeleton import PARENTS
    from kirin_core.data.motion_checks import penetration
    from kirin_core.data.synth import Segment, synthesize
    from kirin_core.motion.generated import decode_features, generated_clip, rest_from_features
    from kirin_core.motion.features import encode
    bm = load_default_model()
    rest = bm.rest_joints(bm.preset("cat"))
    clip = synthesize([Segment("idle", 0.5), Segment("sit", 2.0), Segment("lie_down", 2.0)], rest, seed=1).clip
    f = encode(clip)
    r = rest_from_features(f, bm.rest_joints(None))
    for j, p in enumerate(PARENTS):
        if p >= 0:
            np.testing.assert_allclose(r[j] - r[p], rest[j] - rest[p], atol=1e-6)
    shift = decode_features(f, r).joint_positions() - clip.joint_positions()
    assert np.abs(shift - shift[:1, :1]).max() < 1e-6                  # the same motion, at most moved as a whole
    out = generated_clip(f)
    assert penetration(out, out.joint_positions()) < 0.02       # body lengths; the lock once took it to 0.047


# ---- generate: the run-time command -------------------------------------------------------------------------
def _kirin(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "kirin_core", *args], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=120)


def test_generate_command_and_bad_input(exported, tmp_path):
    from kirin_core.motion.clip import load_clip
    _, _, path = exported
    img = next((ROOT / "data" / "images" / "wolf").glob("*.png"))
    out = tmp_path / "a.npz"
    r = _kirin("generate", "--prompt", "a wolf trots", "--seconds", "12", "--steps", "5", "--model", str(path),
               "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "10 s" in r.stderr and load_clip(out).num_frames == 200
    r = _kirin("generate", "--prompt", "a wolf trots", "--steps", "5", "--model", str(path), "--out", str(out))
    assert r.returncode == 2 and "overwrite" in r.stderr
    r = _kirin("generate", "--prompt", "  ", "--image", str(img), "--seconds", "-3", "--variations", "2", "--steps", "5",
               "--model", str(path), "--out", str(tmp_path / "b.bvh"))
    assert r.returncode == 0, r.stderr
    assert "image alone" in r.stderr and "1 s" in r.stderr and (tmp_path / "b_01.bvh").is_file()
    long = " ".join(["wolf"] * 60)
    r = _kirin("generate", "--prompt", long, "--steps", "3", "--model", str(path), "--out", str(tmp_path / "c.npz"))
    assert r.returncode == 0 and "longer" in r.stderr
    for args, needle in [(["--prompt", ""], "prompt or an image"), (["--prompt", "x", "--guidance", "0"], "above 0"),
                         (["--prompt", "x", "--flight-guidance", "-1"], "flight guidance must be from 0 to"),
                         (["--prompt", "x", "--model", str(tmp_path / "none.onnx")], "missing"),
                         (["--prompt", "x", "--image", str(tmp_path / "no.png")], "does not exist")]:
        a = list(args)
        if "--model" not in a:
            a += ["--model", str(path)]
        r = _kirin("generate", *a, "--out", str(tmp_path / "d.npz"))
        assert r.returncode == 2 and needle in r.stderr and r.stderr.count("\n") == 1, (args, r.stderr)


def test_mismatched_model_json_is_one_sentence(exported, tmp_path):
    import shutil
    from kirin_core.diffusion.onnx_model import load_model
    _, _, path = exported
    shutil.copy(path, tmp_path / "m.onnx")
    meta = json.loads(path.with_suffix(".json").read_text())
    meta["feature_dim"] = 300
    (tmp_path / "m.json").write_text(json.dumps(meta))
    with pytest.raises(KirinError, match="feature layout"):
        load_model(tmp_path / "m.onnx")
    (tmp_path / "m.json").write_text(json.dumps({"format": "other"}))
    with pytest.raises(KirinError, match="not a Kirin denoiser"):
        load_model(tmp_path / "m.onnx")
    (tmp_path / "m.json").write_text(path.with_suffix(".json").read_text())
    (tmp_path / "m.onnx").write_bytes(b"garbage")
    with pytest.raises(KirinError, match="cannot be loaded"):
        load_model(tmp_path / "m.onnx")


def test_sampler_path_imports_no_torch():
    code = ("import sys; import kirin_core.diffusion.sampler, kirin_core.diffusion.onnx_model, "
            "kirin_core.diffusion.generate, kirin_core.motion.generated, "
            "kirin_core.diffusion.gaussian, kirin_core.diffusion.conditions; "
            "assert 'torch' not in sys.modules, 'torch imported'")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert r.returncode == 0, r.stderr


@pytest.mark.skipif(os.environ.get("KIRIN_TEST_DDP") != "1", reason="DDP test is opt-in (KIRIN_TEST_DDP=1)")
def test_ddp_two_cpu_processes(trained, tmp_path):
    d, cfg, _ = trained
    conf = {**cfg.to_dict(), "out": str(tmp_path / "ddp"), "steps": 3, "checkpoint_every": 3}
    (tmp_path / "c.json").write_text(json.dumps(conf))
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2", "--master_port=29531",
                        "-m", "kirin_core", "train", "--config", str(tmp_path / "c.json"), "--quiet"],
                       capture_output=True, text=True, env=env, timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]
    from kirin_core.diffusion.train import load_checkpoint
    st = load_checkpoint(tmp_path / "ddp" / "latest.pt")
    assert st["step"] == 3 and st["world_size"] == 2


def test_kirin_train_cli_and_export(trained, tmp_path):
    from kirin_core.cli import main
    d, cfg, _ = trained
    conf = {**cfg.to_dict(), "out": str(tmp_path / "cli"), "steps": 2, "checkpoint_every": 2}
    (tmp_path / "c.json").write_text(json.dumps(conf))
    assert main(["train", "--config", str(tmp_path / "c.json"), "--quiet"]) == 0
    ck = tmp_path / "cli" / "latest.pt"
    assert main(["export", "denoiser", str(ck), "--out", str(tmp_path / "m.onnx")]) == 0
    meta = json.loads((tmp_path / "m.json").read_text())
    assert meta["encoders"] == "hash" and meta["provenance"]["step"] == 2 and len(meta["stats"]["mean"]) == 425
    assert main(["export", "denoiser", str(ck), "--out", str(tmp_path / "m.onnx")]) == 2     # no silent overwrite
    assert main(["export", "denoiser", str(tmp_path / "nope.pt"), "--out", str(tmp_path / "n.onnx")]) == 2
