"""``kirin generate``: prompt (+ image) → motion clip(s) through the run-time path (encoders and denoiser in ONNX,
numpy sampler, feature decoding). No torch.

Bad input (DESIGN.md §11), one sentence each: no prompt and no image; a prompt longer than the text encoder's 32
tokens is truncated (said so); a length ≤ 0 or > 10 s (or under 1 s) is clamped to 1…10 s (said so); guidance ≤ 0;
flight guidance < 0; a missing or mismatched model file; an existing output (``--overwrite``).
"""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import KirinError
from ..motion.clip import MotionClip
from ..motion.generated import FPS, generated_clip
from .conditions import encoder_tag, get_encoders, stack_text
from .onnx_model import OnnxDenoiser, load_model
from .sampler import MAX_SECONDS, Conditions

MIN_SECONDS = 1.0


def clamp_seconds(seconds: float, say: Callable[[str], None] = print) -> float:
    s = float(seconds)
    if not math.isfinite(s):
        raise KirinError(f"The length must be a number of seconds; got {seconds}.")
    if s > MAX_SECONDS:
        say(f"kirin: {s:g} s is longer than the model's {MAX_SECONDS:g} s; generating {MAX_SECONDS:g} s.")
        return MAX_SECONDS
    if s < MIN_SECONDS:
        say(f"kirin: {s:g} s is shorter than {MIN_SECONDS:g} s; generating {MIN_SECONDS:g} s.")
        return MIN_SECONDS
    return s


class Generator:
    """The loaded run-time models (denoiser + the encoders it was trained with); reuse it for many prompts."""

    def __init__(self, model: str | os.PathLike | None = None, threads: int | None = None, spin: bool = True):
        self.denoiser: OnnxDenoiser = load_model(model, threads, spin)
        kind = self.denoiser.encoders
        self.text_enc, self.image_enc = get_encoders(kind)
        self.kind = kind
        want = self.denoiser.meta.get("encoder_tag", "")
        if want and want != encoder_tag(kind):
            import sys
            print(f"kirin: warning: the denoiser was trained with other encoder files ({want}) than the ones in "
                  f"models/ ({encoder_tag(kind)}); results may be poor.", file=sys.stderr)

    def conditions(self, prompt: str, image: str | os.PathLike | None,
                   say: Callable[[str], None] = print) -> Conditions:
        if prompt is None:
            prompt = ""
        if not isinstance(prompt, str):
            raise KirinError(f"The prompt must be text, not {type(prompt).__name__}.")
        prompt = " ".join(prompt.split())
        if not prompt and image is None:
            raise KirinError("Give a prompt or an image (--prompt TEXT and/or --image PNG); both are empty.")
        z_text = mask = None
        if prompt:
            toks, truncated = self.text_enc.encode_with_truncation([prompt])
            if truncated[0]:
                say(f"kirin: the prompt is longer than the text encoder's {toks[0].shape[0]} tokens; only its "
                    f"beginning is used.")
            z_text, mask = stack_text(toks)
        elif image is not None:
            say("kirin: no prompt; generating from the image alone.")
        z_img = None
        if image is not None:
            from ..fileio import check_input_file
            check_input_file(image, "image")
            z_img = self.image_enc.encode([image])[0]
        return Conditions(z_text, mask, z_img)

    def features(self, cond: Conditions, seconds: float, seed: int = 0, guidance: float | None = None,
                 variations: int = 1, steps: int | None = None, method: str | None = None,
                 flight_guidance: float | None = None,
                 progress: Callable[[int, int], None] | None = None, known: np.ndarray | None = None,
                 known_mask: np.ndarray | None = None, project=None) -> np.ndarray:
        """(K, T, D) sampled features; ``progress(step, steps)`` after every denoising step; ``known`` /
        ``known_mask`` inpaint and ``project`` constrains (see :func:`kirin_core.diffusion.sampler.sample_features`)."""
        frames = max(int(round(seconds * FPS)), 2)
        return self.denoiser.sample(cond, frames, seed=seed, guidance=guidance, variations=variations, steps=steps,
                                    method=method, flight_guidance=flight_guidance, progress=progress, known=known,
                                    known_mask=known_mask, project=project)

    def clips(self, features: np.ndarray, skeleton: str | np.ndarray | None = "generated",
              prompt: str = "", lock: bool = True,
              progress: Callable[[int, int], None] | None = None) -> list[MotionClip]:
        """Decode (K, T, D) features to clips on ``skeleton`` (a rest-joint array, a template preset name, or
        "generated": the one the features imply), foot-locked unless ``lock`` is False; ``progress(k, K)`` after
        each clip."""
        rest = None
        if isinstance(skeleton, np.ndarray):
            rest = np.asarray(skeleton, np.float64)
        elif skeleton not in (None, "", "generated"):
            from ..body.model import load_default_model
            rest = load_default_model().rest_joints(str(skeleton))
        out = []
        for k, f in enumerate(features):
            out.append(generated_clip(f, rest, lock=lock, captions=[prompt] if prompt else [],
                                      source="kirin generate", name=f"kirin_{k}"))
            if progress is not None:
                progress(k + 1, len(features))
        return out


def output_paths(out: str | os.PathLike, k: int) -> list[Path]:
    out = Path(out)
    if out.suffix.lower() not in (".npz", ".bvh"):
        raise KirinError(f"The output {out} must end in .npz (Kirin clip) or .bvh.")
    if k == 1:
        return [out]
    return [out.with_name(f"{out.stem}_{i:02d}{out.suffix}") for i in range(k)]


def save_clip(clip: MotionClip, path: Path, overwrite: bool) -> None:
    if path.suffix.lower() == ".bvh":
        from ..motion.bvh import write_bvh
        write_bvh(clip, path, overwrite=overwrite)
    else:
        clip.save(path, overwrite=overwrite)


def cli_generate(args) -> int:
    import sys

    def say(msg: str) -> None:
        print(msg, file=sys.stderr)
    from ..pipeline import check_generation_inputs, generate_clips
    flight_guidance = getattr(args, "flight_guidance", None)
    check_generation_inputs(args.prompt, args.image, args.guidance, args.variations, flight_guidance, args.seed,
                            args.steps)
    from ..fileio import check_writable
    paths = output_paths(args.out, args.variations)
    for p in paths:                    # every output checked before the model loads and minutes of sampling
        check_writable(p, args.overwrite, make_parents=True)
    clips, cond = generate_clips(Generator(args.model), args.prompt, args.image, args.seconds, seed=args.seed,
                                 guidance=args.guidance, variations=args.variations, steps=args.steps,
                                 skeleton=args.skeleton, say=say, lock=not args.no_foot_lock,
                                 method=getattr(args, "method", None), flight_guidance=flight_guidance)
    for c, p in zip(clips, paths):
        p.parent.mkdir(parents=True, exist_ok=True)
        save_clip(c, p, args.overwrite)
    what = ", ".join(str(p) for p in paths)
    print(f"{what}: {len(clips)} clip(s) of {clips[0].duration:.2f} s ({cond.mode}, seed {args.seed}).")
    return 0


__all__ = ["Generator", "clamp_seconds", "cli_generate", "output_paths"]
