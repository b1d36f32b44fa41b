"""Batch entry for technical directors: many assets × motions in one go, headless.

    blender -b -P <extension>/batch.py -- --jobs jobs.jsonl --out DIR [--workers N] [--overwrite] [--force]
    python -m kirin_addon.batch --jobs jobs.jsonl --out DIR [--workers N] [--overwrite] [--force]   # PyPI bpy

(In a development checkout the script is ``kirin_addon/batch.py``; in the installed extension it sits at the
extension's root.) ``jobs.jsonl`` holds one JSON object per line (blank lines and ``#`` lines are skipped)::

    {"id": "wolf_walk", "mesh": "meshes/wolf.glb", "strip_rig": true, "motions": ["clips/walk.npz", "trot.bvh"],
     "formats": ["glb", "fbx"], "engine": "unity"}
    {"id": "horse_gen", "preset": "horse", "prompts": ["a horse canters in a circle"], "seconds": 4, "seed": 1,
     "image": "refs/horse.png", "variations": 2, "in_place": false, "loop": false, "fps": 30}

A job is an asset — ``mesh`` (GLB/glTF/OBJ/FBX/PLY/STL, auto-rigged; relative paths are relative to the jobs
file) or ``preset`` (the shipped template under a species preset) — plus either ``prompts``/``prompt`` (generation
through the ONNX run-time path) or ``motions`` (our clip ``.npz`` or BVH files, retargeted onto the asset), plus
``formats`` (default ``["glb"]``) and an optional engine preset. A mesh whose rig the verdict calls unusable
(:mod:`kirin_core.rig.verdict`: not a quadruped, or too unsure) fails its job with that one sentence and writes
nothing, unless the job has ``"force": true`` or the batch ``--force`` (the record then has ``"forced": true`` and
``"forced_reason"``). Each take is written to
``DIR/<id>/<id>_<take>.<format>`` atomically; existing files are never replaced without ``--overwrite`` (the job
fails before doing any work). A failed job (or a broken line) is reported in one line and the others go on;
``DIR/report.json`` lists every job; the exit code is 1 when any job failed, 2 for bad arguments.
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
import json  # noqa: E402
import os  # noqa: E402
import re  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402
from pathlib import Path  # noqa: E402

FORMATS = ("glb", "fbx")
JOB_KEYS = {"id", "mesh", "preset", "strip_rig", "prompt", "prompts", "image", "seconds", "seed", "guidance",
            "flight_guidance", "variations", "motions", "formats", "engine", "in_place", "loop", "foot_lock", "fps",
            "mode", "model", "force"}


class JobError(Exception):
    pass


# ---- jobs file ----------------------------------------------------------------------------------------------------
def read_jobs(path: Path) -> list[dict]:
    """Parsed jobs; a line that is not a valid job becomes ``{"id": "line N", "_error": sentence}``."""
    if not path.is_file():
        raise JobError(f"The jobs file {path} does not exist.")
    jobs, ids = [], set()
    for n, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        job: dict = {"_line": n}
        try:
            d = json.loads(s)
            if not isinstance(d, dict):
                raise JobError("a job must be a JSON object")
            job.update(d)                   # (keys starting with "_" come from a worker's share of the jobs)
            job["_line"] = d.get("_line", n)
            job["id"] = _job_id(d, n)
            unknown = sorted(k for k in set(d) - JOB_KEYS if not k.startswith("_"))
            if unknown:
                raise JobError(f"unknown key(s) {', '.join(unknown)}")
            if not job.get("_error"):
                _check_job(job)
            if job["id"] in ids:
                raise JobError(f"the id {job['id']!r} is used twice")
        except (json.JSONDecodeError, JobError) as exc:
            msg = exc.msg if isinstance(exc, json.JSONDecodeError) else str(exc)
            job = {"id": job.get("id") or f"line{n}", "_line": n, "_error": f"line {n} of {path.name}: {msg}."}
        ids.add(job["id"])
        jobs.append(job)
    return jobs


def _job_id(d: dict, n: int) -> str:
    raw = str(d.get("id") or "")
    if not raw:
        src = d.get("mesh") or d.get("preset") or "job"
        raw = f"{Path(str(src)).stem}_{n}"
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", raw).strip("._")
    if not safe:
        raise JobError(f"the id {raw!r} has no usable characters")
    return safe


def _check_job(job: dict) -> None:
    if "force" in job and not isinstance(job["force"], bool):
        raise JobError(f"\"force\" must be true or false, got {job['force']!r}")
    if bool(job.get("mesh")) == bool(job.get("preset")):
        raise JobError("give exactly one of \"mesh\" (a file) or \"preset\" (a template species)")
    prompts = _prompts(job)
    motions = job.get("motions") or []
    if isinstance(motions, str):
        job["motions"] = motions = [motions]
    if bool(prompts) == bool(motions):
        raise JobError("give either \"prompts\" (generation) or \"motions\" (files to retarget), not both or neither")
    fmts = job.get("formats") or ["glb"]
    if isinstance(fmts, str):
        fmts = [fmts]
    bad = [f for f in fmts if str(f).lower() not in FORMATS]
    if bad:
        raise JobError(f"unknown format(s) {', '.join(map(str, bad))}; Kirin writes glb and fbx")
    job["formats"] = [str(f).lower() for f in fmts]


def _prompts(job: dict) -> list[str]:
    p = job.get("prompts", job.get("prompt"))
    if p is None:
        return []
    return [p] if isinstance(p, str) else list(p)


# ---- one job (inside Blender) -------------------------------------------------------------------------------------
def _resolve(p: str, base: Path) -> Path:
    q = Path(p).expanduser()
    return q if q.is_absolute() else (base / q)


def _outputs(job: dict, out: Path, names: list[str]) -> list[Path]:
    return [out / job["id"] / f"{job['id']}_{n}.{f}" for n in names for f in job["formats"]]


FORCE_HINT = 'rig it anyway with "force": true in the job (or batch --force)'


def run_job(job: dict, out: Path, base: Path, overwrite: bool, say=print, force: bool = False) -> dict:
    import bpy

    from . import autorig, blender_io, export, takes
    from ._core import core
    from .import_mesh import import_mesh_file
    KirinError = core("errors").KirinError
    t0 = time.perf_counter()
    rec = {"id": job["id"], "line": job.get("_line"), "status": "failed", "outputs": [], "error": None}
    try:
        if job.get("_error"):
            raise JobError(job["_error"])
        # motions first (cheap, and a bad file fails before the expensive rig)
        prompts = _prompts(job)
        if prompts:
            names = []
            variations = int(job.get("variations", 1))
            for i, _ in enumerate(prompts):
                names += [f"gen{i}" if variations == 1 else f"gen{i}_v{k}" for k in range(variations)]
        else:
            paths = [_resolve(m, base) for m in job["motions"]]
            names = [re.sub(r"[^A-Za-z0-9_.-]+", "_", p.stem) for p in paths]
            if len(set(names)) != len(names):
                names = [f"{i}_{n}" for i, n in enumerate(names)]
        targets = _outputs(job, out, names)
        if not overwrite:
            exist = [p for p in targets if p.exists()]
            if exist:
                raise JobError(f"{exist[0]} already exists; pass --overwrite to replace it")
        clips = []
        if prompts:
            for p in prompts:
                clips += takes.generate_clips(p, job.get("image") and str(_resolve(job["image"], base)),
                                              seconds=float(job.get("seconds", 4.0)), seed=int(job.get("seed", 0)),
                                              guidance=job.get("guidance"), variations=int(job.get("variations", 1)),
                                              flight_guidance=job.get("flight_guidance"), say=lambda m: None,
                                              model=job.get("model") and str(_resolve(job["model"], base)))
        else:
            clips = [takes.load_motion(p) for p in paths]
        # the asset
        bpy.ops.wm.read_factory_settings(use_empty=True)
        scene = bpy.context.scene
        scene.render.fps, scene.render.fps_base = int(job.get("fps", 30)), 1.0
        if job.get("mesh"):
            mesh_path = _resolve(job["mesh"], base)
            obj = import_mesh_file(mesh_path, strip_rig=bool(job.get("strip_rig", False)), apply_transform=True)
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
            model = core("body.model").load_default_model()
            beta = model.preset(str(job["preset"]))
            verts = model.shaped_vertices(beta)
            joints = model.rest_joints(vertices=verts)
            lift = [0.0, 0.0, float(verts[:, 2].min())]
            arm, obj = blender_io.rigged_mesh(f"Kirin_{job['preset']}", verts - lift, model.faces, model.weights,
                                              joints - lift)
        # takes → files
        for name, clip in zip(names, clips):
            action = takes.bake_take(arm, clip, f"{job['id']}_{name}", in_place=bool(job.get("in_place", False)),
                                     loop=bool(job.get("loop", False)),
                                     foot_lock=bool(prompts) and bool(job.get("foot_lock", True)))
            takes.use_take(arm, action)
            for fmt in job["formats"]:
                p = out / job["id"] / f"{job['id']}_{name}.{fmt}"
                p.parent.mkdir(parents=True, exist_ok=True)
                export.export_asset(p, fmt=fmt, engine=job.get("engine"), overwrite=overwrite, objects=[arm, obj])
                rec["outputs"].append(str(p))
            # the next take goes on the same rig: drop this action from the armature (files hold it)
            arm.animation_data.action = None
            bpy.data.actions.remove(action)
        rec["takes"] = len(clips)
        rec["status"] = "ok"
    except (JobError, KirinError) as exc:
        rec["error"] = str(exc).rstrip(".") + "."
    except Exception as exc:  # noqa: BLE001 — a batch never dies of one job
        rec["error"] = f"{type(exc).__name__}: {exc}".rstrip(".") + "."
        rec["traceback"] = traceback.format_exc(limit=6)
    rec["seconds"] = round(time.perf_counter() - t0, 3)
    state = "ok" if rec["status"] == "ok" else "FAILED"
    detail = f"{len(rec['outputs'])} file(s)" if rec["status"] == "ok" else rec["error"]
    say(f"kirin batch: job {rec['id']}: {state} in {rec['seconds']:.1f} s — {detail}", flush=True)
    return rec


# ---- the driver ---------------------------------------------------------------------------------------------------
def _worker_command(jobs_file: Path, out: Path, report: Path, overwrite: bool, force: bool = False) -> list[str]:
    import bpy
    args = ["--jobs", str(jobs_file), "--out", str(out), "--workers", "1", "--report", str(report),
            "--base", str(jobs_file.parent)]
    if overwrite:
        args.append("--overwrite")
    if force:
        args.append("--force")
    if bpy.app.binary_path and Path(bpy.app.binary_path).name.lower().startswith("blender"):
        return [bpy.app.binary_path, "-b", "--python-exit-code", "1", "-P", str(Path(__file__).resolve()), "--",
                *args, "--worker"]
    return [sys.executable, "-m", f"{__package__}.batch", *args, "--worker"]


def run_parallel(jobs: list[dict], out: Path, base: Path, overwrite: bool, workers: int,
                 force: bool = False) -> list[dict]:
    """Split the jobs round-robin over ``workers`` subprocesses; each writes a partial report; merge in job order."""
    with tempfile.TemporaryDirectory(prefix="kirin-batch-", dir=out) as tmp:
        procs = []
        env = dict(os.environ)
        threads = str(max(1, (os.cpu_count() or 1) // workers))
        for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "KIRIN_THREADS"):
            env[k] = threads
        root = str(Path(__file__).resolve().parents[1])
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        for w in range(workers):
            part = [dict(j, _base=str(base)) for j in jobs[w::workers]]
            if not part:
                continue
            jf = Path(tmp) / f"jobs_{w}.jsonl"
            jf.write_text("".join(json.dumps(j) + "\n" for j in part))
            rp = Path(tmp) / f"report_{w}.json"
            procs.append((subprocess.Popen(_worker_command(jf, out, rp, overwrite, force), env=env), rp, part))
        records = []
        for proc, rp, part in procs:
            proc.wait()
            if rp.exists():
                records += json.loads(rp.read_text())["jobs"]
            else:
                records += [{"id": j["id"], "line": j.get("_line"), "status": "failed", "outputs": [],
                             "error": f"its worker process died (exit code {proc.returncode})."} for j in part]
    order = {j["id"]: i for i, j in enumerate(jobs)}
    return sorted(records, key=lambda r: order.get(r["id"], 1 << 30))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="kirin batch", description="Kirin batch: assets × motions → GLB/FBX files.")
    ap.add_argument("--jobs", required=True, help="jobs file (.jsonl, one JSON object per line)")
    ap.add_argument("--out", required=True, help="output folder (report.json goes here)")
    ap.add_argument("--workers", type=int, default=1, help="run the jobs in N subprocesses")
    ap.add_argument("--overwrite", action="store_true", help="replace existing output files")
    ap.add_argument("--force", action="store_true",
                    help="write every job's rig even when the fit says it is unusable (the report says why)")
    ap.add_argument("--report", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--base", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    try:
        a = ap.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0) and 2
    t0 = time.perf_counter()
    jobs_file, out = Path(a.jobs).resolve(), Path(a.out).resolve()
    try:
        if a.workers < 1:
            raise JobError(f"--workers must be at least 1; got {a.workers}.")
        if out.exists() and not out.is_dir():
            raise JobError(f"The output {out} is a file, not a folder.")
        jobs = read_jobs(jobs_file)
        if not jobs:
            raise JobError(f"The jobs file {jobs_file} holds no jobs.")
        out.mkdir(parents=True, exist_ok=True)
        if not os.access(out, os.W_OK):
            raise JobError(f"The output folder {out} is not writable.")
    except (JobError, OSError) as exc:
        print(f"kirin batch: {exc}", file=sys.stderr)
        return 2
    base = Path(a.base).resolve() if a.base else jobs_file.parent
    if not a.worker:
        print(f"kirin batch: {len(jobs)} job(s) from {jobs_file.name} → {out} ({a.workers} worker(s))", flush=True)
    if a.workers > 1 and len(jobs) > 1:
        records = run_parallel(jobs, out, base, a.overwrite, min(a.workers, len(jobs)), a.force)
    else:
        records = [run_job(j, out, Path(j.pop("_base", base)), a.overwrite, force=a.force) for j in jobs]
    failed = [r for r in records if r["status"] != "ok"]
    report = {"format": "kirin-batch-report", "version": 1, "jobs_file": str(jobs_file), "out": str(out),
              "workers": a.workers, "seconds": round(time.perf_counter() - t0, 3), "jobs": records,
              "ok": len(records) - len(failed), "failed": len(failed)}
    rp = Path(a.report) if a.report else out / "report.json"
    tmp = rp.with_name(rp.name + ".part")
    tmp.write_text(json.dumps(report, indent=1))
    os.replace(tmp, rp)
    if not a.worker:
        print(f"kirin batch: {report['ok']} ok, {report['failed']} failed in {report['seconds']:.1f} s; report {rp}")
        for r in failed:
            print(f"kirin batch: FAILED {r['id']}: {r['error']}", file=sys.stderr)
    return 1 if failed else 0


def cli_batch(args) -> int:
    argv = ["--jobs", args.jobs, "--out", args.out, "--workers", str(args.workers)]
    if args.overwrite:
        argv.append("--overwrite")
    if getattr(args, "force", False):
        argv.append("--force")
    return main(argv)


if __name__ == "__main__":
    raise SystemExit(main())
