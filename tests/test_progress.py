"""Progress that reflects work done (issue 22): the template fit reports after every Levenberg–Marquardt iteration of
every stage, never goes back, and fits exactly as without a progress callback; generation reports encoding, every
sampling step and every decoded clip, and a callback that raises stops it (how Esc cancels)."""
from __future__ import annotations

import numpy as np
import pytest

from kirin_core import pipeline
from kirin_core.rig.fit import FitConfig, fit_template

SMALL = dict(n_samples=800, n_template=600, scan_template=300, scan_samples=400, mid_template=400, mid_samples=500,
             fine_iterations=8, polish_iterations=4, scan_keep=6, coarse_iterations=4)


@pytest.fixture(scope="module")
def model():
    from kirin_core.body.model import default_model_path, load_default_model
    if not default_model_path().exists():
        pytest.skip("the shipped template is not built")
    return load_default_model()


def test_fit_progress_moves_every_iteration_and_changes_nothing(model):
    pts = model.shaped_vertices("husky")
    cfg = FitConfig(**SMALL)
    seen = []
    with_progress = fit_template(model, pts, cfg, progress=lambda f, m: seen.append((f, m)))
    without = fit_template(model, pts, cfg)
    assert with_progress.residual == without.residual and np.array_equal(with_progress.beta, without.beta)
    fr = [f for f, _ in seen]
    assert fr == sorted(fr) and fr[-1] == 1.0 and 0.0 <= fr[0] < 0.05
    msgs = [m for _, m in seen]
    for stage in ("ranking orientation", "orientation 1/", "refining orientation", "shape start",
                  "fitting the pose", "polishing the fit"):
        assert any(m.startswith(stage) for m in msgs), stage
    iters = [m for m in msgs if "(iteration" in m]
    assert len(iters) > 50                                  # one report per iteration, not one per stage
    assert len(set(fr)) > 50


class _FakeGenerator:
    """Stands in for diffusion.generate.Generator: the stages call back like the real one."""

    def conditions(self, prompt, image, say):
        return "cond"

    def features(self, cond, seconds, progress=None, **kw):
        for i in range(10):
            if progress:
                progress(i + 1, 10)
        return np.zeros((kw["variations"], 4, 3))

    def clips(self, feats, skeleton, prompt="", lock=True, progress=None, fps=None):
        for k in range(len(feats)):
            if progress:
                progress(k + 1, len(feats))
        return ["clip"] * len(feats)


def test_generate_progress_spans_its_stages():
    seen = []
    clips, _ = pipeline.generate_clips(_FakeGenerator(), "a dog trots", None, 2.0, variations=3, say=lambda m: None,
                                       progress=lambda f, m: seen.append((f, m)))
    assert clips == ["clip"] * 3
    fr = [f for f, _ in seen]
    assert fr == sorted(fr) and fr[0] == 0.0 and fr[-1] == 1.0
    msgs = [m for _, m in seen]
    assert msgs[0] == "encoding the prompt" and "sampling step 10/10" in msgs and msgs[-1] == "decoded take 3/3"
    (_, c1), (s0, s1), (d0, _) = pipeline.GENERATE_STAGES.values()
    assert (s1, "sampling step 10/10") in seen and c1 == s0 and s1 == d0


def test_a_raising_callback_stops_generation():
    class Stop(Exception):
        pass

    def stop_at_step_3(f, m):
        if m == "sampling step 3/10":
            raise Stop()
    with pytest.raises(Stop):
        pipeline.generate_clips(_FakeGenerator(), "a dog trots", None, 2.0, say=lambda m: None,
                                progress=stop_at_step_3)
