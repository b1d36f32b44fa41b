"""The stay prior (kirin_core.motion.stays): whether a prompt keeps the animal in place, and the projection that
scales a staying variation's ground velocity so its root path stays within the drawn length."""
from __future__ import annotations

import numpy as np
import pytest

from kirin_core.errors import KirinError
from kirin_core.motion.features import FEATURE_DIM, SLICES
from kirin_core.motion.generated import FPS
from kirin_core.motion.stays import (MIN_STAY_PATH, STAY_CONFIDENCE, STAY_LEGS, StayPrior, root_path_legs,
                                     stay_projection)

SV, JP = SLICES["root_velocity"], SLICES["joint_positions"]


def _features(k: int, t: int, speed: float) -> np.ndarray:
    """K clips of T frames walking forward at ``speed`` m/s on a skeleton with legs about 0.5 m long."""
    from kirin_core.body.model import load_default_model
    rest = load_default_model().rest_joints(None)
    f = np.zeros((k, t, FEATURE_DIM))
    f[:, :, JP] = (rest[1:] - rest[0]).reshape(-1)
    f[:, :, SV.start + 1] = -speed
    return f


def test_prior_says_stay_only_when_confident_and_round_trips():
    rng = np.random.default_rng(0)
    x = rng.standard_normal((800, 10))
    path = np.where(x[:, 0] > 0, 0.01 * rng.random(800), 5.0 + rng.random(800))   # "stands" / "walks"
    prior = StayPrior.fit(x, path, iters=300)
    stand, walk, unsure = np.r_[4.0, np.zeros(9)], np.r_[-4.0, np.zeros(9)], np.zeros(10)
    assert prior.probabilities(stand)[0] >= STAY_CONFIDENCE and prior.probabilities(walk)[0] < 0.1
    assert 0.2 < prior.probabilities(unsure)[0] < STAY_CONFIDENCE
    assert prior.quartiles[0, 2] < STAY_LEGS < prior.quartiles[1, 0]
    draws = [prior.draw(stand, np.random.default_rng(i)) for i in range(10)]
    assert all(MIN_STAY_PATH <= d <= max(prior.quartiles[0, 2], MIN_STAY_PATH) for d in draws)
    assert all(np.isinf(prior.draw(p, np.random.default_rng(0))) for p in (walk, unsure, None))
    back = StayPrior.from_dict(prior.to_dict())
    np.testing.assert_allclose(back.probabilities(stand), prior.probabilities(stand))
    with pytest.raises(KirinError, match="stay prior"):
        StayPrior.from_dict({**prior.to_dict(), "edges": [1.0]})


def test_projection_holds_a_staying_variation_and_leaves_a_moving_one():
    f = _features(2, 41, 0.8)
    leg_path = root_path_legs(f[0], FPS)
    assert leg_path > 2.0                                     # 2 s at 0.8 m/s: several leg lengths
    g = stay_projection(np.array([0.1, np.inf]), FPS)(f)
    assert abs(root_path_legs(g[0], FPS) - 0.1) < 1e-9
    np.testing.assert_allclose(g[1], f[1])
    np.testing.assert_allclose(np.delete(g[0], np.r_[SV], axis=-1), np.delete(f[0], np.r_[SV], axis=-1))
    small = _features(1, 41, 0.001)                           # already within the cap: untouched
    np.testing.assert_allclose(stay_projection(np.array([0.1]), FPS)(small), small)
    free = np.zeros(f.shape[:2], bool)
    free[:, 10:] = True                                       # a sequence window: its first frames are held
    h = stay_projection(np.array([0.1, np.inf]), FPS, free)(f)
    np.testing.assert_allclose(h[:, :10], f[:, :10])
    assert abs(root_path_legs(h[0, 10:], FPS) - 0.1) < 1e-9


def test_the_sampler_holds_a_staying_variation_with_the_shipped_network():
    """The shipped json carries no stay prior (MODEL_CARD, fifth round: measured, not adopted); one that says "stay"
    to every prompt, put on the shipped denoiser, holds even a trot in place, and without it the trot travels."""
    from kirin_core.diffusion.generate import Generator
    from kirin_core.diffusion.sampler import STAY_STREAM, pooled_text
    from kirin_core.diffusion.conditions import TEXT_DIM
    gen = Generator(None, threads=1)
    cond = gen.conditions("A dog trots forward.", None, say=lambda m: None)
    free = gen.features(cond, 3.0, seed=2, variations=2)
    assert all(root_path_legs(fk, FPS) > 2.0 for fk in free)
    q = np.array([[0.001, 0.002, 0.004], [5.0, 10.0, 20.0]])
    gen.denoiser.stay_prior = StayPrior(weight=np.zeros((TEXT_DIM, 2)), bias=np.array([8.0, 0.0]),
                                        marginal=np.array([0.5, 0.5]), quartiles=q)
    try:
        held = gen.features(cond, 3.0, seed=2, variations=2)
    finally:
        gen.denoiser.stay_prior = None
    rng = np.random.default_rng([2, STAY_STREAM])
    caps = [StayPrior(weight=np.zeros((TEXT_DIM, 2)), bias=np.array([8.0, 0.0]), marginal=np.array([0.5, 0.5]),
                      quartiles=q).draw(pooled_text(cond), rng) for _ in range(2)]
    assert caps == [MIN_STAY_PATH, MIN_STAY_PATH]
    assert all(root_path_legs(fk, FPS) <= MIN_STAY_PATH + 1e-9 for fk in held)
