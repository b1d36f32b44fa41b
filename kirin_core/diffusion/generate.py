"""The run-time generator: prompt (+ image) → features → motion clip(s) through the ONNX path (encoders and
denoiser in ONNX, numpy sampler, feature decoding). No torch.

:class:`Generator` holds the loaded models; :func:`kirin_core.pipeline.generate` drives it with a checked
:class:`kirin_core.request.GenerationRequest` (the request's bad-input rules are not repeated here). Said here: a
prompt longer than the text encoder's 32 tokens is truncated; an image without a prompt. Refused here: a missing or
mismatched model file. ``kirin generate`` is :func:`kirin_core.pipeline.cli_generate`; it writes its clips with
:func:`output_paths` and :func:`save_clip`.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import KirinError, Note
from ..motion.clip import MotionClip
from ..data.synth.individual import back_kind
from ..motion.body_rhythm import restore_draws
from ..motion.desnap import ease_draws, held_frames
from ..motion.gait_prior import load_gait_prior, phase_draws
from ..motion.generated import FPS, generated_clip
from .conditions import encoder_tag, get_encoders, stack_text
from .onnx_model import OnnxDenoiser, load_model
from .prompt_animals import prompt_species
from .prompt_behaviour import load_behaviour_bank
from .rerank import candidate_count, choose, load_scorer, seam_frames, seam_jerk
from .sampler import Conditions, pooled_text


class Generator:
    """The loaded run-time models (denoiser + the encoders it was trained with); reuse it for many prompts."""

    def __init__(self, model: str | os.PathLike | None = None, threads: int | None = None, spin: bool = True,
                 scorer: str | os.PathLike | None = None, gait_prior: str | os.PathLike | None = None,
                 body_rhythm: bool = True, behaviour_bank: str | os.PathLike | None = None):
        self.denoiser: OnnxDenoiser = load_model(model, threads, spin)
        # whether each draw's trunk, neck and tail motion is topped up to the data's (kirin_core.motion.body_rhythm)
        self.body_rhythm = bool(body_rhythm)
        kind = self.denoiser.encoders
        self.text_enc, self.image_enc = get_encoders(kind)
        self.kind = kind
        tag = encoder_tag(kind)
        want = self.denoiser.meta.get("encoder_tag", "")
        if want and want != tag:
            import sys
            print(f"kirin: warning: the denoiser was trained with other encoder files ({want}) than the ones in "
                  f"models/ ({tag}); results may be poor.", file=sys.stderr)
        # The prompt scorer that picks each variation's best candidate (kirin_core.diffusion.rerank): the shipped
        # one, or ``scorer``; the shipped one only where it reads the same text features as this denoiser's
        # encoders (a test model on stand-in encoders gets none, and each variation is its first candidate).
        self.scorer = load_scorer(scorer, threads)
        if self.scorer is not None and scorer is None and self.scorer.meta.get("encoder_tag") != tag:
            self.scorer = None
        # The gait a prompt names, whose footfall pattern each draw's legs are put in (kirin_core.motion.gait_prior);
        # like the scorer, only where it reads this denoiser's text features.
        self.gait_prior = load_gait_prior(gait_prior)
        if self.gait_prior is not None and gait_prior is None and self.gait_prior.encoder_tag != tag:
            self.gait_prior = None
        # the training captions a prompt's behaviour is read by, to add the words the network answers to
        # (kirin_core.diffusion.prompt_behaviour); likewise only where they were read by this denoiser's encoder
        self.behaviour_bank = load_behaviour_bank(behaviour_bank)
        if self.behaviour_bank is not None and behaviour_bank is None and \
                self.behaviour_bank.meta.get("encoder_tag") != tag:
            self.behaviour_bank = None

    def conditions(self, prompt: str | None, image: str | os.PathLike | None,
                   say: Callable[[str], None] = print) -> Conditions:
        """The encoded conditions of a checked prompt and image (:class:`kirin_core.request.GenerationRequest` or
        :func:`kirin_core.request.check_generation_inputs` checked them); an over-long prompt is truncated, said.
        A prompt whose nearest training captions agree on one behaviour is read with the captions' main words for
        it added (:meth:`kirin_core.diffusion.prompt_behaviour.BehaviourBank.expand`)."""
        prompt = prompt or ""
        z_text = mask = None
        species = prompt_species(prompt)
        asked = prompt
        if prompt and self.behaviour_bank is not None:
            prompt = self.behaviour_bank.expand(prompt, self.text_enc, species)
        if prompt:
            toks, truncated = self.text_enc.encode_with_truncation([prompt])
            if truncated[0] and prompt != asked:           # no room for the added words: the prompt as asked
                prompt = asked
                toks, truncated = self.text_enc.encode_with_truncation([prompt])
            if prompt != asked:
                say(Note(f"kirin: the prompt is read with {prompt[len(asked):].lstrip(' .')!r} added (the words "
                         f"the motion model answers to for what it asks)."))
            if truncated[0]:
                say(f"kirin: the prompt is longer than the text encoder's {toks[0].shape[0]} tokens; only its "
                    f"beginning is used.")
            z_text, mask = stack_text(toks)
        elif image is not None:
            say("kirin: no prompt; generating from the image alone.")
        z_img = None
        if image is not None:
            z_img = self.image_enc.encode([image])[0]
        return Conditions(z_text, mask, z_img, back_kind(species))

    def features(self, cond: Conditions, seconds: float, seed: int = 0, guidance: float | None = None,
                 variations: int = 1, steps: int | None = None, method: str | None = None,
                 flight_guidance: float | None = None,
                 progress: Callable[[int, int], None] | None = None, known: np.ndarray | None = None,
                 known_mask: np.ndarray | None = None, project=None, free_priors: bool = False,
                 rate_seed: int | None = None, candidates: int | None = None,
                 say: Callable[[str], None] | None = None, seam_tail: int = 0,
                 seam_before: np.ndarray | None = None) -> np.ndarray:
        """(K, T, D) sampled features; ``progress(step, steps)`` after every denoising step; ``known`` /
        ``known_mask`` inpaint, ``project`` constrains, ``free_priors`` keeps the sampling priors on the frames
        not held and ``rate_seed`` draws the stride rates (see :func:`kirin_core.diffusion.sampler.sample_features`).
        Every draw's legs are first put in the footfall pattern of the gait its prompt names
        (:func:`kirin_core.motion.gait_prior.phase_draws`) and its snaps eased
        (:func:`kirin_core.motion.desnap.ease_draws`; held frames kept in both). Each
        variation is the best of ``candidates`` draws by the prompt scorer (None: the default, 4 where a scorer
        and a prompt are there; :func:`kirin_core.diffusion.rerank.candidate_count`), passing over draws that jerk
        far harder than our data ever does (:func:`kirin_core.diffusion.rerank.peak_jerk`) and, where the draw meets
        motion it did not make — where ``known_mask`` eases between held and free, and its last ``seam_tail`` frames
        (which the next window of a sequence will hold) — over draws that jerk there beyond the data's 99th
        percentile (:func:`kirin_core.diffusion.rerank.seam_frames`), measured behind ``seam_before`` ((K, B, D)
        features a sequence already has ahead of this window) where given. The kept draws' trunk, neck and tail
        stride-locked motion is then topped up to our data's (:func:`kirin_core.motion.body_rhythm.restore_draws`;
        held frames kept)."""
        frames = max(int(round(seconds * FPS)), 2)
        n = candidate_count(candidates, variations, self.scorer, cond, say)
        f = self.denoiser.sample(cond, frames, seed=seed, guidance=guidance, variations=variations, steps=steps,
                                 method=method, flight_guidance=flight_guidance, progress=progress, known=known,
                                 known_mask=known_mask, project=project, free_priors=free_priors,
                                 rate_seed=rate_seed, candidates=n)
        held = held_frames(known_mask, frames)
        f = phase_draws(f, pooled_text(cond), self.gait_prior, FPS, held)
        f, jerk = ease_draws(f, known_mask)
        if n > 1:
            seams = seam_frames(frames, known_mask, tail=seam_tail)
            at_seams = None
            if seams.any():
                before = None if seam_before is None else np.repeat(np.asarray(seam_before, np.float64), n, 0)
                at_seams = seam_jerk(f, seams, before)
            f = f[choose(self.scorer.score(f, pooled_text(cond)), variations, n, jerk, at_seams)]
        # the chosen draws only: the choice is the network's, and a quarter of the work
        return restore_draws(f, FPS, cond.back, held) if self.body_rhythm else f

    def clips(self, features: np.ndarray, skeleton: str | np.ndarray | None = "generated",
              prompt: str = "", lock: bool = True,
              progress: Callable[[int, int], None] | None = None, fps: float | None = None) -> list[MotionClip]:
        """Decode (K, T, D) features to clips on ``skeleton`` (a rest-joint array, a template preset name, or
        "generated": the one the features imply), at ``fps`` (None: the model's 20; re-timed before the lock),
        foot-locked unless ``lock`` is False; ``progress(k, K)`` after each clip."""
        rest = None
        if isinstance(skeleton, np.ndarray):
            rest = np.asarray(skeleton, np.float64)
        elif skeleton not in (None, "", "generated"):
            from ..body.model import template_rest_joints
            rest = template_rest_joints(str(skeleton))
        out = []
        for k, f in enumerate(features):
            out.append(generated_clip(f, rest, lock=lock, fps=fps, captions=[prompt] if prompt else [],
                                      source="kirin generate", name=f"kirin_{k}"))
            if progress is not None:
                progress(k + 1, len(features))
        return out


def output_paths(out: str | os.PathLike, k: int) -> list[Path]:
    """The files ``k`` clips are written to: ``out`` itself for one, ``<stem>_NN<suffix>`` for more."""
    out = Path(out)
    if out.suffix.lower() not in (".npz", ".bvh"):
        raise KirinError(f"The output {out} must end in .npz (Kirin clip) or .bvh.")
    if k == 1:
        return [out]
    return [out.with_name(f"{out.stem}_{i:02d}{out.suffix}") for i in range(k)]


def save_clip(clip: MotionClip, path: Path, overwrite: bool) -> None:
    """Write ``clip`` as a Kirin clip ``.npz`` or a BVH, by the path's suffix."""
    if path.suffix.lower() == ".bvh":
        from ..motion.bvh import write_bvh
        write_bvh(clip, path, overwrite=overwrite)
    else:
        clip.save(path, overwrite=overwrite)


__all__ = ["Generator", "output_paths", "save_clip"]
