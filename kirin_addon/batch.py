"""Batch entry for technical directors: many assets × motions in one go, headless.

    blender -b -P <extension>/batch.py -- --jobs jobs.jsonl --out DIR [--workers N] [--overwrite|--resume] [--force]
    python -m kirin_addon.batch --jobs jobs.jsonl --out DIR [--workers N] [--overwrite|--resume] [--force]  # PyPI bpy

(In a development checkout the script is ``kirin_addon/batch.py``; in the installed extension it sits at the
extension's root.) ``jobs.jsonl`` holds one JSON object per line (blank lines and ``#`` lines are skipped)::

    {"id": "wolf_walk", "mesh": "meshes/wolf.glb", "strip_rig": true, "motions": ["clips/walk.npz", "trot.bvh",
     "library/Husky.glb#Walk,Gallop"], "formats": ["glb", "fbx"], "engine": "unity"}
    {"id": "horse_gen", "preset": "horse", "prompts": ["a horse canters in a circle"], "seconds": 4, "seed": 1,
     "image": "refs/horse.png", "variations": 2, "in_place": false, "loop": false, "fps": 30}

A job is an asset — ``mesh`` (GLB/glTF/OBJ/FBX/PLY/STL, auto-rigged; relative paths are relative to the jobs
file) or ``preset`` (the shipped template under a species preset) — plus either ``prompts``/``prompt`` (generation
through the ONNX run-time path) or ``motions`` (files retargeted onto the asset: whatever ``kirin retarget`` reads
as a SOURCE — a clip ``.npz``, a BVH of any skeleton, a GLB/glTF/FBX/.blend with animations, one take per animation
named ``<file stem>_<animation>``, ``"file.glb#Walk,Gallop"`` picking some; :mod:`kirin_addon.batch_motions`), plus
``formats`` (default ``["glb"]``) and an optional engine preset. Instead of prompts or motions, ``direct`` is a
directed take (:mod:`kirin_core.diffusion.direct`: prompt segments joined, a path, marks, an in-between, a join or a
re-do; its clip files relative to the jobs file), written as the take ``direct``. ``bone_names`` ("smal", "blender",
"unreal") and ``ground`` ("root_motion", "in_place") are the export's bone-name style and ground bone
(:func:`kirin_addon.export.export_asset`). A mesh whose rig the verdict calls unusable
(:mod:`kirin_core.rig.verdict`: not a quadruped, or too unsure) fails its job with that one sentence and writes
nothing, unless the job has ``"force": true`` or the batch ``--force`` (the record then has ``"forced": true`` and
``"forced_reason"``). Each take is written to ``DIR/<id>/<id>_<take>.<format>`` atomically.

**Every job is checked before any work** (:func:`check_job`: each key's type and range, unknown keys with the
nearest valid name, ids): a bad job — or a broken line — fails alone with one sentence and the others go on. Ids
are kept as written, Unicode included (``"id": "狼_walk"`` writes ``DIR/狼_walk/狼_walk_walk.glb``); an id that
cannot be a folder name (a path separator, ``..``, control or ``<>:"|?*`` characters, more than 100 characters) is
refused in one sentence, never rewritten.

**Existing outputs.** Outputs are never replaced without ``--overwrite``. A job whose outputs all exist and are
complete (non-empty, with the GLB/FBX header; outputs are written atomically, so a file with its final name is
whole) is *skipped* — ``"status": "skipped (exists)"``, not a failure — so re-running a batch does only what is
missing. A job with only some of its outputs (a run cancelled or killed in its middle) fails with one sentence
unless ``--resume`` is given: ``--resume`` writes just the missing takes of such jobs (the existing files are kept,
and the takes are the same, generation being seeded) and skips the complete ones; it is for continuing a cancelled or
crashed run with the same jobs file and ``--out``. ``--overwrite`` redoes every job; it and ``--resume`` exclude
each other.

**The report.** ``DIR/report.json`` lists every job of the run with its status (``ok``, ``failed``,
``skipped (exists)``, ``cancelled``); a skipped job's record carries its outputs and the rig numbers of the earlier
run's record (``"from_previous_run": true``). The report of the run before is never lost: it is kept as
``DIR/report.prev.json`` (one generation). Exit code 0 when no job failed, 1 when any did, 2 for bad arguments, 130
when cancelled.

**Cancel.** Ctrl-C, SIGINT or SIGTERM stops the batch within 2 s: workers are told to stop (SIGTERM to their process
groups) and killed if they have not within 1.5 s; the job in progress is dropped (its temporary files removed, its
finished takes kept), ``report.json`` is written with what finished and every other job ``"cancelled"``, and the
``kirin-batch-*`` folder is removed. A worker whose parent dies (``kill -9``) stops by itself within a second.

**Leftovers of a killed run.** A run killed outright (SIGKILL, power loss) can leave a ``DIR/kirin-batch-*`` folder and
hidden temporary files (``DIR/<id>/.<name>.kirin-tmp-XXXXXXXX.glb``). The next run on the same ``--out`` removes
them before it starts — only folders holding Kirin's ``.kirin-batch`` marker file and files holding the
``.kirin-tmp-`` marker in their name (in the folders of the jobs file's ids; in other sub-folders, which another
Kirin command could be writing into, only such files older than an hour), and only while no other batch is writing
there (a batch holds a lock on ``DIR``; a second batch on the same folder is refused in one sentence).

``--workers N`` runs the jobs in N subprocesses (each with 1/N of the CPU threads) and merges their reports.
"""
from __future__ import annotations

import sys

if __package__ in (None, ""):
    # Run as a script (blender -b -P …/batch.py): import the package this file belongs to, then run its main.
    import importlib
    from pathlib import Path as _P
    _here = _P(__file__).resolve().parent
    if str(_here.parent) not in sys.path:
        sys.path.insert(0, str(_here.parent))
    _mod = importlib.import_module(f"{_here.name}.batch")
    _argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    _code = _mod.main(_argv)
    sys.stdout.flush()
    import os as _os
    _os._exit(_code)           # Blender would otherwise go on (and return 0) after -P

import argparse  # noqa: E402
import gc  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import shutil  # noqa: E402
import signal  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402
from pathlib import Path  # noqa: E402

from kirin_core.errors import KirinError

from . import batch_motions  # noqa: E402
from .batch_jobs import JobError, _sentence, check_job, read_jobs  # noqa: E402,F401  (public here too)
from .batch_workers import (CANCEL, CANCELLED, FAILED, OK, PREV_REPORT, REPORT, SKIPPED,  # noqa: E402,F401
                            STOP_GRACE_S, TEMP_DIR_MARKER, TEMP_DIR_PREFIX, _record, _watch_parent, _worker_command,
                            run_parallel)
from .batch_outputs import MAGIC, existing_outputs, is_complete, take_names  # noqa: E402,F401  (public here too)
from .batch_outputs import AllExist as _AllExist, kept as _kept, resolve as _resolve  # noqa: E402

try:
    import fcntl  # noqa: E402
except ImportError:          # Windows: no lock on the output folder (and no stale clean-up while one might run)
    fcntl = None

def _temp_mark() -> str:
    from kirin_core.fileio import TEMP_MARK
    return TEMP_MARK


# ---- one job (inside Blender) -------------------------------------------------------------------------------------
FORCE_HINT = 'rig it anyway with "force": true in the job (or batch --force)'


def run_job(job: dict, out: Path, base: Path, overwrite: bool, say=print, force: bool = False,
            resume: bool = False) -> dict:
    """One job; never raises for the job's own failures (the record says why). A KeyboardInterrupt (cancel) passes
    through after the temporary files are removed."""
    from kirin_core.diffusion.direct import direct
    from kirin_core.fileio import check_input_file
    from kirin_core.pipeline import template_asset
    from kirin_core.request import GenerationRequest
    import bpy

    from . import autorig, blender_io, export, takes
    from .import_mesh import import_mesh_file
    t0 = time.perf_counter()
    rec = _record(job, FAILED)
    try:
        if job.get("_error"):
            raise JobError(job["_error"])
        prompts = job.get("prompts") or []
        folder = out / job["id"]
        if folder.exists() and not folder.is_dir():
            raise JobError(f"{folder} is a file, so the job's folder cannot be made; move it or change the id")
        names = take_names(job, base)             # (None: an animated motion file's takes are known once read)
        skip = _kept(job, out, base, names, overwrite, resume, rec) if names is not None else set()
        # cheap checks first (a bad preset, mesh or motion file fails before the expensive rig)
        if job.get("mesh"):
            check_input_file(_resolve(job["mesh"], base), "mesh")
        if job.get("image"):
            check_input_file(_resolve(job["image"], base), "image")
        if job.get("preset"):
            asset = template_asset(str(job["preset"]))       # (an unknown preset fails before any generation)
        clips = []
        if prompts:
            image = job.get("image") and str(_resolve(job["image"], base))
            mdl = job.get("model") and str(_resolve(job["model"], base))
            requests = [GenerationRequest(prompt=p, image=image, seconds=float(job.get("seconds", 4.0)),
                                          seed=int(job.get("seed", 0)), guidance=job.get("guidance"),
                                          variations=int(job.get("variations", 1)),
                                          flight_guidance=job.get("flight_guidance"),
                                          candidates=job.get("candidates")) for p in prompts]
            for request in requests:          # (every prompt checked before the first is generated)
                clips += takes.generate_clips(request, say=lambda m: None, model=mdl)
        elif job.get("direct") is not None:
            mdl = job.get("model") and str(_resolve(job["model"], base))
            clips = [direct(takes.generator(mdl), job["direct"], base=base,
                            say=lambda m: None, lock=False)]          # locked once, by the bake
        else:
            named = batch_motions.load(job["motions"], base, int(job.get("fps", 30)))
            clips = [c for _, c in named]
            if names != [n for n, _ in named]:            # (the takes as read are the ones written)
                names = [n for n, _ in named]
                skip = _kept(job, out, base, names, overwrite, resume, rec)
        # the asset
        blender_io.empty_scene(fps=int(job.get("fps", 30)))
        if job.get("mesh"):
            obj = import_mesh_file(_resolve(job["mesh"], base), strip_rig=bool(job.get("strip_rig", False)),
                                   apply_transform=True)
            rig = autorig.compute_rig(obj, mode=job.get("mode", "clean"))
            rec["fit_residual_pct"] = round(100 * rig.fit.residual, 3)
            rec["confidence"] = round(float(rig.fit.confidence), 3)
            reason = autorig.refusal(rig, FORCE_HINT)
            arm = autorig.apply_rig(obj, rig, force=force or bool(job.get("force", False)), force_hint=FORCE_HINT)
            rec["forced"] = reason is not None
            if reason is not None:
                rec["forced_reason"] = reason
            rec["warnings"] = autorig.rig_warnings(rig)
        else:
            arm, obj = blender_io.template_objects(asset)
        # takes → files
        for name, clip in zip(names, clips):
            todo = [out / job["id"] / f"{job['id']}_{name}.{f}" for f in job["formats"]]
            if all(p in skip for p in todo):
                continue
            action = takes.bake_take(arm, clip, f"{job['id']}_{name}", in_place=bool(job.get("in_place", False)),
                                     loop=bool(job.get("loop", False)),
                                     foot_lock=not job.get("motions") and bool(job.get("foot_lock", True)))
            takes.use_take(arm, action)
            for p, fmt in zip(todo, job["formats"]):
                if p in skip:
                    continue
                p.parent.mkdir(parents=True, exist_ok=True)
                export.export_asset(p, fmt=fmt, engine=job.get("engine"), overwrite=overwrite, objects=[arm, obj],
                                    bone_names=job.get("bone_names") or "smal", ground=job.get("ground"))
                rec["outputs"].append(str(p))
            # the next take goes on the same rig: drop this action from the armature (files hold it)
            arm.animation_data.action = None
            bpy.data.actions.remove(action)
        rec["takes"] = len(clips)
        rec["status"] = OK
    except _AllExist as done:
        rec = _skipped(job, done.args[0], _previous(out))
    except (JobError, KirinError) as exc:
        rec["error"] = _sentence(str(exc))
    except Exception as exc:  # noqa: BLE001 — a batch never dies of one job
        rec["error"] = _sentence(f"{type(exc).__name__}: {exc}")
        rec["traceback"] = traceback.format_exc(limit=6)
    rec["seconds"] = round(time.perf_counter() - t0, 3)
    if CANCEL.flag and rec["status"] != OK:            # an operator swallowed the interrupt: still cancelled
        rec.update(status=CANCELLED, error=None)
        rec.pop("traceback", None)
    state = {OK: "ok", CANCELLED: "cancelled", SKIPPED: "skipped"}.get(rec["status"], "FAILED")
    detail = f"{len(rec['outputs'])} file(s)" if rec["status"] == OK else rec["error"] or ""
    say(f"kirin batch: job {rec['id']}: {state} in {rec['seconds']:.1f} s — {detail}", flush=True)
    return rec


def _interruptible(fn):
    """``fn()`` with the cancel signal raising KeyboardInterrupt inside it; None when it was interrupted."""
    try:
        try:
            CANCEL.raise_now = True
            return fn()
        finally:
            CANCEL.raise_now = False
    except KeyboardInterrupt:
        CANCEL.flag = True
        return None


def run_sequential(jobs: list[dict], out: Path, base: Path, overwrite: bool, force: bool, resume: bool,
                   stream=None) -> list[dict]:
    """Run ``jobs`` here in order; each record is also appended to ``stream`` (a worker's progress file) as soon
    as the job ends. On cancel the job in progress and the rest are ``cancelled``."""
    records = []
    for job in jobs:
        if CANCEL.flag:
            break
        rec = _interruptible(lambda: run_job(job, out, Path(job.get("_base", base)), overwrite, force=force,
                                             resume=resume))
        if rec is None:                                 # interrupted between the job's end and here
            CANCEL.flag = True
            rec = _record(job, CANCELLED)
        records.append(rec)
        gc.collect()              # a job's cyclic garbage (bpy wrappers, arrays) goes now: memory stays flat
        if stream is not None:
            stream.write(json.dumps(rec, ensure_ascii=False) + "\n")
            stream.flush()
        if rec["status"] == CANCELLED:
            break
    return records


def _lock(out: Path) -> int | None:
    """An exclusive lock on the output folder for this batch (and its workers); JobError if another batch holds it."""
    if fcntl is None:
        return None
    fd = os.open(out, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        raise JobError(f"Another kirin batch is writing into {out}; wait for it to finish or choose another --out.")
    return fd


OTHER_TEMP_AGE_S = 3600      # a marked temporary file in a folder that is no job's of this run: removed after 1 h


def clean_stale(out: Path, job_ids, dirs: bool = True, locked: bool = True) -> int:
    """Remove what a killed batch left in ``out`` (called while this batch holds the lock on ``out``, so no other
    batch is writing there): ``kirin-batch-*`` folders that hold the marker file, and files with Kirin's
    temporary-file marker in their name in ``out`` and in the folders of ``job_ids``; in other sub-folders (which some
    other Kirin command might be writing into right now) only marked files older than an hour. Without the lock
    (``locked`` False: no fcntl, Windows) another batch might be running there, so only what is older than an hour
    goes. Returns how many went."""
    mark = _temp_mark()
    n = 0
    now = time.time()

    def old(p: Path) -> bool:
        try:
            return now - p.stat().st_mtime >= OTHER_TEMP_AGE_S
        except OSError:
            return False
    for d in out.glob(TEMP_DIR_PREFIX + "*") if dirs else ():
        marker = d / TEMP_DIR_MARKER
        if d.is_dir() and not d.is_symlink() and marker.is_file() and (locked or old(marker)):
            shutil.rmtree(d, ignore_errors=True)
            n += 1
    ours = {out, *(out / i for i in job_ids)} if locked else {out}
    try:
        others = [d for d in out.iterdir() if d.is_dir() and d not in ours and not d.name.startswith(TEMP_DIR_PREFIX)]
    except OSError:
        others = []
    for folder in [*ours, *others]:
        try:
            entries = list(folder.iterdir())
        except OSError:
            continue
        for f in entries:
            if not (f.name.startswith(".") and mark in f.name and f.is_file() and not f.is_symlink()):
                continue
            try:
                if (folder in ours and locked) or old(f):
                    f.unlink()
                    n += 1
            except OSError:
                pass
    return n


def _finished_anyway(job: dict, rec: dict, out: Path, base: Path, since: float) -> dict:
    """A cancelled job's record, mended where its worker was stopped after its files were in place but before it
    could say so: the complete outputs this run wrote (modified since ``since``) are listed, and when they are all
    of the job's it is ``ok`` — so the report and the folder say the same (``--resume`` skips those files)."""
    if rec["status"] != CANCELLED:
        return rec
    try:
        targets, complete, _ = existing_outputs(job, out, base)
        mine = [p for p in complete if p.stat().st_mtime >= since]
    except Exception:  # noqa: BLE001 - the record stands as it is
        return rec
    if targets and len(mine) == len(targets):
        return dict(_record(job, OK, outputs=mine), seconds=rec.get("seconds"), note="finished as the batch was "
                    "cancelled")
    return dict(rec, outputs=[str(p) for p in mine]) if mine else rec


def _drop_empty(out: Path, records: list[dict], existed: set[str]) -> None:
    """Remove the empty job folders this run made for jobs that wrote nothing."""
    for r in records:
        if r["status"] != OK and r["id"] not in existed:
            d = out / r["id"]
            try:
                if d.is_dir() and not any(d.iterdir()):
                    d.rmdir()
            except OSError:
                pass


def _previous(out: Path) -> dict:
    try:
        rep = json.loads((out / REPORT).read_text(encoding="utf-8"))
        return {r["id"]: r for r in rep.get("jobs", []) if isinstance(r, dict) and "id" in r}
    except (OSError, ValueError, TypeError, AttributeError):
        return {}


def _skipped(job: dict, complete: list[Path], prev: dict) -> dict:
    rec = _record(job, SKIPPED, outputs=complete)
    old = prev.get(job["id"])
    if old and old.get("status") in (OK, SKIPPED):
        rec.update({k: v for k, v in old.items() if k not in ("id", "line", "status", "outputs", "error",
                                                             "seconds", "kept")})
        rec["from_previous_run"] = True
    rec["seconds"] = 0.0
    return rec


def write_report(out: Path, report: dict, path: Path | None = None) -> Path:
    """``report.json`` written atomically; the one it replaces is kept as ``report.prev.json``."""
    rp = path or out / REPORT
    fd, tmp = tempfile.mkstemp(prefix=f".{rp.stem}{_temp_mark()}", suffix=".json", dir=rp.parent)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(json.dumps(report, indent=1, ensure_ascii=False))
    os.chmod(tmp, 0o644)
    if path is None and rp.exists():
        os.replace(rp, out / PREV_REPORT)
    os.replace(tmp, rp)
    return rp


class _Parser(argparse.ArgumentParser):
    def error(self, message):                      # one line, as every Kirin bad-input answer
        self.exit(2, f"{self.prog}: {message.rstrip('.')} (see {self.prog} --help).\n")


def main(argv: list[str] | None = None) -> int:
    ap = _Parser(prog="kirin batch", description="Kirin batch: assets × motions → GLB/FBX files.")
    ap.add_argument("--jobs", required=True, help="jobs file (.jsonl, one JSON object per line)")
    ap.add_argument("--out", required=True, help="output folder (report.json goes here)")
    ap.add_argument("--workers", type=int, default=1, help="run the jobs in N subprocesses")
    ap.add_argument("--overwrite", action="store_true", help="replace existing output files (redo every job)")
    ap.add_argument("--resume", action="store_true",
                    help="continue a cancelled run: skip complete jobs, write only the missing takes of the others")
    ap.add_argument("--force", action="store_true",
                    help="write every job's rig even when the fit says it is unusable (the report says why)")
    ap.add_argument("--ray", default=None, metavar="ADDRESS",
                    help="run the jobs on a Ray cluster: auto | local | HOST:PORT (kirin_addon/batch_ray.py)")
    ap.add_argument("--ray-worker", default=None, metavar="PROGRAM",
                    help="the worker program on the Ray nodes (blender, or a Python with bpy); default: this one")
    ap.add_argument("--report", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--base", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    try:
        a = ap.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0) and 2
    t0 = time.perf_counter()
    CANCEL.__init__()
    saved = CANCEL.install()
    try:
        return _main(a, t0)
    finally:
        for s, h in saved.items():
            try:
                signal.signal(s, h)
            except (ValueError, OSError, TypeError):
                pass


def _main(a, t0: float) -> int:
    jobs_file, out = Path(a.jobs).resolve(), Path(a.out).resolve()
    lock_fd = None
    try:
        if not 1 <= a.workers <= 64:
            raise JobError(f"--workers must be from 1 to 64; got {a.workers}.")
        if a.overwrite and a.resume:
            raise JobError("--overwrite and --resume exclude each other; --resume keeps what exists, --overwrite "
                           "redoes it.")
        if out.exists() and not out.is_dir():
            raise JobError(f"The output {out} is a file, not a folder.")
        for name in (REPORT, PREV_REPORT):
            if (out / name).exists() and not (out / name).is_file():
                raise JobError(f"{out / name} is a folder, so the batch's report cannot be written; move it.")
        jobs = read_jobs(jobs_file)
        if not jobs:
            raise JobError(f"The jobs file {jobs_file} holds no jobs.")
        if a.ray and not a.worker:              # a cluster that does not answer: one sentence before any work
            from .batch_ray import connect
            connect(a.ray, JobError)
        if not a.worker:
            out.mkdir(parents=True, exist_ok=True)
        if not out.is_dir():
            raise JobError(f"The output folder {out} does not exist.")
        if not os.access(out, os.W_OK | os.X_OK):
            raise JobError(f"The output folder {out} is not writable.")
        if not a.worker:
            lock_fd = _lock(out)
    except (JobError, OSError) as exc:
        msg = str(exc) if isinstance(exc, JobError) else f"The output folder {out} cannot be made ({exc.strerror})."
        print(f"kirin batch: {msg}", file=sys.stderr)
        return 2
    base = Path(a.base).resolve() if a.base else jobs_file.parent
    if a.worker:
        CANCEL.quiet = True
        if os.environ.get("KIRIN_BATCH_PARENT", "").isdigit():
            _watch_parent(int(os.environ["KIRIN_BATCH_PARENT"]))
        with open(a.report, "a", encoding="utf-8") as stream:
            records = run_sequential(jobs, out, base, a.overwrite, a.force, a.resume, stream)
        return 130 if CANCEL.flag else 0
    try:
        stale = clean_stale(out, [j["id"] for j in jobs], locked=lock_fd is not None)
        if stale:
            print(f"kirin batch: removed {stale} temporary file(s)/folder(s) a killed run left in {out}", flush=True)
        print(f"kirin batch: {len(jobs)} job(s) from {jobs_file.name} → {out} ({a.workers} worker(s))", flush=True)
        prev = _previous(out)
        existed = {j["id"] for j in jobs if (out / j["id"]).exists()}
        by_id: dict[str, dict] = {}
        todo = []
        for j in jobs:
            if j.get("_error"):
                by_id[j["id"]] = dict(_record(j, FAILED, j["_error"]), seconds=0.0)
                continue
            if not a.overwrite:
                try:
                    targets, complete, partial = existing_outputs(j, out, base)
                except Exception:  # noqa: BLE001 - the job itself will say what is wrong
                    targets, complete, partial = [], [], []
                if targets and len(complete) == len(targets):
                    by_id[j["id"]] = _skipped(j, complete, prev)
                    print(f"kirin batch: job {j['id']}: skipped — its {len(complete)} file(s) exist", flush=True)
                    continue
            todo.append(j)
        started = time.time()
        if a.ray and todo:
            from .batch_ray import run_ray
            recs = run_ray(sys.modules[__name__], todo, out, base, a.overwrite, a.force, a.resume, a.ray,
                           a.ray_worker)
        elif a.workers > 1 and len(todo) > 1:
            recs = run_parallel(todo, out, base, a.overwrite, min(a.workers, len(todo)), a.force, a.resume, lock_fd)
        else:
            recs = run_sequential(todo, out, base, a.overwrite, a.force, a.resume)
            done = {r["id"] for r in recs}
            recs += [_record(j, CANCELLED) for j in todo if j["id"] not in done]
        by_id.update({r["id"]: r for r in recs})
        CANCEL.flag = CANCEL.flag or any(r["status"] == CANCELLED for r in recs)
        records = [_finished_anyway(j, by_id[j["id"]], out, base, started) for j in jobs]
        clean_stale(out, [j["id"] for j in jobs], dirs=False)   # what this run's killed workers left
        _drop_empty(out, records, existed)
        count = {s: sum(r["status"] == s for r in records) for s in (OK, FAILED, SKIPPED, CANCELLED)}
        report = {"format": "kirin-batch-report", "version": 2, "jobs_file": str(jobs_file), "out": str(out),
                  "workers": a.workers, "ray": a.ray, "status": "cancelled" if CANCEL.flag else "complete",
                  "overwrite": a.overwrite, "resume": a.resume,
                  "seconds": round(time.perf_counter() - t0, 3), "jobs": records, "ok": count[OK],
                  "failed": count[FAILED], "skipped": count[SKIPPED], "cancelled": count[CANCELLED],
                  "previous_report": PREV_REPORT if (out / REPORT).exists() else None}
        rp = write_report(out, report)
    finally:
        if lock_fd is not None:
            os.close(lock_fd)
    summary = (f"{count[OK]} ok, {count[FAILED]} failed, {count[SKIPPED]} skipped (exist), "
               f"{count[CANCELLED]} cancelled in {report['seconds']:.1f} s; report {rp}")
    print(f"kirin batch: {'cancelled — ' if CANCEL.flag else ''}{summary}", flush=True)
    for r in records:
        if r["status"] == FAILED:
            print(f"kirin batch: FAILED {r['id']}: {r['error']}", file=sys.stderr)
    if CANCEL.flag:
        return 130
    return 1 if count[FAILED] else 0


def cli_batch(args) -> int:
    argv = ["--jobs", args.jobs, "--out", args.out, "--workers", str(args.workers)]
    if getattr(args, "ray", None):
        argv += ["--ray", args.ray]
    if getattr(args, "ray_worker", None):
        argv += ["--ray-worker", args.ray_worker]
    if args.overwrite:
        argv.append("--overwrite")
    if getattr(args, "resume", False):
        argv.append("--resume")
    if getattr(args, "force", False):
        argv.append("--force")
    return main(argv)


if __name__ == "__main__":
    raise SystemExit(main())
