"""Best of N (issue 17): each variation drawn N times, the candidate that matches the prompt best kept by the shipped
text–motion scorer. The scorer tells real motions apart by the words; the sampler's candidates share their
variation's held frames and stride rate; the generator keeps each variation's best-scoring candidate; the ONNX
export gives the torch network's scores; bad settings are one sentence."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kirin_core.errors import KirinError
from kirin_core.request import GenerationRequest

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "models" / "kirin_denoiser.onnx"
SCORER = ROOT / "models" / "kirin_scorer.onnx"
QUIET = lambda m: None  # noqa: E731


@pytest.fixture(scope="module")
def gen():
    if not (SHIPPED.exists() and SCORER.exists()):
        pytest.skip("the shipped denoiser and scorer are not in models/")
    from kirin_core.diffusion.generate import Generator
    return Generator(threads=1)


def _synth(segments):
    """Features of a synthesised clip on the default skeleton (what the scorer never saw: made here, now)."""
    from kirin_core.body.model import load_default_model
    from kirin_core.data.synth import Segment, synthesize
    from kirin_core.motion.features import encode
    rest = load_default_model().rest_joints("dog")
    return encode(synthesize([Segment(*s) for s in segments], rest, seed=5).clip)


def test_the_scorer_tells_motions_apart_by_the_words(gen):
    """A trot, lying down and a sit, each scored against three prompts in words of our own (not caption templates):
    each prompt's best motion is its own."""
    motions = [_synth([("trot", 4.0)]), _synth([("lie_down", 4.0)]), _synth([("sit", 4.0)])]
    t = min(len(m) for m in motions)
    feats = np.stack([m[:t] for m in motions])
    prompts = ["the dog jogs along briskly", "the dog flops down and rests on the ground",
               "the dog plants its rear end on the floor and sits"]
    from kirin_core.diffusion.sampler import pooled_text
    scores = np.stack([gen.scorer.score(feats, pooled_text(gen.conditions(p, None, QUIET))) for p in prompts])
    assert scores.shape == (3, 3) and np.all(np.abs(scores) <= 1.0 + 1e-6)
    assert list(np.argmax(scores, axis=1)) == [0, 1, 2], np.round(scores, 3)


def test_the_generator_keeps_each_variations_best_candidate(gen):
    from kirin_core.diffusion.rerank import DEFAULT_CANDIDATES
    from kirin_core.diffusion.sampler import pooled_text
    cond = gen.conditions("A dog wags its tail.", None, QUIET)
    frames = 40
    raw = gen.denoiser.sample(cond, frames, seed=4, variations=2, candidates=DEFAULT_CANDIDATES)
    assert raw.shape == (2 * DEFAULT_CANDIDATES, frames, 425)
    scores = gen.scorer.score(raw, pooled_text(cond)).reshape(2, DEFAULT_CANDIDATES)
    best = raw[np.arange(2) * DEFAULT_CANDIDATES + np.argmax(scores, axis=1)]
    picked = gen.features(cond, frames / 20.0, seed=4, variations=2)            # the default: best of 4
    np.testing.assert_allclose(picked, best, atol=1e-9)
    one = gen.features(cond, frames / 20.0, seed=4, variations=2, candidates=1)
    np.testing.assert_allclose(one, gen.denoiser.sample(cond, frames, seed=4, variations=2), atol=1e-9)
    assert len({round(float(s), 6) for s in scores.ravel()}) == scores.size      # the candidates really differ
    # no words to rank by (the image-only mode): each variation is its first draw, said when asked for more
    said = []
    from kirin_core.diffusion.rerank import candidate_count
    from kirin_core.diffusion.sampler import Conditions
    assert candidate_count(None, 1, gen.scorer, Conditions(None, None, np.zeros(1280))) == 1
    assert candidate_count(3, 1, gen.scorer, Conditions(None, None, np.zeros(1280)), said.append) == 1
    assert candidate_count(8, 4, gen.scorer, cond, said.append) == 4 and len(said) == 2


def test_candidates_share_their_variations_held_frames_and_stride_rate(gen):
    cond = gen.conditions("A dog trots.", None, QUIET)
    other = np.stack([gen.features(gen.conditions(p, None, QUIET), 2.0, seed=s, candidates=1)[0]
                      for p, s in (("A dog gallops.", 1), ("A dog lies down.", 2))])      # (2, 40, D)
    mask = np.zeros((40, 1))
    mask[:10] = 1.0
    raw = gen.denoiser.sample(cond, 40, seed=3, variations=2, known=other, known_mask=mask, candidates=3)
    for row in range(6):
        np.testing.assert_allclose(raw[row, :10], other[row // 3, :10], atol=1e-9)
    assert np.abs(raw[0, 10:] - raw[1, 10:]).mean() > 1e-3           # the candidates are different draws
    from kirin_core.diffusion.sampler import draw_stride_rates
    assert len(set(np.round(draw_stride_rates(3, 2), 9))) == 2        # (two animals, two rates to keep apart)


def test_the_onnx_export_scores_like_the_torch_network(tmp_path):
    torch = pytest.importorskip("torch")
    from kirin_core.diffusion.export_scorer import export_scorer
    from kirin_core.diffusion.rerank import PromptScorer
    from kirin_core.eval.evaluator import Evaluator
    from kirin_core.motion.features import FEATURE_DIM, FeatureStats
    torch.manual_seed(0)
    ev = Evaluator(meta={"steps": 0})
    rng = np.random.default_rng(0)
    stats = FeatureStats(mean=rng.normal(size=FEATURE_DIM), std=rng.uniform(0.5, 2.0, FEATURE_DIM))
    onnx_path, json_path = export_scorer(ev, stats, tmp_path / "sc", extra={"encoder_tag": "test"})
    sc = PromptScorer(onnx_path, threads=1)
    feats = rng.normal(size=(3, 57, FEATURE_DIM))
    text = rng.normal(size=384)
    zm = ev.motion([stats.normalise(f).astype(np.float32) for f in feats])
    zt = ev.text([np.stack([text, text]).astype(np.float32)])
    np.testing.assert_allclose(sc.score(feats, text), (zm @ zt.T)[:, 0], atol=1e-4)
    assert json.loads(json_path.read_text())["encoder_tag"] == "test"
    with pytest.raises(KirinError, match="already exists"):
        export_scorer(ev, stats, tmp_path / "sc")
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not onnx")
    (tmp_path / "bad.json").write_text(json_path.read_text())
    with pytest.raises(KirinError, match="not a usable ONNX model"):
        PromptScorer(bad)
    with pytest.raises(KirinError, match="missing"):
        PromptScorer(tmp_path / "none.onnx")


@pytest.mark.parametrize("bad", [0, 9, 2.5, True, "four", float("nan")])
def test_bad_candidate_counts_are_one_sentence(bad):
    with pytest.raises(KirinError, match="candidates") as e:
        GenerationRequest(prompt="a dog trots", candidates=bad)
    assert str(e.value).count("\n") == 0 and str(e.value).endswith(".")


def test_candidates_without_a_scorer_are_first_draws_said_and_the_batch_checks_them():
    from kirin_core.diffusion.rerank import candidate_count
    from kirin_core.diffusion.sampler import Conditions
    cond = Conditions(np.zeros((1, 2, 384)), np.ones((1, 2)), None)
    said = []
    assert candidate_count(None, 2, None, cond, said.append) == 1 and said == []
    assert candidate_count(4, 1, None, cond, said.append) == 1 and "no prompt scorer" in said[0]
    from kirin_addon.batch_jobs import JobError, check_job
    with pytest.raises(JobError, match="candidates"):
        check_job({"prompt": "a dog trots", "preset": "dog", "candidates": 0})


def test_kirin_export_scorer_trains_and_writes_a_scorer_the_generator_reads(tmp_path):
    """The command end to end on a small dataset: trains (3 steps), writes .onnx + .json, and the file loads and
    scores; a second run without --overwrite is one sentence."""
    pytest.importorskip("torch")
    import os
    import subprocess
    import sys
    from kirin_core.data.dataset import build
    from kirin_core.diffusion.rerank import PromptScorer
    build(tmp_path / "ds", 24, progress=False)
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "kirin_core", "export", "scorer", "--dataset", str(tmp_path / "ds"), "--steps", "3",
           "--out", str(tmp_path / "sc.onnx")]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    meta = json.loads((tmp_path / "sc.json").read_text())
    assert meta["training"]["steps"] == 3 and meta["format"] == "kirin-scorer" and meta["encoder_tag"]
    sc = PromptScorer(tmp_path / "sc.onnx", threads=1)
    assert np.isfinite(sc.score(np.zeros((2, 30, 425)), np.ones(384))).all()
    again = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)
    assert again.returncode != 0 and "already exists" in again.stderr and again.stderr.strip().count("\n") == 0


def test_a_draw_that_snaps_is_passed_over():
    """A real synthesised trot and the same trot with one frame's pose snapped: the snapped one measures beyond the
    jerk limit and is not chosen though it scores higher; when every draw snaps, the least jerky is kept."""
    from kirin_core.diffusion.bench_direct import data_accel_p99
    from kirin_core.diffusion.rerank import JERK_LIMIT, choose, peak_jerk
    from kirin_core.motion.features import SLICES
    from kirin_core.motion.jerk import DATA_ACCEL_P99
    assert abs(data_accel_p99() - DATA_ACCEL_P99) / DATA_ACCEL_P99 < 0.02      # the shipped constant is the data's
    trot = _synth([("trot", 3.0)])
    snapped = trot.copy()
    rot = SLICES["rotations_6d"]
    snapped[30, rot] = _synth([("sit", 3.0)])[-1, rot]                       # one frame of a sitting pose
    j = peak_jerk(np.stack([trot, snapped]))
    assert j[0] < 1.0 < JERK_LIMIT < j[1], j
    assert choose(np.array([0.2, 0.9]), 1, 2, j)[0] == 0                      # the better score snaps: passed over
    assert choose(np.array([0.2, 0.9]), 1, 2)[0] == 1                         # (by the words alone it would win)
    assert choose(np.array([0.9, 0.2]), 1, 2, np.array([3.0, 2.0]))[0] == 1  # all snap: the least jerky


def test_a_draw_that_jerks_at_a_seam_is_passed_over():
    """Where a window meets motion it did not make — a sequence's join (the held frames easing to free), the frames
    the next window will hold — the draws are held to the data's own 99th percentile: a real trot with a one-frame
    snap inside the join loses to a calm one though it scores higher, the same snap away from every seam does not
    count there, and a path's hold (the same at every frame) has no seam."""
    from kirin_core.diffusion.direct import join_mask
    from kirin_core.diffusion.rerank import SEAM_LIMIT, choose, peak_jerk, seam_frames, seam_jerk
    from kirin_core.motion.features import SLICES
    mask = join_mask(60, 20)
    seams = seam_frames(60, mask, tail=20)
    assert seams[8:23].all() and seams[38:].all() and not seams[:7].any() and not seams[23:38].any()
    assert not seam_frames(60, np.ones((1, 425))).any()                      # a path: held throughout, no seam
    trot = _synth([("trot", 3.0)])[:60]
    rot = SLICES["rotations_6d"]
    sit = _synth([("sit", 3.0)])[-1, rot]

    def snap(frame):                                     # one frame's pose pulled a third of the way to a sit
        g = trot.copy()
        g[frame, rot] = 0.7 * g[frame, rot] + 0.3 * sit
        return g
    at_seam, in_middle = snap(15), snap(30)
    draws = np.stack([trot, at_seam, in_middle])
    whole, near = peak_jerk(draws), seam_jerk(draws, seams)
    assert near[0] <= SEAM_LIMIT < near[1] and near[2] == pytest.approx(near[0], rel=1e-6), (whole, near)
    assert choose(np.array([0.2, 0.9]), 1, 2, whole[:2], near[:2])[0] == 0      # the snap at the join loses
    assert choose(np.array([0.2, 0.9]), 1, 2, whole[[0, 2]], near[[0, 2]])[0] == 1   # elsewhere the words rank
    assert choose(np.array([0.9, 0.2]), 1, 2, np.ones(2), np.array([1.4, 1.2]))[0] == 1   # none calm: the calmest
    # measured behind what the sequence already holds: a draw that starts in another pose than the frames before it
    # ends in jumps at the seam, which the draw alone cannot show
    lie = _synth([("lie_down", 3.0)])[-30:]
    head = np.arange(30) < 3                                                  # the seam: its first frames
    alone = seam_jerk(lie[None], head)[0]
    behind = seam_jerk(lie[None], head, trot[None, :30])[0]
    assert alone <= SEAM_LIMIT < behind, (alone, behind)


def test_a_sequence_keeps_its_joins_calm_on_both_sides(gen):
    """Each window of a sequence but the last asks the generator to keep the frames the next window will hold calm,
    and each after the first is judged at its join behind the frames before it."""
    from kirin_core.diffusion import direct as D
    seen = []

    class Spy:
        def conditions(self, *a, **k):
            return gen.conditions(*a, **k)

        def features(self, *a, **k):
            before = k.get("seam_before")
            seen.append((k.get("seam_tail", 0), None if before is None else before.shape[:2]))
            return gen.features(*a, **k)
    D.sequence_features(Spy(), [("A dog trots forward.", 2.0)] * 3, seed=5, say=QUIET, steps=4)
    ov = int(round(D.OVERLAP * 20))
    # each window after the first is measured behind the frames the sequence already has (less those it holds)
    assert seen == [(ov, None), (ov, (1, 40 - ov)), (0, (1, 80 - ov))]
