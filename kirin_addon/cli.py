"""`kirin …`: the command line of Kirin — the core's commands (:mod:`kirin_core.cli`) and the add-on's Blender ones.

The console script ``kirin`` runs :func:`main`: the add-on's commands (rig, retarget, batch, demo, renders and
benchmarks through ``bpy``) join the core's table here, one layer above both, so the core never names the add-on.
Importing this module needs no ``bpy``; each command imports its module only when it runs (``kirin --help`` stays
instant). ``python -m kirin_addon.cli …`` is the same entry; ``python -m kirin_core …`` has the core's commands
only.
"""
from __future__ import annotations

from kirin_core import cli as core_cli

# subcommand path → (module, function, help), as kirin_core.cli.COMMANDS; these need bpy when they run.
COMMANDS: dict[tuple[str, ...], tuple[str, str, str]] = {
    ("template", "render"): ("kirin_addon.render_presets", "cli_render", "render the template presets picture (bpy)"),
    ("demo",): ("kirin_addon.demo", "cli_demo", "the main job on the shipped defaults → rigged, animated GLB + PNG"),
    ("rig",): ("kirin_addon.rig_cli", "cli_rig", "auto-rig a mesh file into a rigged GLB (through bpy)"),
    ("retarget",): ("kirin_addon.retarget_rig", "cli_retarget",
                    "a clip/BVH/animated GLB-FBX onto your own rigged GLB/FBX, its bones kept (through bpy)"),
    ("bench", "rig"): ("kirin_addon.bench_rig", "cli_bench", "auto-rig speed: end to end, kNN, vertex groups"),
    ("bench", "addon"): ("kirin_addon.bench_addon", "cli_bench", "add-on speed: enable, bake, batch workers, demo job"),
    ("bench", "batch"): ("kirin_addon.bench_batch", "cli_bench",
                         "batch soak: 100 jobs, a tenth corrupt, --workers 2, memory sampled each second"),
    ("batch",): ("kirin_addon.batch", "cli_batch", "jobs.jsonl (assets × motions) → GLB/FBX files + report.json (bpy)"),
    ("data", "images"): ("kirin_addon.render_images", "cli_images", "render reference images per category (bpy)"),
}

# Arguments of each add-on subcommand, as kirin_core.cli.ARGUMENTS.
ARGUMENTS: dict[tuple[str, ...], list[tuple[tuple[str, ...], dict]]] = {
    ("template", "render"): [(("--model",), dict(default=None)), (("--out",), dict(default="docs/template_presets.png")),
                             (("--overwrite",), dict(action="store_true"))],
    ("bench", "rig"): [(("--quick",), dict(action="store_true")), (("--json",), dict(action="store_true"))],
    ("bench", "addon"): [(("--quick",), dict(action="store_true")), (("--json",), dict(action="store_true"))],
    ("bench", "batch"): [(("--jobs",), dict(type=int, default=100)), (("--corrupt",), dict(type=float, default=0.1)),
                         (("--workers",), dict(type=int, default=2)), (("--rounds",), dict(type=int, default=2)),
                         (("--quick",), dict(action="store_true")), (("--json",), dict(action="store_true"))],
    ("batch",): [(("--jobs",), dict(required=True)), (("--out",), dict(required=True)),
                 (("--workers",), dict(type=int, default=1)), (("--overwrite",), dict(action="store_true")),
                 (("--resume",), dict(action="store_true",
                                      help="continue a cancelled run: skip complete jobs, write only missing takes")),
                 (("--force",), dict(action="store_true",
                                     help="write every job's rig even when the fit says it is unusable")),
                 (("--ray",), dict(default=None, metavar="ADDRESS",
                                   help="run the jobs on a Ray cluster: auto | local | HOST:PORT")),
                 (("--ray-worker",), dict(default=None, metavar="PROGRAM",
                                          help="worker program on the Ray nodes (blender, or a Python with bpy)"))],
    ("rig",): [(("mesh",), dict(help="GLB/glTF/OBJ/FBX/PLY/STL file")), (("--out",), dict(required=True)),
               (("--overwrite",), dict(action="store_true")),
               (("--strip-rig",), dict(action="store_true", help="drop a rig the file already has")),
               (("--mode",), dict(choices=["clean", "paper"], default="clean")), (("--json",), dict(action="store_true")),
               (("--force",), dict(action="store_true",
                                   help="write the rig even when the fit says it is unusable (the report says why)")),
               (("--check",), dict(action="store_true",
                                   help="read the written GLB back and check its 35 bones and vertex groups")),
               (("--bone-names",), dict(choices=["smal", "blender", "unreal"], default="smal",
                                        help="bone names in the file: SMAL's, or side-suffixed (.L/.R, _l/_r) with "
                                             "<out>.bonemap.json beside it"))],
    ("retarget",): [(("source",), dict(help="Kirin clip .npz, BVH (any skeleton), or animated GLB/glTF/FBX/.blend")),
                    (("--onto",), dict(required=True, help="the rigged quadruped GLB/glTF/FBX/.blend to animate")),
                    (("--out",), dict(required=True, help=".glb or .fbx; the bone map goes beside it")),
                    (("--map",), dict(default=None, help="bone map JSON (as written beside an earlier output)")),
                    (("--take",), dict(action="append", default=None, help="only this source animation (repeat)")),
                    (("--in-place",), dict(action="store_true")), (("--no-foot-lock",), dict(action="store_true")),
                    (("--overwrite",), dict(action="store_true")), (("--json",), dict(action="store_true"))],
    ("data", "images"): [(("--out",), dict(required=True)), (("--per-category",), dict(type=int, default=2)),
                         (("--categories",), dict(nargs="*", default=None)), (("--seed",), dict(type=int, default=0)),
                         (("--samples",), dict(type=int, default=8)), (("--overwrite",), dict(action="store_true"))],
    ("demo",): [(("--out",), dict(default="out")), (("--overwrite",), dict(action="store_true")),
                (("--seconds",), dict(type=float, default=4.0))],
}


def all_commands() -> dict[tuple[str, ...], tuple[str, str, str]]:
    """The core's commands and the add-on's, in that order."""
    return {**core_cli.COMMANDS, **COMMANDS}


def all_arguments() -> dict[tuple[str, ...], list[tuple[tuple[str, ...], dict]]]:
    """The arguments of :func:`all_commands`."""
    return {**core_cli.ARGUMENTS, **ARGUMENTS}


def main(argv: list[str] | None = None) -> int:
    """Run one `kirin` subcommand (core or add-on); the exit code (2 and one sentence for bad input)."""
    return core_cli.main(argv, commands=all_commands(), arguments=all_arguments())


if __name__ == "__main__":
    raise SystemExit(main())
