"""``init_from`` an exported ONNX denoiser: its graph's initializers read back into a torch state dict
(:mod:`kirin_core.diffusion.onnx_weights`), checked against the model exported and against onnxruntime, on tiny models
and on the shipped ``models/kirin_denoiser.onnx``; and a tiny training run warm-started from an ONNX."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
onnx = pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")

from kirin_core.errors import KirinError  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "models" / "kirin_denoiser.onnx"


def _shipped_meta() -> dict:
    return json.loads(SHIPPED.with_suffix(".json").read_text())


def _session(path):
    so = ort.SessionOptions()
    so.intra_op_num_threads = so.inter_op_num_threads = 1
    return ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])


def _feed(config, seed=0, b=3, t_len=17, l=5) -> dict:
    """A random one-step feed of every input the model takes (padded tokens and frames, mixed image flags)."""
    rng = np.random.default_rng(seed)
    tm = np.ones((b, l), np.float32)
    tm[1, 3:] = 0
    tm[2] = 0                                                       # a row without text: the null token
    fm = np.ones((b, t_len), np.float32)
    fm[0, -4:] = 0
    feed = {"x_t": rng.standard_normal((b, t_len, config.feature_dim)), "t": rng.uniform(0, 999, b),
            "z_text": rng.standard_normal((b, l, config.text_dim)), "text_mask": tm,
            "z_img": rng.standard_normal((b, config.image_dim)), "img_flag": np.array([1, 0, 1]), "frame_mask": fm}
    if config.phase:
        ang = rng.uniform(0, 2 * np.pi, (b, t_len))
        feed.update(phase=np.stack([np.cos(ang), np.sin(ang)], -1), phase_flag=(rng.random((b, t_len)) > 0.3))
    if config.flight:
        feed.update(flight=rng.random((b, t_len)), flight_flag=np.ones((b, t_len)))
    return {k: np.asarray(v, np.float32) for k, v in feed.items()}


def _torch_step(model, feed) -> np.ndarray:
    with torch.no_grad():
        return model(**{k: torch.from_numpy(v) for k, v in feed.items()}).numpy()


def _tiny(randomise: bool, seed=0, **flags):
    from kirin_core.diffusion.denoiser import Denoiser, DenoiserConfig
    torch.manual_seed(seed)
    m = Denoiser(DenoiserConfig(d_model=32, layers=2, heads=2, ff=64, dropout=0.0, **flags))
    if randomise:                    # every parameter distinct (no zero MLP layers, no unit LayerNorms)
        with torch.no_grad():
            for p in m.parameters():
                p.normal_(0.0, 0.3)
    return m.eval()


def _stats(seed=0):
    from kirin_core.motion.features import FEATURE_DIM, FeatureStats
    rng = np.random.default_rng(seed)
    return FeatureStats(mean=rng.normal(0, 0.5, FEATURE_DIM), std=rng.uniform(0.2, 2.0, FEATURE_DIM), count=7)


def _export(model, folder: Path, name="den") -> Path:
    from kirin_core.diffusion.export_onnx import export_model
    meta = _shipped_meta()
    extra = {"encoders": "hash"}
    if model.config.phase:
        extra["gait_clock"] = meta["gait_clock"]
    if model.config.flight:
        extra["flight_prior"] = meta["flight_prior"]
    onnx_path, _ = export_model(model, _stats(), folder / name, extra=extra)
    return Path(onnx_path)


@pytest.mark.parametrize("randomise", [True, False], ids=["random", "fresh-init"])
def test_tiny_export_reads_back_exactly_and_steps_like_onnxruntime(tmp_path, randomise):
    """Fresh-init: equal parameters (zero clock layers, unit LayerNorms) are stored once and aliased by Identity."""
    from kirin_core.diffusion.denoiser import Denoiser
    from kirin_core.diffusion.onnx_weights import onnx_checkpoint, read_onnx_state_dict
    model = _tiny(randomise, phase=True, flight=True)
    path = _export(model, tmp_path)
    sd = read_onnx_state_dict(path, model.config)
    ref = model.state_dict()
    assert set(sd) == set(ref)
    for k in ref:
        assert torch.equal(sd[k], ref[k]), k
    back = Denoiser(model.config)
    back.load_state_dict(sd, strict=True)
    back.eval()
    feed = _feed(model.config)
    diff = float(np.abs(_torch_step(back, feed) - _session(path).run(["x0"], feed)[0]).max())
    assert diff < 1e-4, diff
    # the json's side: config, statistics, clock settings
    st = onnx_checkpoint(path)
    assert st["model_config"] == model.config.to_dict()
    np.testing.assert_allclose(st["stats_mean"], _stats().mean)
    np.testing.assert_allclose(st["stats_std"], _stats().std)
    assert st["gait_clock"] == _shipped_meta()["gait_clock"] and st["flight_prior"] == _shipped_meta()["flight_prior"]
    assert all(torch.equal(st["ema"][k], ref[k]) for k in ref)


def test_shipped_model_maps_completely_and_steps_like_onnxruntime():
    from kirin_core.diffusion.denoiser import Denoiser, DenoiserConfig
    from kirin_core.diffusion.onnx_weights import onnx_checkpoint
    st = onnx_checkpoint(SHIPPED)
    config = DenoiserConfig.from_dict(_shipped_meta()["network"])
    model = Denoiser(config)
    assert set(st["ema"]) == set(model.state_dict())
    assert all(st["ema"][k].shape == v.shape for k, v in model.state_dict().items())
    model.load_state_dict(st["ema"], strict=True)
    model.eval()
    feed = _feed(config, seed=4, t_len=40, l=7)
    diff = float(np.abs(_torch_step(model, feed) - _session(SHIPPED).run(["x0"], feed)[0]).max())
    assert diff < 1e-3, diff
    assert st["gait_clock"] and st["flight_prior"] and len(st["stats_mean"]) == config.feature_dim
    # through warm_start (init_from) with the json's own statistics: the same function
    from kirin_core.diffusion.train import warm_start
    from kirin_core.motion.features import FeatureStats
    warm = Denoiser(config)
    warm_start(warm, SHIPPED, FeatureStats(mean=st["stats_mean"], std=st["stats_std"]), config)
    assert float(np.abs(_torch_step(warm.eval(), feed) - _torch_step(model, feed)).max()) < 1e-4


def test_warm_start_from_onnx_refits_to_new_statistics(tmp_path):
    """The ``warm_start`` path of a ``.pt``: in a run whose feature weights change the units, the refitted network
    computes the ONNX model's function in the new units."""
    from kirin_core.diffusion.denoiser import Denoiser
    from kirin_core.diffusion.train import warm_start
    from kirin_core.motion.features import block_weights
    model = _tiny(True, seed=1, phase=True)
    path = _export(model, tmp_path)
    weights = {"joint_positions": 2.0, "rotations_6d": 1.5}
    w = block_weights(weights).astype(np.float32)
    new = Denoiser(model.config)
    warm_start(new, path, _stats().reweighted(weights), model.config)
    new.eval()
    feed = _feed(model.config, seed=2)
    y_old = _session(path).run(["x0"], feed)[0]
    y_new = _torch_step(new, dict(feed, x_t=feed["x_t"] * w))
    np.testing.assert_allclose(y_new, y_old * w, rtol=1e-4, atol=1e-4)
    # a run of another size is refused as for a checkpoint
    from kirin_core.diffusion.denoiser import DenoiserConfig
    other = DenoiserConfig.from_dict({**model.config.to_dict(), "layers": 3})
    with pytest.raises(KirinError, match="another size"):
        warm_start(Denoiser(other), path, _stats(), other)


def test_unmappable_or_incomplete_onnx_is_one_sentence(tmp_path):
    from kirin_core.diffusion.onnx_weights import onnx_checkpoint
    path = _export(_tiny(True), tmp_path)
    m = onnx.load(str(path))
    for n in m.graph.node:                    # no scope names: the folded MatMul weights cannot be named
        n.name = ""
    bad = tmp_path / "anon.onnx"
    onnx.save(m, str(bad))
    bad.with_suffix(".json").write_text(path.with_suffix(".json").read_text())
    with pytest.raises(KirinError, match=r"^No weight of the ONNX denoiser .* maps to its parameter \S+ \(and \d+ more\)"
                                         r"\.$"):
        onnx_checkpoint(bad)
    lone = tmp_path / "lone.onnx"
    lone.write_bytes(path.read_bytes())
    with pytest.raises(KirinError, match="is missing next to"):
        onnx_checkpoint(lone)
    meta = json.loads(path.with_suffix(".json").read_text())
    meta["network"]["flight"] = True              # a json of another model than its graph
    (tmp_path / "mix.onnx").write_bytes(path.read_bytes())
    (tmp_path / "mix.json").write_text(json.dumps(meta))
    with pytest.raises(KirinError, match="disagree"):
        onnx_checkpoint(tmp_path / "mix.onnx")


def test_training_run_warm_started_from_an_onnx(tmp_path):
    """configs/tiny.json with ``init_from`` a (relative) exported ONNX: the run starts from its weights (refitted to
    the dataset's statistics) and writes a checkpoint."""
    from kirin_core.data.dataset import build
    from kirin_core.diffusion.denoiser import Denoiser, DenoiserConfig
    from kirin_core.diffusion.train import TrainConfig, load_checkpoint, train, warm_start
    from kirin_core.motion.features import load_stats
    build(tmp_path / "ds", 24, progress=False)
    raw = json.loads((ROOT / "configs" / "tiny.json").read_text())
    raw.update(dataset="ds", out="run", steps=2, checkpoint_every=2, init_from="models/den.onnx")
    mcfg = DenoiserConfig.from_dict({**raw["model"], "train_steps": raw.get("train_steps", 1000)})
    mcfg.max_frames = max(mcfg.max_frames, raw["max_frames"])
    torch.manual_seed(5)
    path = _export(Denoiser(mcfg).eval(), tmp_path / "models")
    (tmp_path / "cfg.json").write_text(json.dumps(raw))
    cfg = TrainConfig.load(tmp_path / "cfg.json")
    assert cfg.init_from == str(path.resolve())
    res = train(cfg, progress=False)
    assert res["step"] == 2 and np.isfinite(res["loss"])
    ck = load_checkpoint(tmp_path / "run" / "latest.pt")
    assert ck["step"] == 2 and ck["train_config"]["init_from"] == str(path.resolve())
    start = Denoiser(mcfg)
    warm_start(start, path, load_stats(tmp_path / "ds" / "stats.npz"), mcfg)
    fresh = Denoiser(mcfg).state_dict()
    near = max(float((ck["model"][k] - v).abs().max()) for k, v in start.state_dict().items())
    far = max(float((fresh[k] - v).abs().max()) for k, v in start.state_dict().items())
    assert near < 5e-3 < far                      # two small steps from the ONNX weights, not from a fresh init
