"""The generation request (issue 21): checked once where it is made (CLI, batch, operator), passed down; the pipeline
owns the length limits; no pipeline <-> diffusion.generate import in either direction but pipeline -> generate."""
from __future__ import annotations

import argparse
import ast
from pathlib import Path

import numpy as np
import pytest

from kirin_core import pipeline, request
from kirin_core.errors import KirinError
from kirin_core.request import GenerationRequest

ROOT = Path(__file__).resolve().parents[1]


def test_a_request_is_normalised_when_made(tmp_path):
    img = tmp_path / "a.png"
    img.write_bytes(b"png")
    r = GenerationRequest(prompt="  A dog\n trots  ", image=str(img), seconds=12, seed=3.0, guidance=2,
                          variations=2.0, steps=10.0)
    assert (r.prompt, r.image, r.seconds, r.seed, r.guidance, r.variations, r.steps) == \
        ("A dog trots", str(img), 12.0, 3, 2.0, 2, 10)
    assert type(r.seed) is int and type(r.variations) is int and r.mode == "text+image"
    assert GenerationRequest(prompt="x").guidance is None and GenerationRequest(image=str(img)).mode == "image"
    with pytest.raises(Exception):
        r.seed = 4                                               # frozen: what was checked stays checked


@pytest.mark.parametrize("kw, phrase", [
    (dict(prompt="  "), "prompt is empty"), (dict(prompt=3), "must be text"),
    (dict(prompt="x", image="/nope/a.png"), "does not exist"),
    (dict(prompt="x", guidance=0), "above 0"), (dict(prompt="x", guidance=1e9), "at most 20"),
    (dict(prompt="x", guidance=float("nan")), "finite number"),
    (dict(prompt="x", flight_guidance=-1), "flight guidance must be from 0 to"),
    (dict(prompt="x", variations=0), "from 1 to 16"), (dict(prompt="x", variations=1.5), "whole number"),
    (dict(prompt="x", seed=-1), "seed must be a whole number"), (dict(prompt="x", steps=0), "sampling steps"),
    (dict(prompt="x", seconds=float("nan")), "number of seconds"), (dict(prompt="x", seconds="abc"), "number of seconds"),
])
def test_bad_requests_are_one_sentence(kw, phrase):
    with pytest.raises(KirinError, match=phrase) as e:
        GenerationRequest(**kw)
    assert str(e.value).count("\n") == 0 and str(e.value).endswith(".")


def test_the_sampler_applies_the_same_rules_with_the_same_words():
    from kirin_core.diffusion.sampler import MAX_SECONDS
    assert MAX_SECONDS == request.MAX_SECONDS == pipeline.MAX_SECONDS
    for check, bad in ((request.check_guidance, 0.0), (request.check_flight_guidance, -1.0),
                       (request.check_variations, 0)):
        with pytest.raises(KirinError) as a:
            check(bad)
        with pytest.raises(KirinError) as b:
            request.check_generation_inputs("x", None, **{check.__name__.removeprefix("check_"): bad})
        assert str(a.value) == str(b.value)


def test_the_pipeline_clamps_the_length_and_says_so():
    said = []
    assert pipeline.clamp_seconds(14, said.append) == 10.0 and pipeline.clamp_seconds(-3, said.append) == 1.0
    assert pipeline.clamp_seconds(4.5, said.append) == 4.5
    assert said == ["kirin: 14 s is longer than the model's 10 s; generating 10 s.",
                    "kirin: -3 s is shorter than 1 s; generating 1 s."]


class _Clip:
    duration = 2.0


class _FakeGenerator:
    def __init__(self, model=None):
        self.calls = []

    def conditions(self, prompt, image, say):
        self.calls.append(("conditions", prompt, image))
        from kirin_core.diffusion.sampler import Conditions
        return Conditions(np.zeros((1, 2, 384)), np.ones((1, 2)), None)

    def features(self, cond, seconds, **kw):
        self.calls.append(("features", seconds, kw))
        return np.zeros((kw["variations"], 4, 3))

    def clips(self, feats, skeleton, prompt="", lock=True, progress=None, fps=None):
        self.calls.append(("clips", fps))
        return [_Clip() for _ in feats]


def test_the_cli_checks_its_request_once_and_passes_it_down(monkeypatch, tmp_path, capsys):
    from kirin_core.diffusion import generate as gen_mod
    runs, saved = [], []
    real = request.check_generation_inputs
    monkeypatch.setattr(request, "check_generation_inputs", lambda *a, **k: runs.append(a) or real(*a, **k))
    fake = _FakeGenerator()
    monkeypatch.setattr(gen_mod, "Generator", lambda model=None: fake)
    monkeypatch.setattr(gen_mod, "save_clip", lambda c, p, o: saved.append(p))
    args = argparse.Namespace(prompt="A  cat trots.", image=None, seconds=14.0, seed=3, guidance=None,
                              flight_guidance=None, variations=2, steps=None, method=None, skeleton="generated",
                              no_foot_lock=False, model=None, out=str(tmp_path / "a.npz"), overwrite=False, fps=24)
    assert pipeline.cli_generate(args) == 0
    assert len(runs) == 1                                    # once per request (it ran twice before)
    assert fake.calls[0] == ("conditions", "A cat trots.", None)
    assert fake.calls[1][1] == 10.0 and fake.calls[1][2]["seed"] == 3 and fake.calls[1][2]["variations"] == 2
    assert [p.name for p in saved] == ["a_00.npz", "a_01.npz"]
    assert fake.calls[2] == ("clips", 24.0)                  # the frame rate reaches the decoding
    assert "generating 10 s" in capsys.readouterr().err


def test_generate_runs_a_request_without_checking_it_again(monkeypatch):
    r = GenerationRequest(prompt="a dog trots", seconds=2.0)
    monkeypatch.setattr(request, "check_generation_inputs", lambda *a, **k: pytest.fail("checked again"))
    clips, cond = pipeline.generate(r, _FakeGenerator(), say=lambda m: None)
    assert len(clips) == 1 and cond.mode == "text"


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            out.add(("." * node.level) + (node.module or ""))
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def test_no_pipeline_generate_circle_and_no_dead_steps():
    gen = _imports(ROOT / "kirin_core" / "diffusion" / "generate.py")
    assert not any(m.endswith("pipeline") for m in gen), gen              # generate never calls back up
    req = _imports(ROOT / "kirin_core" / "request.py")
    assert {m.lstrip(".") for m in req} <= {"__future__", "math", "os", "dataclasses", "errors", "fileio"}, req
    assert not hasattr(pipeline, "rig_mesh") and not hasattr(pipeline, "clip_onto_rig")
    assert not hasattr(gen_module(), "clamp_seconds")


def gen_module():
    from kirin_core.diffusion import generate
    return generate


def test_a_frame_rate_to_write_at_is_checked_in_one_sentence():
    from kirin_core.request import MAX_FPS, check_fps
    assert check_fps(30) == 30.0 and check_fps("24") == 24.0
    for bad in (0, -5, MAX_FPS + 1, float("nan"), "fast", None):
        with pytest.raises(KirinError, match="frame rate must be a number of frames per second from 1 to"):
            check_fps(bad)
