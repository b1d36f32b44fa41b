"""The generation request: what one "generate" asks for, checked once, where it is made.

The CLI (:func:`kirin_core.pipeline.cli_generate`), the batch entry and the add-on's Generate operator each build a
:class:`GenerationRequest` from their own inputs and pass it down to :func:`kirin_core.pipeline.generate`; nothing
below re-checks it. Every bad-input rule of generation is written here once, one sentence each (issue 20): the
prompt's type, an empty prompt with no image, a missing image, and the bounds of guidance, flight guidance,
variations, seed, sampling steps and the length. The sampler applies the same rules to its own arguments
(:func:`check_guidance`, :func:`check_flight_guidance`, :func:`check_variations`) for callers that sample directly.

The length limits (:data:`MIN_SECONDS`, :data:`MAX_SECONDS`) are the pipeline's: a finite length is accepted here and
clamped to them, said in one sentence, by :func:`kirin_core.pipeline.clamp_seconds` when the request runs.

A leaf module: it imports only :mod:`kirin_core.errors` and :mod:`kirin_core.fileio`, so every layer may use it.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

from .errors import KirinError

# Bounds of the numeric settings (issue 20: guidance 1e9 sent the root 45 km in 2 s, 1000 variations ran for minutes
# and gigabytes). Guidance far above the 1.5 the shipped model is tuned at only exaggerates; 16 variations is a
# generous batch for one request; seeds are numpy's 32-bit seeds; steps are the 1000 training steps at most.
MAX_GUIDANCE = 20.0
MAX_FLIGHT_GUIDANCE = 20.0
MAX_VARIATIONS = 16
# Candidates per variation (kirin_core.diffusion.rerank): best-of-4 took most of best-of-8's gain on the held-out set.
MAX_CANDIDATES = 8
MAX_SEED = 2 ** 32 - 1
MAX_STEPS = 1000
MAX_FPS = 240               # a written clip's frame rate (kirin generate --fps, a batch job's scene rate)
# The length of one generated clip: the model is trained on clips of at most 10 s; under 1 s is no motion.
MIN_SECONDS = 1.0
MAX_SECONDS = 10.0


def _number(value, name: str, integer: bool = False) -> float:
    """``value`` as a finite number, or one sentence naming the setting."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise KirinError(f"The {name} must be a number; got {value!r}.") from None
    if not math.isfinite(v) or (integer and v != int(v)):
        raise KirinError(f"The {name} must be a finite {'whole ' if integer else ''}number; got {value!r}.")
    return v


def check_guidance(guidance) -> float:
    """The classifier-free guidance scale: above 0, at most :data:`MAX_GUIDANCE`."""
    if not 0 < _number(guidance, "guidance scale") <= MAX_GUIDANCE:
        raise KirinError(f"The guidance scale must be above 0 and at most {MAX_GUIDANCE:g}; got {guidance}.")
    return float(guidance)


def check_flight_guidance(flight_guidance) -> float:
    """The guidance towards a drawn jump: from 0 to :data:`MAX_FLIGHT_GUIDANCE`."""
    if not 0 <= _number(flight_guidance, "flight guidance") <= MAX_FLIGHT_GUIDANCE:
        raise KirinError(f"The flight guidance must be from 0 to {MAX_FLIGHT_GUIDANCE:g}; got {flight_guidance}.")
    return float(flight_guidance)


def check_variations(variations) -> int:
    """The number of variations: a whole number from 1 to :data:`MAX_VARIATIONS`."""
    if not 1 <= _number(variations, "number of variations", integer=True) <= MAX_VARIATIONS:
        raise KirinError(f"The number of variations must be from 1 to {MAX_VARIATIONS}; got {variations}.")
    return int(variations)


def check_candidates(candidates) -> int:
    """The number of candidates drawn per variation: a whole number from 1 to :data:`MAX_CANDIDATES`."""
    if isinstance(candidates, bool) or \
            not 1 <= _number(candidates, "number of candidates", integer=True) <= MAX_CANDIDATES:
        raise KirinError(f"The number of candidates must be a whole number from 1 to {MAX_CANDIDATES}; "
                         f"got {candidates!r}.")
    return int(candidates)


def check_seconds(seconds) -> float:
    """A finite length in seconds (clamped to the pipeline's limits when the request runs, not here)."""
    try:
        s = float(seconds)
    except (TypeError, ValueError):
        s = math.nan
    if not math.isfinite(s):
        raise KirinError(f"The length must be a number of seconds; got {seconds}.")
    return s


def check_fps(fps) -> float:
    """A frame rate to write a clip at: a number from 1 to :data:`MAX_FPS`."""
    try:
        f = float(fps)
    except (TypeError, ValueError):
        f = math.nan
    if not (math.isfinite(f) and 1.0 <= f <= MAX_FPS):
        raise KirinError(f"The frame rate must be a number of frames per second from 1 to {MAX_FPS}; got {fps}.")
    return f


def check_generation_inputs(prompt: str | None, image: str | os.PathLike | None = None,
                            guidance: float | None = None, variations: int = 1,
                            flight_guidance: float | None = None, seed: int | None = None,
                            steps: int | None = None, candidates: int | None = None) -> str:
    """The bad-input rules of generation, checked before any model is loaded; returns the normalised prompt
    (whitespace runs made one space). :class:`GenerationRequest` runs it once when it is made."""
    if prompt is not None and not isinstance(prompt, str):
        raise KirinError(f"The prompt must be text, not {type(prompt).__name__}.")
    prompt = " ".join((prompt or "").split())
    if image:
        from .fileio import check_input_file
        check_input_file(image, "image")
    if not prompt and not image:
        raise KirinError("The prompt is empty and there is no image; give a prompt or an image of the animal.")
    if guidance is not None:
        check_guidance(guidance)
    if flight_guidance is not None:
        check_flight_guidance(flight_guidance)
    check_variations(variations)
    if candidates is not None:
        check_candidates(candidates)
    if seed is not None and not 0 <= _number(seed, "seed", integer=True) <= MAX_SEED:
        raise KirinError(f"The seed must be a whole number from 0 to {MAX_SEED}; got {seed}.")
    if steps is not None and not 1 <= _number(steps, "number of sampling steps", integer=True) <= MAX_STEPS:
        raise KirinError(f"The number of sampling steps must be from 1 to {MAX_STEPS}; got {steps}.")
    return prompt


@dataclass(frozen=True)
class GenerationRequest:
    """One generation: a prompt and/or a reference image, the length, seed and sampler settings.

    Made valid or not at all: construction runs :func:`check_generation_inputs` and the length check, and stores the
    normalised values (prompt with single spaces, ``image`` the checked file's path or None, whole numbers as int).
    ``None`` for guidance, flight guidance, steps or method means the model's own (its json); for ``candidates``
    (each variation the best of N draws, :mod:`kirin_core.diffusion.rerank`) the default, 4 with the shipped scorer.
    ``seconds`` is the asked length; the pipeline clamps it to :data:`MIN_SECONDS`–:data:`MAX_SECONDS` when it runs,
    said so."""

    prompt: str = ""
    image: str | None = None
    seconds: float = 4.0
    seed: int = 0
    guidance: float | None = None
    variations: int = 1
    steps: int | None = None
    flight_guidance: float | None = None
    method: str | None = None
    candidates: int | None = None

    def __post_init__(self) -> None:
        prompt = check_generation_inputs(self.prompt, self.image, self.guidance, self.variations,
                                         self.flight_guidance, self.seed, self.steps, self.candidates)
        image = None
        if self.image:
            from .fileio import check_input_file
            image = str(check_input_file(self.image, "image"))
        fields = dict(prompt=prompt, image=image, seconds=check_seconds(self.seconds), seed=int(self.seed),
                      guidance=None if self.guidance is None else float(self.guidance),
                      variations=int(self.variations), steps=None if self.steps is None else int(self.steps),
                      flight_guidance=None if self.flight_guidance is None else float(self.flight_guidance),
                      method=self.method or None,
                      candidates=None if self.candidates is None else int(self.candidates))
        for name, value in fields.items():
            object.__setattr__(self, name, value)

    @property
    def mode(self) -> str:
        """What conditions the motion: "text", "image" or "text+image"."""
        return "text+image" if self.prompt and self.image else "text" if self.prompt else "image"


__all__ = ["GenerationRequest", "MAX_CANDIDATES", "MAX_FLIGHT_GUIDANCE", "MAX_FPS", "MAX_GUIDANCE", "MAX_SECONDS",
           "MAX_SEED", "MAX_STEPS", "MAX_VARIATIONS", "MIN_SECONDS", "check_candidates", "check_flight_guidance",
           "check_fps", "check_generation_inputs", "check_guidance", "check_seconds", "check_variations"]
