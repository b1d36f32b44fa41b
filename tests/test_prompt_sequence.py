"""Prompts of one action after another (issue 17, sequences): read into clauses in time order, each with its subject,
and generated through kirin generate's path as one joined window per action."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kirin_core.diffusion.prompt_sequence import MIN_SEGMENT_SECONDS, sequence_parts, split_clauses, subject_of

SHIPPED = Path(__file__).resolve().parents[1] / "models" / "kirin_denoiser.onnx"


@pytest.mark.parametrize("prompt, parts", [
    ("A dog trots forward, then stops and looks around.", ["A dog trots forward.", "The dog stops and looks around."]),
    ("The horse walks slowly and then turns left.", ["The horse walks slowly.", "The horse turns left."]),
    ("A cat sits before lying down.", ["A cat sits.", "The cat, lying down."]),
    ("A horse gallops, followed by rearing up.", ["A horse gallops.", "The horse, rearing up."]),
    ("The dog rolls over on the ground. It stands up. After that it stalks forward.",
     ["The dog rolls over on the ground.", "The dog stands up.", "The dog stalks forward."]),
    ("A dog does a roll, and then rises, then sneaks forward.",         # "does" is not "doe" + s
     ["A dog does a roll.", "The dog rises.", "The dog sneaks forward."]),
    ("A big grey wolf lies down after running around.",                 # "after": the other way round
     ["The big grey wolf, running around.", "A big grey wolf lies down."]),
    ("The sled dog walks, then sits.", ["The sled dog walks.", "The sled dog sits."]),
])
def test_a_sequence_is_read_in_time_order_with_its_subject(prompt, parts):
    got = sequence_parts(prompt, 6.0)
    assert [p for p, _ in got] == parts
    assert all(abs(s - 6.0 / len(parts)) < 1e-9 for _, s in got)


@pytest.mark.parametrize("prompt", ["A dog trots forward.", "A dog wags its tail while standing still.",
                                    "A fox trots and turns right.", "Mr. Dog trots.", "Then the dog walks.", "", None])
def test_one_action_is_not_a_sequence(prompt):
    assert sequence_parts(prompt, 6.0) is None


def test_a_short_take_keeps_the_last_actions_together():
    prompt = "A dog walks, then trots, then gallops, then stops."
    assert len(split_clauses(prompt)) == 4
    parts = sequence_parts(prompt, 3 * MIN_SEGMENT_SECONDS)
    assert [p for p, _ in parts] == ["A dog walks.", "The dog trots.", "The dog gallops, then stops."]
    assert sequence_parts(prompt, 1.9 * MIN_SEGMENT_SECONDS) is None       # no room for two windows


def test_subject():
    assert subject_of("a big grey wolf runs") == "the big grey wolf"
    assert subject_of("the zebra stays put") == "the zebra"
    assert subject_of("an okapi ambles") == "the okapi"           # not a word we know: the noun after the article
    assert subject_of("running around") is None


@pytest.fixture(scope="module")
def gen():
    if not SHIPPED.exists():
        pytest.skip("the shipped denoiser is not in models/")
    from kirin_core.diffusion.generate import Generator
    return Generator(threads=1)


def test_a_sequence_prompt_is_generated_as_joined_windows(gen):
    from kirin_core.diffusion import direct
    from kirin_core.eval.heldout import _part, state_ok
    from kirin_core.eval.realism import analyse
    from kirin_core.pipeline import generate_clips
    said, fractions = [], []
    prompt = "A dog trots forward, then lies down."
    clips, _ = generate_clips(gen, prompt, None, 5.0, seed=0, variations=2, say=said.append,
                              progress=lambda f, m: fractions.append(f))
    assert len(clips) == 2 and all(c.num_frames == 100 for c in clips)
    assert any("2 actions one after another" in m and "'The dog lies down.'" in m for m in said)
    assert np.all(np.diff(fractions) >= 0) and fractions[-1] == 1.0 and len(fractions) > 20   # every step reported
    feats = direct.sequence_features(gen, sequence_parts(prompt, 5.0), seed=0, say=lambda m: None, variations=2)
    whole, _ = generate_clips(gen, prompt, None, 5.0, seed=0, variations=2, say=lambda m: None, compose=False)
    for c, w in zip(clips, whole):
        assert state_ok(analyse(_part(c, 0.0, 0.4)), "moves") and state_ok(analyse(_part(c, 0.7, 1.0)), "lie")
        assert np.abs(c.root_translation - w.root_translation).max() > 1e-3    # not the one-window sample
    assert feats.shape[:2] == (2, 100)


def test_kirin_generate_says_how_it_read_the_prompt_and_can_keep_it_whole(gen, tmp_path, capsys):
    import argparse
    from kirin_core.motion.clip import load_clip
    from kirin_core.pipeline import cli_generate
    for whole in (False, True):
        out = tmp_path / f"c{int(whole)}.npz"
        args = argparse.Namespace(prompt="A dog trots forward, then lies down.", image=None, seconds=4.0, seed=0,
                                  guidance=None, variations=1, steps=None, flight_guidance=None, method=None,
                                  skeleton="generated", no_foot_lock=False, whole_prompt=whole, model=None,
                                  out=str(out), overwrite=False)
        assert cli_generate(args) == 0 and load_clip(out).num_frames == 80
        said = capsys.readouterr().err
        assert ("2 actions one after another" in said) == (not whole)
