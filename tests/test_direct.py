"""Directing the animal (issue 23) with the shipped denoiser: inpainting holds what is known and only that; prompt
segments join into one motion longer than one window; the root follows a path and faces along it; a re-done range
keeps the rest of the take; an in-between starts and ends on its poses; bad specs are one sentence."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kirin_core.diffusion import direct as D
from kirin_core.motion.generated import FPS, decode_features, rest_from_features
from kirin_core.errors import KirinError
from kirin_core.motion.features import FEATURE_DIM, SLICES, encode, heading_yaw, initial_state

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "models" / "kirin_denoiser.onnx"
QUIET = lambda m: None  # noqa: E731


@pytest.fixture(scope="module")
def gen():
    if not SHIPPED.exists():
        pytest.skip("the shipped denoiser is not in models/")
    from kirin_core.diffusion.generate import Generator
    return Generator(threads=1)


def _clip(gen, feats, start=(0.0, 0.0, 0.0)):
    from kirin_core.body.model import load_default_model
    return decode_features(feats, rest_from_features(feats, load_default_model().rest_joints(None)), start=start)


def test_inpainting_holds_the_known_frames_and_only_those(gen):
    cond = gen.conditions("A dog walks forward.", None, QUIET)
    free = gen.features(cond, 3.0, seed=1)[0]
    other = gen.features(gen.conditions("A dog gallops.", None, QUIET), 3.0, seed=2)[0]
    mask = np.zeros((len(free), 1))
    mask[:20] = 1.0
    held = gen.features(cond, 3.0, seed=1, known=other, known_mask=mask)[0]
    np.testing.assert_allclose(held[:20], other[:20], atol=1e-9)
    assert np.abs(held[20:] - other[20:]).mean() > 1e-3 and np.abs(held - free).mean() > 1e-3
    with pytest.raises(KirinError, match="mask"):
        gen.features(cond, 3.0, known=other)


def test_segments_join_into_one_motion_longer_than_a_window(gen):
    segs = [("A dog trots forward.", 6.0), ("The dog walks slowly.", 6.0)]
    feats = D.sequence_features(gen, segs, seed=0, say=QUIET)
    assert feats.shape == (int(12 * FPS), FEATURE_DIM)
    first = D.sequence_features(gen, segs[:1], seed=0, say=QUIET)
    ov = int(D.OVERLAP * FPS)
    # the first window is kept up to the overlap, whose held half is the same frames exactly (no seam)
    np.testing.assert_allclose(feats[:len(first) - ov // 2], first[:len(first) - ov // 2], atol=1e-9)
    clip = _clip(gen, feats)
    assert clip.num_frames == 240
    step = np.linalg.norm(np.diff(clip.root_positions(), axis=0), axis=1)
    j = len(first) - ov
    assert step[j - 3:j + ov + 3].max() < 3 * np.percentile(step, 95) + 1e-6          # no jump at the join
    with pytest.raises(KirinError, match="at most"):
        D.sequence_features(gen, [("A dog walks.", 4.0), ("A dog trots.", 9.5)], say=QUIET)


def test_a_sequences_windows_keep_each_animals_stride_rate(gen):
    """Each window after the first draws new noise (its own seed) but the first window's stride rates, so an animal
    trotting across a join keeps its rate; the rate does change the motion."""
    class Spy:
        def __init__(self, g):
            self.g, self.seen = g, []

        def conditions(self, *a, **k):
            return self.g.conditions(*a, **k)

        def features(self, *a, **k):
            self.seen.append((k["seed"], k.get("rate_seed")))
            return self.g.features(*a, **k)
    spy = Spy(gen)
    D.sequence_features(spy, [("A dog trots forward.", 2.0)] * 3, seed=5, say=QUIET, steps=4)
    seeds, rates = zip(*spy.seen)
    assert len(set(seeds)) == 3 and rates == (None, 5, 5)
    cond = gen.conditions("A dog trots forward.", None, QUIET)
    a = gen.features(cond, 2.0, seed=1, steps=4)
    assert np.array_equal(a, gen.features(cond, 2.0, seed=1, steps=4, rate_seed=1))
    assert not np.allclose(a, gen.features(cond, 2.0, seed=1, steps=4, rate_seed=2))


def test_root_follows_the_path_and_faces_along_it(gen):
    u = np.linspace(0, 1, 30)
    pts = np.stack([2.0 * np.sin(np.pi * u), 6.0 * u], 1)          # a wide arc to the side, 6 m ahead
    feats, start = D.path_features(gen, "A dog trots along.", pts, seconds=5.0, seed=3, say=QUIET)
    clip = _clip(gen, feats, start)
    dense = np.stack([np.interp(np.linspace(0, 1, 500), u, pts[:, c]) for c in range(2)], 1)
    root = clip.root_positions()[:, :2]
    dist = np.linalg.norm(root[:, None] - dense[None], axis=2).min(1)
    assert dist.max() < 0.1                                         # on the path (metres)
    assert np.linalg.norm(root[-1] - pts[-1]) < 0.15 and np.linalg.norm(root[0] - pts[0]) < 0.15
    v = np.diff(root, axis=0)
    travel_yaw = np.arctan2(v[:, 0], -v[:, 1])
    body_yaw = heading_yaw(clip.rotation_matrices()[:-1, 0])
    err = np.abs((body_yaw - travel_yaw + np.pi) % (2 * np.pi) - np.pi)
    assert np.degrees(np.median(err)) < 20                          # facing along the path
    timed = np.c_[pts, np.linspace(0, 4.0, len(pts))]
    f2, _ = D.path_features(gen, "A dog trots along.", timed, seed=3, say=QUIET)
    assert len(f2) == int(4.0 * FPS)
    for bad, msg in ((pts[:1], "at least two"), (np.zeros((3, 2)), "one place"),
                     (np.c_[pts, np.zeros(len(pts))], "increase"), (np.c_[pts * 10, np.linspace(0, 30, 30)], "at most")):
        with pytest.raises(KirinError, match=msg):
            D.path_features(gen, "x", bad, seconds=5.0, say=QUIET)


def test_a_path_without_times_or_seconds_is_walked_at_the_prompts_pace(gen):
    said = []
    pts = np.array([[0.0, 0.0], [0.0, -3.0], [2.0, -5.0]])
    feats, start = D.path_features(gen, "A dog trots along.", pts, None, seed=1, say=said.append)
    free = gen.features(gen.conditions("A dog trots along.", None, QUIET), 4.0, seed=1)[0]
    speed = np.linalg.norm(free[:-1, SLICES["root_velocity"]], axis=1).mean()
    length = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
    assert abs(len(feats) / FPS - length / speed) < 0.1 and "prompt's pace" in said[-1]
    with pytest.raises(KirinError, match="does not travel"):
        D.path_features(gen, "A dog lies on the ground.", pts, None, seed=1, say=QUIET)
    for bad in (np.array([[0.0, 0.0], [np.nan, 1.0]]), [[0, 0], [1, 2, 3, 4]], "north"):
        with pytest.raises(KirinError, match="at least two finite"):
            D.path_features(gen, "A dog trots along.", bad, None, say=QUIET)


def test_redo_keeps_the_rest_of_the_take_and_inbetween_hits_its_poses(gen):
    base = gen.features(gen.conditions("A dog walks forward.", None, QUIET), 6.0, seed=4)[0]
    take = _clip(gen, base)
    feats, start = D.redo_features(gen, "A dog trots forward.", take, 2.0, 3.5, seed=9, say=QUIET)
    ref = encode(take)
    fa, fb = int(2.0 * FPS), int(3.5 * FPS)
    np.testing.assert_allclose(feats[:fa], ref[:fa], atol=1e-9)
    np.testing.assert_allclose(feats[fb:], ref[fb:], atol=1e-9)
    assert np.abs(feats[fa + 8:fb - 8] - ref[fa + 8:fb - 8]).mean() > 1e-3
    with pytest.raises(KirinError, match="not inside"):
        D.redo_features(gen, "x", take, 5.0, 9.0, say=QUIET)

    a = _clip(gen, gen.features(gen.conditions("A dog trots forward.", None, QUIET), 2.0, seed=5)[0])
    b = _clip(gen, gen.features(gen.conditions("A dog sits.", None, QUIET), 2.0, seed=6)[0])
    ib, start = D.inbetween_features(gen, "The dog slows and sits down.", a, b, 3.0, seed=7, say=QUIET)
    np.testing.assert_allclose(ib[0], encode(a)[-1], atol=1e-9)
    np.testing.assert_allclose(ib[-1], encode(b)[0], atol=1e-9)
    clip = _clip(gen, ib, start)
    np.testing.assert_allclose(clip.root_positions()[0], a.root_positions()[-1], atol=1e-6)   # where a ends
    sl = SLICES["rotations_6d"]
    np.testing.assert_allclose(encode(clip)[-1, sl], encode(b)[0, sl], atol=1e-6)
    # no jolt where it leaves a and arrives at b: the peak joint acceleration across each end under the data's p99
    from kirin_core.diffusion.bench_direct import data_accel_p99
    b_there = _clip(gen, encode(b), initial_state(clip.copy(rotations=clip.rotations[-1:],
                                                            root_translation=clip.root_translation[-1:])))
    whole = np.concatenate([a.joint_positions()[-3:], clip.joint_positions()[1:-1], b_there.joint_positions()[:3]])
    jolt = np.linalg.norm(np.diff(whole, 2, axis=0), axis=2).max(1) * FPS ** 2 / clip.body_length()
    assert max(jolt[:4].max(), jolt[-4:].max()) < data_accel_p99()


def test_kirin_direct_cli_writes_one_clip_and_refuses_bad_specs(gen, tmp_path, capsys):
    from kirin_core import cli
    spec = tmp_path / "seq.json"
    spec.write_text(json.dumps({"segments": [{"prompt": "A dog trots forward.", "seconds": 3},
                                             {"prompt": "The dog lies down.", "seconds": 3}], "seed": 2}))
    out = tmp_path / "seq.npz"
    assert cli.main(["direct", str(spec), "--out", str(out)]) == 0
    from kirin_core.motion.clip import load_clip
    clip = load_clip(out)
    assert clip.num_frames == 120 and "Then" in clip.captions[0]
    capsys.readouterr()
    bad = {"a.json": {"segments": [], "path": [[0, 0], [1, 1]]}, "b.json": {"segments": [{"prompt": 3}]},
           "c.json": {"path": [[0, 0], [1, 1]], "speed": 3}, "d.json": [1, 2], "e.json": {"redo": {"clip": "x.npz"}},
           "g.json": {"path": [[0, 0], [1]], "seconds": 3}, "h.json": {"path": [[0, 0], [1, 1]], "seconds": 3,
                                                                      "seed": -4}}
    for name, body in bad.items():
        (tmp_path / name).write_text(json.dumps(body))
        target = tmp_path / f"{name}.npz"
        assert cli.main(["direct", str(tmp_path / name), "--out", str(target)]) == 2, name
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("kirin: ") and "Traceback" not in err[0], (name, err)
        assert not target.exists()
    (tmp_path / "f.json").write_text("{not json")
    assert cli.main(["direct", str(tmp_path / "f.json"), "--out", str(tmp_path / "f.npz")]) == 2
    assert "not a JSON direct spec" in capsys.readouterr().err


def test_marks_put_the_animal_there_facing_that_way_in_that_pose(gen):
    marks = D.check_marks([{"time": 2.5, "at": [1.5, -2.5]}, {"time": 5.0, "at": [3.0, -3.0], "facing": 90},
                           {"time": 4.0, "pose": {"clip": "x"}}], D._frames(6.0))
    sit = gen.features(gen.conditions("A dog sits.", None, QUIET), 3.0, seed=1)[0]
    feats = D.marks_features(gen, "A dog walks.", 6.0, marks, seed=2, poses={2: sit[-1]}, say=QUIET)
    clip = _clip(gen, feats)
    root = clip.root_positions()[:, :2]
    np.testing.assert_allclose(root[50], [1.5, -2.5], atol=1e-6)
    np.testing.assert_allclose(root[100], [3.0, -3.0], atol=1e-6)
    assert abs(np.degrees(heading_yaw(clip.rotation_matrices()[100, 0])) - 90) < 1.0
    sl = SLICES["rotations_6d"]
    np.testing.assert_allclose(feats[80, sl], sit[-1, sl], atol=1e-9)
    for bad, msg in (([{"time": 9.0, "at": [0, 0]}], "outside"), ([{"time": 1.0}], "nothing to hit"),
                     ([{"time": 1.0, "at": [0]}], "two numbers"), ([], "list")):
        with pytest.raises(KirinError, match=msg):
            D.check_marks(bad, D._frames(6.0))


def test_join_two_takes_keeps_both_and_transitions(gen):
    a = _clip(gen, gen.features(gen.conditions("A dog trots forward.", None, QUIET), 3.0, seed=1)[0])
    b = _clip(gen, gen.features(gen.conditions("A dog sits.", None, QUIET), 3.0, seed=2)[0])
    feats, start = D.join_features(gen, "The dog slows down and sits.", a, b, seconds=2.0, seed=3, say=QUIET)
    ov = int(D.OVERLAP * FPS)
    assert len(feats) == 60 - ov + (ov + 40 + ov) + 60 - ov
    fa, fb = encode(a), encode(b)
    np.testing.assert_allclose(feats[:60 - ov // 2], fa[:60 - ov // 2], atol=1e-9)      # the first take kept
    np.testing.assert_allclose(feats[-(60 - ov // 2):], fb[-(60 - ov // 2):], atol=1e-9)  # and the second
    with pytest.raises(KirinError, match="at most"):
        D.join_features(gen, "x", a, b, seconds=9.0, say=QUIET)


def test_a_path_too_fast_or_tight_is_taken_at_the_pace_the_body_allows_or_refused():
    from kirin_core.diffusion.paths import path_root_features, path_slowdown
    from kirin_core.diffusion.prompt_limits import MAX_FROUDE, leg_length_for
    leg = leg_length_for("A dog trots along.")[0]
    v_max = np.sqrt(MAX_FROUDE * 9.81 * leg)
    said = []
    easy, _ = path_root_features(np.array([[0.0, 0.0], [0.0, -4.0]]), 3.0, leg, said.append)
    assert len(easy) == 60 and not said                                  # 1.3 m/s: as asked, nothing said
    fast, _ = path_root_features(np.array([[0.0, 0.0], [0.0, -30.0]]), 3.0, leg, said.append)
    assert len(said) == 1 and "too fast or too tight" in said[0]
    assert np.abs(fast[:, 2]).max() <= v_max * 1.02 and len(fast) > 60   # the same 30 m, slower, longer
    u = np.linspace(0, 1, 60)
    circle = np.stack([np.cos(2 * np.pi * u) - 1, np.sin(2 * np.pi * u)], 1)   # 1 m radius in 2 s: ~1 g
    tight, _ = path_root_features(circle, 1.5, leg, said.append)
    lateral = np.linalg.norm(tight[:, 1:], axis=1) * np.abs(tight[:, 0])
    assert len(said) == 2 and lateral.max() <= 9.81 * 1.05
    assert path_slowdown(np.array([[0.0, -1.0], [0.0, -1.0]]), np.zeros(2), leg) == 1.0
    with pytest.raises(KirinError, match="too fast or too tight.*at most 10 s"):
        path_root_features(np.array([[0.0, 0.0], [0.0, -80.0]]), 3.0, leg, said.append)


def test_marks_that_contradict_or_cannot_be_reached_are_refused():
    with pytest.raises(KirinError, match="Marks 1 and 2 are both at 2 s"):
        D.check_marks([{"time": 2.0, "at": [1.0, 0.0]}, {"time": 2.0, "at": [0.0, 1.0]}], D._frames(6.0))
    with pytest.raises(KirinError, match="Marks 1 and 2 are both at 2 s"):
        D.check_marks([{"time": 2.0, "facing": 0}, {"time": 2.0, "facing": 90}], D._frames(6.0))
    same = D.check_marks([{"time": 2.0, "at": [1.0, 0.0]}, {"time": 2.0, "facing": 90}], D._frames(6.0))
    assert len(same) == 2                                              # a place and a heading at one time agree
    far = D.check_marks([{"time": 1.0, "at": [0.0, -1.0]}, {"time": 2.0, "at": [0.0, -40.0]}], D._frames(6.0))
    with pytest.raises(KirinError, match="Mark 2 is 39.0 m from where the animal is 1 s before it"):
        D.check_marks_reachable(far, (0.0, 0.0, 0.0), 0.35)
    D.check_marks_reachable(far[:1], (0.0, 0.0, 0.0), 0.35)            # 1 m in 1 s: fine
