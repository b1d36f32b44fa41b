"""Fast checks of the motion evaluator (kirin_core/eval): metric functions on known inputs, a tiny contrastive
evaluator on synthetic data, save/load, physical metrics and the probe prompts."""
from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from kirin_core.eval import metrics as M  # noqa: E402
from kirin_core.eval.evaluator import Evaluator, train_evaluator  # noqa: E402
from kirin_core.eval.motion_eval import probe_prompts, to_markdown  # noqa: E402
from kirin_core.errors import KirinError  # noqa: E402


def _unit(x):
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def test_fid_identical_is_zero_and_shift_is_squared_distance():
    rng = np.random.default_rng(0)
    a = rng.standard_normal((400, 8))
    assert M.fid(a, a) == pytest.approx(0.0, abs=1e-6)
    assert M.fid(a, a + 2.0) == pytest.approx(8 * 4.0, rel=1e-6)   # mean shift only: |Δμ|² = 8·2²


def test_r_precision_perfect_and_chance():
    rng = np.random.default_rng(1)
    t = _unit(rng.standard_normal((64, 16)))
    assert np.allclose(M.r_precision(t, t, rng, pool=32), 1.0)
    rnd = _unit(rng.standard_normal((64, 16)))
    r = M.r_precision(rnd, t, rng, pool=32)
    assert r[0] < 0.25 and r[0] <= r[1] <= r[2]


def test_diversity_mm_dist_mmodality():
    rng = np.random.default_rng(2)
    same = np.tile(_unit(rng.standard_normal((1, 16))), (50, 1))
    assert M.diversity(same, rng, 300) == 0.0
    assert M.mm_dist(same, same) == 0.0
    assert M.mmodality([same[:10], same[:10]], rng) == 0.0
    spread = _unit(rng.standard_normal((50, 16)))
    assert M.diversity(spread, rng, 300) > 1.0
    m, ci = M.mean_ci([1.0, 1.0, 1.0])
    assert m == 1.0 and ci == 0.0


def test_tiny_evaluator_learns_and_round_trips(tmp_path):
    rng = np.random.default_rng(3)
    # two classes: motion class k has a constant offset on feature k; its captions carry token vector k
    motions, caps = [], []
    protos = rng.standard_normal((2, 384)).astype(np.float32)
    for i in range(24):
        k = i % 2
        f = rng.standard_normal((int(rng.integers(12, 24)), 425)).astype(np.float32) * 0.1
        f[:, k] += 2.0
        motions.append(f)
        caps.append([protos[k][None] + 0.01 * rng.standard_normal((3, 384)).astype(np.float32) for _ in range(2)])
    ev = train_evaluator(motions, caps, seconds=5.0, max_steps=30, batch=12, say=lambda m: None)
    zm = ev.motion(motions)
    zt = ev.text([c[0] for c in caps])
    assert np.allclose(np.linalg.norm(zm, axis=1), 1.0, atol=1e-5)
    same = np.mean([zm[i] @ zt[i] for i in range(24)])
    other = np.mean([zm[i] @ zt[(i + 1) % 24] for i in range(24)])
    assert same > other + 0.3
    p = ev.save(tmp_path / "ev.pt")
    ev2 = Evaluator.load(p)
    assert np.allclose(ev2.motion(motions[:3]), zm[:3], atol=1e-6)
    with pytest.raises(KirinError):
        Evaluator.load(tmp_path / "missing.pt")


def test_physical_metrics_on_a_rest_clip():
    from kirin_core.body.model import load_default_model
    from kirin_core.motion.clip import MotionClip
    rest = load_default_model().rest_joints(None)
    clip = MotionClip.rest(rest, num_frames=10)
    p = M.physical(clip)
    assert p["skating"] == 0.0 and p["jitter"] == 0.0 and p["bone_var"] < 1e-20
    assert p["penetration"] == pytest.approx(0.0, abs=1e-9)


def test_probe_prompts_and_markdown():
    pr = probe_prompts()
    assert {"turn", "speed", "sit", "lie", "jump", "back_up"} <= set(pr)
    assert sum(1 for _, _, s in pr["turn"] if s == "left") == sum(1 for _, _, s in pr["turn"] if s == "right")
    row = {"R1": (0.5, 0.01), "R2": (0.6, 0.0), "R3": (0.7, 0.0), "FID": (0.1, 0.02), "MM-Dist": (1.0, 0.0),
           "Diversity": (1.1, 0.01), "MModality": None, "skating": 0.1, "skating_loco": 0.1, "penetration": 0.0,
           "jitter": 5.0, "bone_var": 0.0}
    res = {"rows": {"Ground truth": row}, "claims": {"x": True},
           "probes": {"k": 1, "verbatim_in_training": [], "turn_direction": 1.0, "speed_order": 1.0, "sit": 1.0,
                      "lie": 1.0, "jump": 0.0, "back_up": 0.5},
           "setup": {"test_items": 1, "test_clips": 1, "repeats": 1, "pool": 32, "mm_texts": 0, "mm_k": 0,
                     "sample_steps": 50, "guidance": 1.5, "seconds": 1.0}}
    md = to_markdown(res)
    assert "| Ground truth | 0.500 ± 0.010 |" in md and "x: holds" in md


def test_cli_lists_eval_motion():
    from kirin_core.cli import COMMANDS, build_parser
    assert ("eval", "motion") in COMMANDS
    args = build_parser().parse_args(["eval", "motion", "--quick", "--json", "--out", "x"])
    assert args.quick and args.json and args.out == "x"


def test_jump_probe_needs_a_flight_not_a_high_start():
    """A clip that sits down starts higher than its median pelvis height — no jump; a jump's flight passes."""
    from kirin_core.body.model import load_default_model
    from kirin_core.data.synth import Segment, synthesize
    from kirin_core.eval.motion_eval import probe_value
    m = load_default_model()
    rest = m.rest_joints(m.preset("dog"))
    sit = synthesize([Segment("idle", 0.5), Segment("sit", 2.5)], rest, seed=0).clip
    rise, ok = probe_value("jump", sit)
    assert rise > 0.1 and not ok
    jump = synthesize([Segment("trot", 1.5, speed=0.8), Segment("jump_forward", 2.0)], rest, seed=0).clip
    assert probe_value("jump", jump)[1]
