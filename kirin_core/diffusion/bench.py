"""``kirin bench generate [--json]``: the speed of the run-time path, with its ratios, measured in one run.

One "generation" = a 4-second motion: tokenise and encode the prompt, encode the image, 50 guided denoiser steps
(conditional and unconditional rows of every candidate in one ONNX call per step; the default best of 4,
:mod:`kirin_core.diffusion.rerank`, against one draw as a ratio), score the candidates, decode to a clip.
Reported: its median over ``--repeats`` runs, and the same sampling with the torch denoiser (the weights of
``--checkpoint`` when given, else a torch model of the same architecture with random weights: speed depends on the
architecture only) and with 1000-step DDPM through ONNX, as ratios. torch is imported only for that comparison. A
jump prompt is timed too: its variations that draw a jump add one denoiser row each on the noisier steps (the
sampler's flight guidance), the slowest prompts there are.
"""
from __future__ import annotations

import json
import os
import statistics
import time
from pathlib import Path

import numpy as np

from ..errors import KirinError

PROMPT = "A wolf trots forward at a steady pace, then turns left and walks."
JUMP_PROMPT = "The wolf takes a run and jumps over a log."


def _default_image() -> Path:
    from ..data.images import default_folder, image_paths
    ps = image_paths(default_folder(), "wolf")
    if not ps:
        raise KirinError("No reference image found under data/images/wolf for the benchmark.")
    return ps[0]


def run(model: str | None = None, repeats: int = 5, seconds: float = 4.0, steps: int = 50, threads: int | None = None,
        checkpoint: str | None = None, image: str | None = None, torch_repeats: int = 1, full_ddpm: bool = True) -> dict:
    from .generate import Generator
    from ..motion.generated import FPS
    from .sampler import sample_features
    gen = Generator(model, threads)
    img = str(image or _default_image())
    frames = int(round(seconds * FPS))

    def once(prompt=PROMPT, candidates=None):
        t0 = time.perf_counter()
        cond = gen.conditions(prompt, img, say=lambda m: None)
        t1 = time.perf_counter()
        feats = gen.features(cond, seconds, seed=0, steps=steps, candidates=candidates)
        t2 = time.perf_counter()
        gen.clips(feats, "generated", prompt=prompt)
        t3 = time.perf_counter()
        return t3 - t0, t1 - t0, t2 - t1, t3 - t2, cond

    once()                                     # warm-up (session allocations)
    runs = [once() for _ in range(repeats)]
    total = [r[0] for r in runs]
    cond = runs[-1][4]
    med = statistics.median(total)
    jump_med = statistics.median(once(JUMP_PROMPT)[0] for _ in range(repeats))
    from .rerank import candidate_count
    n_cand = candidate_count(None, 1, gen.scorer, cond)
    first = [once(candidates=1) for _ in range(repeats)] if n_cand > 1 else runs
    first_med = statistics.median(r[0] for r in first)

    # torch sampler: the same loop, the torch denoiser
    import torch
    from ..encoders.common import default_threads
    from .denoiser import Denoiser, DenoiserConfig
    from .train import TorchStep, load_checkpoint_model
    torch.set_num_threads(threads or default_threads())
    if checkpoint:
        tmodel, _, _ = load_checkpoint_model(checkpoint)
        weights = "checkpoint"
    else:
        tmodel = Denoiser(DenoiserConfig.from_dict(gen.denoiser.meta["network"])).eval()
        weights = "random (same architecture)"
    tstep = TorchStep(tmodel, gen.denoiser.meta.get("gait_clock"), gen.denoiser.meta.get("flight_prior"),
                      gen.denoiser.meta.get("turn_prior"), gen.denoiser.meta.get("stay_prior"))
    sch = gen.denoiser.meta["schedule"]
    tt = []
    for _ in range(max(torch_repeats, 1)):
        t0 = time.perf_counter()
        sample_features(tstep, gen.denoiser.stats, cond, frames, seed=0, guidance=1.5, steps=steps,
                        train_steps=int(sch["train_steps"]))
        tt.append(time.perf_counter() - t0)
    torch_s = statistics.median(tt)
    onnx_sampling = statistics.median(r[2] for r in runs)
    res = {
        "seconds_of_motion": seconds, "frames": frames, "steps": steps, "repeats": repeats,
        "median_s": med, "min_s": min(total), "max_s": max(total),
        "median_encode_s": statistics.median(r[1] for r in runs), "median_sampling_s": onnx_sampling,
        "median_decode_s": statistics.median(r[3] for r in runs),
        "torch_sampling_s": torch_s, "torch_weights": weights,
        "ratio_torch_to_onnx_sampling": torch_s / onnx_sampling,
        "jump_prompt": JUMP_PROMPT, "jump_median_s": jump_med,
        "candidates": n_cand, "one_candidate_median_s": first_med,
        "ratio_candidates_to_one": med / first_med,
        "target_s": 1.0, "meets_target": max(med, jump_med) < 1.0, "cpu_count": os.cpu_count(),
        "threads": threads or default_threads(), "model": str(gen.denoiser.path),
    }
    if full_ddpm:
        t0 = time.perf_counter()
        gen.features(cond, seconds, seed=0, steps=int(sch["train_steps"]))
        ddpm = time.perf_counter() - t0
        res["ddpm_full_steps"] = int(sch["train_steps"])
        res["ddpm_full_sampling_s"] = ddpm
        res["ratio_ddpm_full_to_50_step_sampling"] = ddpm / onnx_sampling
    return res


def cli_bench(args) -> int:
    if not 1 <= args.repeats <= 1000:
        raise KirinError(f"--repeats must be from 1 to 1000; got {args.repeats}.")
    if args.threads is not None and not 1 <= args.threads <= 256:
        raise KirinError(f"--threads must be from 1 to 256; got {args.threads}.")
    res = run(args.model, repeats=args.repeats, threads=args.threads, checkpoint=args.checkpoint,
              full_ddpm=not args.no_ddpm)
    if args.json:
        print(json.dumps(res, indent=1))
        return 0
    print(f"4-second motion (tokenise + encode text and image + {res['steps']} guided steps + decode), "
          f"median of {res['repeats']}: {res['median_s']:.3f} s (encode {res['median_encode_s']:.3f}, sampling "
          f"{res['median_sampling_s']:.3f}, decode {res['median_decode_s']:.3f}); target < 1.0 s: "
          f"{'met' if res['meets_target'] else 'NOT met'}")
    print(f"each variation the best of {res['candidates']} draws (the default): {res['ratio_candidates_to_one']:.2f}× "
          f"one draw ({res['one_candidate_median_s']:.3f} s; --candidates 1 in kirin generate)")
    print(f"a jump prompt (\"{res['jump_prompt']}\", flight-guidance rows where a jump is drawn): "
          f"{res['jump_median_s']:.3f} s")
    print(f"torch sampler, same {res['steps']} steps ({res['torch_weights']} weights): {res['torch_sampling_s']:.3f} s "
          f"= {res['ratio_torch_to_onnx_sampling']:.2f}× the ONNX sampling")
    if "ddpm_full_sampling_s" in res:
        print(f"{res['ddpm_full_steps']}-step DDPM (ONNX): {res['ddpm_full_sampling_s']:.2f} s = "
              f"{res['ratio_ddpm_full_to_50_step_sampling']:.1f}× the {res['steps']}-step sampling")
    return 0


__all__ = ["run", "cli_bench"]
