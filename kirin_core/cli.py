"""`python -m kirin_core …`: the command line of the core — the table of its commands and the one dispatch.

Every subcommand imports its implementation lazily, so `kirin --help` stays instant and importing kirin_core never
pulls torch or bpy. Bad input ends with one sentence on stderr and exit code 2 (DESIGN.md §11). The ``kirin`` console
script (the add-on's CLI module, one layer above) passes this table joined with the add-on's Blender commands to
:func:`main`; the core itself never names the add-on.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from .errors import KirinError

# subcommand path → (module, function, help). The function takes the parsed args and returns an exit code.
COMMANDS: dict[tuple[str, ...], tuple[str, str, str]] = {
    ("template", "build"): ("kirin_core.data.template.cli", "cli_build", "build models/kirin_quadruped.npz from CC0 data"),
    ("template", "eval"): ("kirin_core.data.template.cli", "cli_eval", "per-species Chamfer table of the shipped template"),
    ("model", "info"): ("kirin_core.body.info", "cli_info", "describe a body-model file or SMAL pickle"),
    ("eval", "rig"): ("kirin_core.eval.rig_benchmarks", "cli_eval", "auto-rig accuracy on synthetic and real meshes"),
    ("eval", "motion"): ("kirin_core.eval.motion_eval", "cli_eval_motion",
                         "Table-1 motion evaluation (R-Precision, FID, MM-Dist, …, physical metrics, probes)"),
    ("eval", "realism"): ("kirin_core.eval.realism_eval", "cli_eval_realism",
                          "realism against published biomechanics: gaits, spine, head, tail, turns, postures"),
    ("eval", "prompts"): ("kirin_core.eval.heldout", "cli_eval_prompts",
                          "the held-out prompt set (written apart from the captions): did the motion do what was typed"),
    ("data", "build"): ("kirin_core.data.dataset", "cli_build", "build or resume a motion dataset (clips, captions, splits, stats)"),
    ("data", "supplement"): ("kirin_core.data.supplement", "cli_supplement",
                             "a dataset = another's clips + synthesised run-up-then-jump training clips"),
    ("data", "stats"): ("kirin_core.data.dataset", "cli_stats", "counts per behaviour, gait, category and length"),
    ("data", "check"): ("kirin_core.data.dataset", "cli_check", "footfall, skating, penetration, caption/turn checks"),
    ("data", "check-quaternius"): ("kirin_core.data.quaternius_clips.check", "cli_check",
                                   "retarget check of the Quaternius clips (foot/head path errors per clip)"),
    ("data", "render"): ("kirin_core.motion.picture", "cli_render", "render a clip to an animated GIF or a contact sheet"),
    ("export", "encoders"): ("kirin_core.encoders.export", "cli_export",
                             "export the text and image encoders to ONNX (int8 where quality holds; torch)"),
    ("train",): ("kirin_core.diffusion.recipe", "cli_train",
                 "train the motion denoiser from a config file, or run a whole recipe file (torch)"),
    ("export", "denoiser"): ("kirin_core.diffusion.export_onnx", "cli_export",
                             "export a denoiser checkpoint as a one-step ONNX graph + config json (torch)"),
    ("export", "scorer"): ("kirin_core.diffusion.export_scorer", "cli_export",
                           "train the prompt scorer that picks the best of N candidates, write ONNX + json (torch)"),
    ("export", "gait-prior"): ("kirin_core.diffusion.export_gait_prior", "cli_export",
                               "fit which gait a prompt names (its legs' footfall pattern) on a dataset's captions"),
    ("export", "behaviour-bank"): ("kirin_core.diffusion.export_behaviour_bank", "cli_export",
                                   "the training captions (and what their clips do) a prompt's behaviour is read by"),
    ("generate",): ("kirin_core.pipeline", "cli_generate",
                    "prompt (+ image) → motion clip .npz/.bvh through the ONNX run-time path"),
    ("direct",): ("kirin_core.diffusion.direct", "cli_direct",
                  "direct the animal from a JSON spec: prompt segments joined, a path, in-between, re-do a range"),
    ("bench", "generate"): ("kirin_core.diffusion.bench", "cli_bench", "speed of a 4-second generation, with ratios"),
    ("bench", "direct"): ("kirin_core.diffusion.bench_direct", "cli_bench_direct",
                          "directing against its targets: path, marks, joins, skating, semantics, speed"),
    ("recon",): ("kirin_core.recon.commands", "cli_recon", "video folder (estimates, keypoints, masks, tracks) → motion clip (torch)"),
    ("recon-dataset",): ("kirin_core.recon.commands", "cli_recon_dataset",
                         "many video folders + captions → a training dataset (resumable; torch)"),
    ("bench", "recon"): ("kirin_core.recon.bench", "cli_bench", "synthetic video-reconstruction benchmark (Table 3 shape)"),
}

def _count(lo: int, hi: int):
    """An argparse type: a whole number from ``lo`` to ``hi`` (the message names the range)."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number from {lo} to {hi}, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"must be from {lo} to {hi}, got {v}")
        return v
    return parse


def _positive(hi: float):
    """An argparse type: a finite number above 0 and at most ``hi``."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number above 0, got {text!r}") from None
        if not 0 < v <= hi:                   # (NaN fails this too)
            raise argparse.ArgumentTypeError(f"must be above 0 and at most {hi:g}, got {text}")
        return v
    return parse


def _size(text: str) -> str:
    """An argparse type: a picture size WIDTHxHEIGHT, each from 16 to 4096 pixels."""
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() and 16 <= int(p) <= 4096 for p in parts):
        raise argparse.ArgumentTypeError(f"must be WIDTHxHEIGHT in pixels (each 16 to 4096), e.g. 200x160, "
                                         f"got {text!r}")
    return text


# Arguments of each subcommand: name → list of (flags, kwargs).
ARGUMENTS: dict[tuple[str, ...], list[tuple[tuple[str, ...], dict]]] = {
    ("export", "encoders"): [(("--out",), dict(default="models", help="output folder (default models/)")),
                             (("--text-model",), dict(default=None, metavar="DIR", help="local Hugging Face text model")),
                             (("--image-model",), dict(default=None, metavar="DIR", help="local Hugging Face image model")),
                             (("--only",), dict(nargs="*", choices=["text", "image"], default=None)),
                             (("--quantize",), dict(default="auto", choices=["auto", "int8", "none"])),
                             (("--min-cosine",), dict(type=float, default=0.99)),
                             (("--max-tokens",), dict(type=int, default=32)),
                             (("--overwrite",), dict(action="store_true"))],
    ("template", "build"): [(("--out",), dict(default=None, help="output .npz (default models/kirin_quadruped.npz)")),
                            (("--overwrite",), dict(action="store_true"))],
    ("template", "eval"): [(("--model",), dict(default=None)), (("--json",), dict(action="store_true"))],
    ("model", "info"): [(("path",), dict())],
    ("eval", "rig"): [(("--model",), dict(default=None)), (("--quick",), dict(action="store_true")),
                      (("--json",), dict(action="store_true")),
                      (("--held-out",), dict(action="store_true",
                                             help="also rig each species with a template built without it (~25 s "
                                                  "per species)")),
                      (("--suite",), dict(action="store_true",
                                          help="the robustness suite instead: antlers, horns, poses from the clips, "
                                               "any rotation and scale, high-poly, base plates, two meshes, "
                                               "non-quadrupeds, each rigged with a template built without its "
                                               "species (markdown; --json; --quick: one species, a few cases)"))],
    ("eval", "motion"): [(("--quick",), dict(action="store_true")), (("--json",), dict(action="store_true")),
                         (("--out",), dict(default=".cache/eval")), (("--dataset",), dict(default=".cache/ds_main")),
                         (("--model",), dict(default=None)), (("--evaluator",), dict(default=None)),
                         (("--retrain",), dict(action="store_true")), (("--repeats",), dict(type=int, default=None)),
                         (("--n-test",), dict(type=int, default=None)), (("--mm-texts",), dict(type=int, default=None)),
                         (("--mm-k",), dict(type=int, default=None)), (("--steps",), dict(type=int, default=None)),
                         (("--train-seconds",), dict(type=float, default=None)),
                         (("--probe-k",), dict(type=int, default=None))],
    ("eval", "realism"): [(("--source",), dict(action="append", choices=["model", "synth"],
                                               help="what to measure (default both: the shipped model and our "
                                                    "synthesiser on the same cases)")),
                          (("--seeds",), dict(type=int, default=4)), (("--seconds",), dict(type=float, default=5.0)),
                          (("--model",), dict(default=None)), (("--out",), dict(default=".cache/eval/realism")),
                          (("--clips",), dict(nargs="*", default=None, help="measure these clip .npz / BVH files")),
                          (("--bone-map",), dict(default=None, help="JSON {kirin_joint: their_joint} for BVH")),
                          (("--gait",), dict(default=None, choices=["walk", "trot", "pace", "canter", "gallop",
                                                                   "bound"])),
                          (("--species",), dict(default=None)), (("--quick",), dict(action="store_true")),
                          (("--no-pictures",), dict(action="store_true")), (("--json",), dict(action="store_true")),
                          (("--candidates",), dict(type=int, default=None,
                                                   help="draws per clip, the best kept (default: kirin generate's)")),
                          (("--fps",), dict(type=float, default=None,
                                            help="the model's clips written at this rate (default its 20; 30: what "
                                                 "the add-on keys)"))],
    ("eval", "prompts"): [(("--samples",), dict(type=int, default=3)), (("--seconds",), dict(type=float, default=5.0)),
                          (("--candidates",), dict(type=int, default=None,
                                                   help="draws per sample, the best kept (default: kirin generate's; "
                                                        "1 = the network's first draw)")),
                          (("--steps",), dict(type=int, default=None,
                                              help="denoising steps (default: the model's)")),
                          (("--model",), dict(default=None)), (("--set",), dict(default=None, help="prompt set .jsonl")),
                          (("--kinds",), dict(nargs="*", default=None)),
                          (("--out",), dict(default=".cache/eval/heldout")), (("--json",), dict(action="store_true"))],
    ("data", "check-quaternius"): [(("--species",), dict(nargs="*", default=None)),
                                   (("--json",), dict(action="store_true"))],
    ("data", "render"): [(("clip",), dict(help="clip .npz, BVH, or quaternius:SPECIES:CLIP")),
                         (("--out",), dict(required=True, help=".gif (animation) or .png (contact sheet)")),
                         (("--mode",), dict(default="mesh", choices=["mesh", "skeleton", "both"])),
                         (("--preset",), dict(default=None)), (("--frames",), dict(type=_count(1, 64), default=8)),
                         (("--fps",), dict(type=_positive(120), default=10.0)),
                         (("--seconds",), dict(type=_positive(600), default=6.0)),
                         (("--size",), dict(type=_size, default="200x160")), (("--azimuth",), dict(type=float, default=35.0)),
                         (("--elevation",), dict(type=float, default=18.0)), (("--overwrite",), dict(action="store_true"))],
    ("data", "build"): [(("--out",), dict(required=True)), (("--clips",), dict(type=int, required=True)),
                        (("--seed",), dict(type=int, default=0)), (("--workers",), dict(type=int, default=1)),
                        (("--source",), dict(action="append", help="extra clip source (kirin_core.data.dataset.SOURCES)")),
                        (("--mirror",), dict(action=argparse.BooleanOptionalAction, default=True,
                                             help="also write each training clip's left/right mirror image with "
                                                  "swapped captions (default on; test clips are never mirrored)"))],
    ("data", "supplement"): [(("--base",), dict(required=True, help="the dataset folder whose clips are kept")),
                             (("--out",), dict(required=True)), (("--clips",), dict(type=int, required=True)),
                             (("--seed",), dict(type=int, default=0)),
                             (("--recaption",), dict(action="store_true",
                                                     help="new captions for the base's training clips")),
                             (("--categories",), dict(default=None,
                                                      help="comma-separated categories for the new clips "
                                                           "(default: every category that jumps)"))],
    ("data", "stats"): [(("dir",), dict()), (("--json",), dict(action="store_true"))],
    ("data", "check"): [(("dir",), dict()), (("--json",), dict(action="store_true")),
                        (("--limit",), dict(type=int, default=None, help="check only the first N clips"))],
    ("train",): [(("--config",), dict(required=True, help="training config .json or .toml")),
                 (("--steps",), dict(type=int, default=None, help="override the config's steps")),
                 (("--out",), dict(default=None, help="override the config's checkpoint folder")),
                 (("--quiet",), dict(action="store_true", help="no progress bar"))],
    ("export", "denoiser"): [(("checkpoint",), dict(help="training checkpoint .pt")),
                             (("--out",), dict(default="models/kirin_denoiser.onnx")),
                             (("--steps",), dict(type=int, default=50, help="sampling steps recorded in the config")),
                             (("--guidance",), dict(type=float, default=1.5)),
                             (("--method",), dict(choices=("ddpm", "ddim"), default="ddpm",
                                                  help="sampler recorded in the config")),
                             (("--raw",), dict(action="store_true", help="export the raw weights, not the EMA")),
                             (("--encoder-tag",), dict(default=None, help="override the recorded encoder tag")),
                             (("--overwrite",), dict(action="store_true"))],
    ("export", "scorer"): [(("--dataset",), dict(required=True, help="a `kirin data build` folder (its train split)")),
                           (("--steps",), dict(type=int, default=1500, help="contrastive training steps")),
                           (("--seed",), dict(type=int, default=11)),
                           (("--evaluator",), dict(default=None, help="export this trained evaluator .pt instead")),
                           (("--out",), dict(default="models/kirin_scorer.onnx")),
                           (("--overwrite",), dict(action="store_true"))],
    ("export", "gait-prior"): [(("--dataset",), dict(required=True,
                                                      help="a `kirin data build` folder (its train split)")),
                               (("--out",), dict(default=None, help="default models/kirin_gait_prior.json")),
                               (("--overwrite",), dict(action="store_true"))],
    ("export", "behaviour-bank"): [(("--dataset",), dict(required=True,
                                                          help="a `kirin data build` folder (its train split)")),
                                   (("--most",), dict(type=int, default=12000,
                                                      help="captions kept in all (every one-behaviour clip's)")),
                                   (("--out",), dict(default=None,
                                                     help="default models/kirin_behaviour_bank.npz")),
                                   (("--overwrite",), dict(action="store_true"))],
    ("direct",): [(("spec",), dict(help='JSON: {"segments": [{"prompt", "seconds"}…]} | {"path": [[x, y(, t)]…], '
                                        '"prompt", "seconds"} | {"inbetween": {"from", "to"}, …} | '
                                        '{"redo": {"clip", "from", "to"}, "prompt"}')),
                  (("--out",), dict(required=True, help="clip .npz or .bvh")),
                  (("--model",), dict(default=None, help="denoiser .onnx (default models/kirin_denoiser.onnx)")),
                  (("--overwrite",), dict(action="store_true"))],
    ("generate",): [(("--prompt",), dict(default="")), (("--image",), dict(default=None)),
                    (("--seconds",), dict(type=float, default=4.0)), (("--seed",), dict(type=int, default=0)),
                    (("--guidance",), dict(type=float, default=None, help="classifier-free guidance g (> 0)")),
                    (("--flight-guidance",), dict(type=float, default=None,
                                                  help="guidance towards a drawn jump (≥ 0; 0 = none; default: the "
                                                       "model json's flight_guidance, else 4)")),
                    (("--variations",), dict(type=int, default=1)), (("--steps",), dict(type=int, default=None)),
                    (("--candidates",), dict(type=int, default=None,
                                             help="draw each variation N times and keep the one that matches the "
                                                  "prompt best (1-8; default 4 with the shipped scorer; 1 = off)")),
                    (("--method",), dict(choices=("ddpm", "ddim"), default=None,
                                         help="sampler (default: the one the model's config records)")),
                    (("--skeleton",), dict(default="generated",
                                           help="'generated' (bone lengths from the motion) or a template preset")),
                    (("--no-foot-lock",), dict(action="store_true",
                                               help="keep the network's raw output (no foot locking)")),
                    (("--fps",), dict(type=float, default=None,
                                      help="frame rate of the written clip (1-240; default the model's 20): "
                                           "re-timed and foot-locked on those frames, as a player shows them")),
                    (("--whole-prompt",), dict(action="store_true",
                                               help="sample a prompt of actions one after another ('trots, then "
                                                    "lies down') in one window, not a window per action")),
                    (("--model",), dict(default=None, help="denoiser .onnx (default models/kirin_denoiser.onnx)")),
                    (("--out",), dict(required=True, help="clip .npz or .bvh")),
                    (("--overwrite",), dict(action="store_true"))],
    ("bench", "generate"): [(("--json",), dict(action="store_true")), (("--model",), dict(default=None)),
                            (("--repeats",), dict(type=int, default=5)), (("--threads",), dict(type=int, default=None)),
                            (("--checkpoint",), dict(default=None, help="torch weights for the torch-sampler ratio")),
                            (("--no-ddpm",), dict(action="store_true", help="skip the 1000-step DDPM ratio"))],
    ("recon",): [(("--video-dir",), dict(required=True)), (("--out",), dict(required=True)),
                 (("--model",), dict(default=None, help="body model .npz or SMAL .pkl (default: shipped template)")),
                 (("--iters-per-epoch",), dict(type=int, default=50)), (("--overwrite",), dict(action="store_true")),
                 (("--method",), dict(choices=("kirin", "paper"), default="kirin",
                                      help="refinement: Kirin's (default) or the paper's sequence refinement"))],
    ("recon-dataset",): [(("--videos",), dict(required=True, help="text file: one video folder per line")),
                         (("--captions",), dict(required=True)), (("--out",), dict(required=True)),
                         (("--model",), dict(default=None)), (("--iters-per-epoch",), dict(type=int, default=50)),
                         (("--method",), dict(choices=("kirin", "paper"), default="kirin",
                                              help="refinement: Kirin's (default) or the paper's"))],
    ("bench", "recon"): [(("--quick",), dict(action="store_true")), (("--json",), dict(action="store_true"))],
    ("bench", "direct"): [(("--seeds",), dict(type=_count(1, 20), default=2)),
                          (("--repeats",), dict(type=_count(1, 20), default=3)),
                          (("--model",), dict(default=None)), (("--json",), dict(action="store_true"))],
}


class _Parser(argparse.ArgumentParser):
    """argparse with a usage error in one sentence on one line (the full usage is one --help away)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: {message.rstrip('.')} (see {self.prog} --help).\n")


Commands = dict[tuple[str, ...], tuple[str, str, str]]
Arguments = dict[tuple[str, ...], list[tuple[tuple[str, ...], dict]]]


def build_parser(commands: Commands | None = None, arguments: Arguments | None = None) -> argparse.ArgumentParser:
    """The `kirin` parser for ``commands`` / ``arguments`` (default: the core's :data:`COMMANDS`, :data:`ARGUMENTS`)."""
    commands = COMMANDS if commands is None else commands
    arguments = ARGUMENTS if arguments is None else arguments
    parser = _Parser(prog="kirin", description="Kirin: rigged, animated quadrupeds from a prompt.")
    sub = parser.add_subparsers(dest="cmd", metavar="COMMAND")
    groups: dict[str, argparse._SubParsersAction] = {}
    for path, (_, _, help_text) in commands.items():
        if len(path) == 1:
            p = sub.add_parser(path[0], help=help_text)
        else:
            if path[0] not in groups:
                g = sub.add_parser(path[0], help=f"{path[0]} commands")
                groups[path[0]] = g.add_subparsers(dest="subcmd", metavar="SUBCOMMAND")
            p = groups[path[0]].add_parser(path[1], help=help_text)
        for flags, kwargs in arguments.get(path, []):
            p.add_argument(*flags, **kwargs)
        p.set_defaults(_command=path)
    return parser


def main(argv: list[str] | None = None, commands: Commands | None = None, arguments: Arguments | None = None) -> int:
    """Parse ``argv`` and run its subcommand from ``commands`` (default the core's); the exit code."""
    commands = COMMANDS if commands is None else commands
    parser = build_parser(commands, arguments)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:          # --help (0) or a usage error (2, one line already printed)
        return exc.code if isinstance(exc.code, int) else 2
    if not hasattr(args, "_command"):
        parser.print_help()
        return 0 if not argv and argv is not None else 2
    module, func, _ = commands[args._command]
    try:
        return int(getattr(importlib.import_module(module), func)(args) or 0)
    except KirinError as exc:
        print(f"kirin: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("kirin: cancelled.", file=sys.stderr)
        return 130
    except OSError as exc:            # a read-only folder, a full disk: one sentence, not a traceback
        where = f" {exc.filename}" if exc.filename else ""
        print(f"kirin: could not use{where} ({exc.strerror or type(exc).__name__}).", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
