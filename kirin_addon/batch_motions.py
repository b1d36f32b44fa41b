"""A batch job's ``"motions"``: every kind of file `kirin retarget` reads as a SOURCE, as named takes.

* a Kirin clip ``.npz`` or a BVH (:func:`kirin_core.pipeline.load_motion`; a BVH of any skeleton, by the automatic
  map) is one take, named after the file's stem: ``walk.npz`` → ``walk``;
* a GLB/glTF/FBX/.blend with animations (:func:`kirin_addon.retarget_rig.load_source_clips`: each animation sampled
  on the file's own skeleton and read into a Kirin clip with the same automatic bone map, in an empty Blender file
  that is reset again afterwards, so the job's export holds only its asset) gives one take per animation, named
  ``<file stem>_<animation>``: ``Wolf.glb`` → ``Wolf_Walk``, ``Wolf_Gallop`` … (so the files are
  ``<id>_Wolf_Walk.glb``; an FBX's ``Armature|Walk`` is its take ``Walk``). ``"Wolf.glb#Walk,Gallop"`` takes only
  those animations, in that order; each must exist.

Take names keep letters, digits, ``_``, ``-`` and ``.`` (anything else becomes ``_``); when two takes of a job would
share a name, every take gets its position in front (``0_walk``, ``1_walk``). Bad input is one sentence: a file
that is not a motion file (checked with the job, before any work), a missing or unreadable file, a file with no
animation (or not the one named), a skeleton that is not a quadruped's.
"""
from __future__ import annotations

import re
from pathlib import Path

CLIP_SUFFIXES = (".npz", ".bvh")
RIG_SUFFIXES = (".glb", ".gltf", ".fbx", ".blend")           # as kirin_addon.retarget_rig.RIG_SUFFIXES (bpy-free)
KINDS = ".npz clip, .bvh, or a .glb/.gltf/.fbx/.blend with animations"
_PICK = re.compile(r"^(.+?\.(?:glb|gltf|fbx|blend))#(.*)$", re.IGNORECASE | re.DOTALL)


def split(entry: str) -> tuple[str, list[str] | None]:
    """``"Wolf.glb#Walk,Gallop"`` → ``("Wolf.glb", ["Walk", "Gallop"])``; a plain file name → ``(name, None)``."""
    m = _PICK.match(entry)
    if m is None:
        return entry, None
    return m.group(1), [t.strip() for t in m.group(2).split(",")]


def check(entries: list[str]) -> str | None:
    """What is wrong with a job's ``motions`` list (its files' kinds and take picks), or None; no file is read."""
    for entry in entries:
        file, picked = split(entry)
        suffix = Path(file).suffix.lower()
        if picked is not None:
            if not all(picked):
                return f"\"motions\" holds {entry!r}, whose list of animations after '#' has an empty name"
            if len(set(picked)) != len(picked):
                return f"\"motions\" holds {entry!r}, which names an animation twice"
        elif "#" in file and Path(file.split("#")[0]).suffix.lower() in CLIP_SUFFIXES:
            return (f"\"motions\" holds {entry!r}: a .npz or .bvh file is one take, so '#' (picking animations) is "
                    f"for .glb/.gltf/.fbx/.blend files")
        elif suffix not in CLIP_SUFFIXES + RIG_SUFFIXES:
            return f"\"motions\" holds {Path(file).name!r}, which is not a motion file Kirin reads ({KINDS})"
    return None


def _safe(name: str) -> str:
    return re.sub(r"[^\w.-]+", "_", name)


def _unique(names: list[str]) -> list[str]:
    return names if len(set(names)) == len(names) else [f"{i}_{n}" for i, n in enumerate(names)]


def resolve(p: str, base: Path) -> Path:
    """A job's path: relative ones are relative to the jobs file's folder (``base``)."""
    q = Path(p).expanduser()
    return q if q.is_absolute() else (base / q)


def planned_names(entries: list[str], base: Path) -> list[str] | None:
    """The take names before any file is read, or None when a file's animations are known only once it is read (an
    animated file without a '#' pick)."""
    names = []
    for entry in entries:
        file, picked = split(entry)
        stem = resolve(file, base).stem
        if Path(file).suffix.lower() in CLIP_SUFFIXES:
            names.append(stem)
        elif picked is None:
            return None
        else:
            names += [f"{stem}_{_take(t)}" for t in picked]
    return _unique([_safe(n) for n in names])


def load(entries: list[str], base: Path, fps: int = 30) -> list[tuple[str, object]]:
    """Every take of the job's motion files: ``[(take name, MotionClip), …]`` (see the module docstring).

    An animated file is read into an empty Blender file (the factory startup file, ``fps``: the animation is sampled at
    the job's frame rate), so nothing of the job before can clash with its actions' names, and once its animations are
    sampled Blender is reset again: after an animated file the open file is empty (at ``fps``), so nothing of the
    source reaches the job's export. A batch worker's scene is the job's own (:func:`kirin_addon.batch.run_job`
    resets it before each job), so this is no loss there; do not call it on a scene you want to keep."""
    from . import blender_io
    try:
        named = _read(entries, base, fps)
    finally:
        if any(Path(split(e)[0]).suffix.lower() in RIG_SUFFIXES for e in entries):
            blender_io.empty_scene(fps=fps)
    names = _unique([_safe(n) for n, _ in named])
    return [(n, c) for n, (_, c) in zip(names, named)]


def _read(entries: list[str], base: Path, fps: int) -> list[tuple[str, object]]:
    from kirin_core.errors import KirinError
    from kirin_core.fileio import check_input_file
    from kirin_core.pipeline import load_motion

    from . import blender_io
    named = []
    for entry in entries:
        file, picked = split(entry)
        path = resolve(file, base)
        if path.suffix.lower() in CLIP_SUFFIXES:
            named.append((path.stem, load_motion(path)))
            continue
        from .retarget_rig import load_source_clips
        check_input_file(path, "motion")
        blender_io.empty_scene(fps=fps)
        try:       # (an FBX's actions are named "<object>|<take>": every one is read, then picked by its take)
            clips = load_source_clips(path, None if path.suffix.lower() == ".fbx" else picked)
        except KirinError as exc:
            raise KirinError(_as_motion_file(str(exc), path)) from None
        got = {**{_take(c.name): c for c in clips}, **{c.name: c for c in clips}}
        missing = [t for t in picked or () if t not in got]
        if missing:
            raise KirinError(f"The motion file {path.name} has no animation named {missing[0]!r}.")
        clips = [got[t] for t in picked] if picked else clips
        named += [(f"{path.stem}_{_take(c.name)}", c) for c in clips]
    return named


def _take(action: str) -> str:
    """An action's take name: ``"Armature|Walk"`` (how Blender names an FBX's takes) → ``"Walk"``."""
    return action.rsplit("|", 1)[-1] or action


def _as_motion_file(msg: str, path: Path) -> str:
    """`kirin retarget`'s sentence about its SOURCE, said of a job's motion file."""
    if "has no armature" in msg:
        return f"The motion file {path.name} has no armature, so it holds no quadruped animation to retarget."
    return "The motion file " + msg[len("SOURCE "):] if msg.startswith("SOURCE ") else msg
