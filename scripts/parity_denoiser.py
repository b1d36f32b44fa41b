"""ONNX vs torch parity of a trained denoiser (the MODEL_CARD's "Parity" line): one step on random inputs, and a full
seeded guided sampling run decoded to joint positions (in body lengths), for a locomotion prompt and for a jump
prompt (whose variations that draw a jump take the sampler's flight-guidance rows).

    .venv/bin/python scripts/parity_denoiser.py CHECKPOINT.pt [--model models/kirin_denoiser.onnx]
"""
from __future__ import annotations

import argparse

import numpy as np

from kirin_core.diffusion.generate import Generator
from kirin_core.diffusion.sampler import FLIGHT_GUIDANCE, clock_feed, flight_feed, guided_batch, sample_features
from kirin_core.motion.generated import decode_features
from kirin_core.diffusion.train import TorchStep, load_checkpoint_model


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--model", default=None)
    ap.add_argument("--frames", type=int, default=80)
    args = ap.parse_args()
    gen = Generator(args.model, threads=1)
    onnx = gen.denoiser
    model, stats, meta = load_checkpoint_model(args.checkpoint)
    torch_step = TorchStep(model, meta.get("gait_clock"), meta.get("flight_prior"), meta.get("turn_prior"),
                           meta.get("stay_prior"))
    cond = gen.conditions("A wolf trots forward and then turns to its left.", None, say=lambda m: None)
    rng = np.random.default_rng(0)
    k, t = 2, args.frames
    feed = dict(guided_batch(cond, k), x_t=rng.standard_normal((2 * k, t, 425)).astype(np.float32),
                t=np.array([999, 500, 999, 500], np.float32), frame_mask=np.ones((2 * k, t), np.float32))
    if onnx.takes_phase:
        feed.update(clock_feed(rng.random((k, t)), np.ones((k, t))))
    if onnx.takes_flight:
        feed.update(flight_feed(onnx.flight_prior, cond, t, 0, k))
    step = float(np.abs(onnx(feed) - torch_step(feed)).max())
    print(f"one step: max |onnx - torch| = {step:.2e}")
    rest = _rest()
    for prompt in ("A wolf trots forward and then turns to its left.", "The wolf takes a run and jumps over a log."):
        cond = gen.conditions(prompt, None, say=lambda m: None)
        fo = onnx.sample(cond, t, seed=3, variations=k)
        ft = sample_features(torch_step, stats, cond, t, seed=3, variations=k,
                             steps=int(onnx.meta["schedule"]["sample_steps"]),
                             method=str(onnx.meta["schedule"].get("method", "ddpm")),
                             guidance_rescale=float(onnx.meta.get("guidance_rescale", 0.0)),
                             guidance=float(onnx.meta.get("guidance", 1.5)),
                             flight_guidance=float(onnx.meta.get("flight_guidance", FLIGHT_GUIDANCE)))
        worst = 0.0
        for i in range(k):
            a = decode_features(fo[i], rest).joint_positions()
            b = decode_features(ft[i], rest).joint_positions()
            worst = max(worst, float(np.abs(a - b).max() / _bl(rest)))
        print(f"\"{prompt}\": {k} seeded {onnx.meta['schedule']['sample_steps']}-step guided runs, decoded joints: "
              f"max difference {worst:.2e} body lengths")


def _rest() -> np.ndarray:
    from kirin_core.body.model import load_default_model
    return load_default_model().rest_joints("wolf")


def _bl(rest: np.ndarray) -> float:
    from kirin_core.body.model import body_length
    return float(body_length(rest))


if __name__ == "__main__":
    main()
