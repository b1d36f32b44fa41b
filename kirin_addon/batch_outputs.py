"""A batch job's output files: ``DIR/<id>/<id>_<take>.<format>`` — the take names, which files exist, which are
whole, and what a job keeps (``--resume``) or skips (all there). bpy-free; :mod:`kirin_addon.batch` runs the jobs."""
from __future__ import annotations

from pathlib import Path

from kirin_core.errors import KirinError

from . import batch_motions
from .batch_motions import resolve  # noqa: F401  (a job's paths are relative to its jobs file)

MAGIC = {"glb": b"glTF", "fbx": b"Kaydara FBX Binary"}


def take_names(job: dict, base: Path) -> list[str] | None:
    """The take names of a (checked) job: ``gen<i>``/``gen<i>_v<k>`` for prompts, ``direct``, the motion files' takes
    (:func:`kirin_addon.batch_motions.planned_names`; None while an animated file's animations are unread)."""
    if job.get("prompts"):
        v = int(job.get("variations", 1))
        return [f"gen{i}" if v == 1 else f"gen{i}_v{k}" for i in range(len(job["prompts"])) for k in range(v)]
    if job.get("direct") is not None:
        return ["direct"]
    return batch_motions.planned_names(job["motions"], base)


def outputs(job: dict, out: Path, names: list[str]) -> list[Path]:
    return [out / job["id"] / f"{job['id']}_{n}.{f}" for n in names for f in job["formats"]]


def is_complete(p: Path) -> bool:
    """A finished output: non-empty with its format's header (outputs are written atomically, so this is whole)."""
    try:
        with open(p, "rb") as fh:
            head = fh.read(32)
    except OSError:
        return False
    return head.startswith(MAGIC.get(p.suffix.lower().lstrip("."), b"")) and len(head) > 0


def existing_outputs(job: dict, out: Path, base: Path, names: list[str] | None = None):
    """(all targets, the complete ones that exist, the ones that exist but are not complete Kirin outputs); no
    targets while the take names are unknown (an animated motion file not yet read)."""
    targets = outputs(job, out, names or take_names(job, base) or [])
    exist = [p for p in targets if p.exists()]
    return targets, [p for p in exist if is_complete(p)], [p for p in exist if not is_complete(p)]


class AllExist(Exception):
    """Every output of the job exists and is complete (found once its motion files were read): it is skipped."""


def kept(job: dict, out: Path, base: Path, names: list[str], overwrite: bool, resume: bool, rec: dict) -> set:
    """The job's existing outputs to keep (``--resume``); one sentence for a partial file or for some outputs without
    ``--resume``; :class:`AllExist` when all are there."""
    targets, complete, partial = existing_outputs(job, out, base, names)
    if partial and not overwrite:
        raise KirinError(f"{partial[0]} exists but is not a complete {partial[0].suffix[1:].upper()} file; "
                         f"pass --overwrite to replace it")
    if not complete or overwrite:
        return set()
    if len(complete) == len(targets):
        raise AllExist(complete)
    if not resume:
        raise KirinError(f"{len(complete)} of its {len(targets)} output files exist ({complete[0].name}); pass "
                         f"--resume to write only the missing ones or --overwrite to redo the job")
    rec["kept"] = [str(p) for p in complete]
    return set(complete)
