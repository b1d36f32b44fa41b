"""The batch job schema (:mod:`kirin_addon.batch`): every key of a job checked before any work — its type and
range, unknown keys with the nearest valid name, ids that can be folder names — and the jobs file read line by line,
a bad line failing alone with one sentence. No bpy."""
from __future__ import annotations

import difflib
import json
import math
import re
import unicodedata
from pathlib import Path

from kirin_core.errors import KirinError

from . import batch_motions

FORMATS = ("glb", "fbx")
MODES = ("clean", "paper")
JOB_KEYS = {"id", "mesh", "preset", "strip_rig", "prompt", "prompts", "image", "seconds", "seed", "guidance",
            "flight_guidance", "variations", "candidates", "motions", "formats", "engine", "in_place", "loop",
            "foot_lock", "fps", "mode", "model", "force", "bone_names", "ground", "direct"}
BOOL_KEYS = ("strip_rig", "in_place", "loop", "foot_lock", "force")
TEXT_KEYS = ("mesh", "preset", "image", "engine", "model")
MAX_PROMPTS = 64
MAX_MOTIONS = 256
MAX_ID = 100
MIN_SECONDS, MAX_SECONDS = 0.1, 60.0          # generation clamps to 1–10 s with a message; beyond this is a typo

class JobError(Exception):
    pass


def _sentence(msg: str) -> str:
    """One line ending in a full stop (an exception's text may hold newlines: Blender's operator errors do)."""
    return " ".join(str(msg).split()).rstrip(".") + "."


def _show(v, n: int = 40) -> str:
    s = json.dumps(v, ensure_ascii=False)
    return s if len(s) <= n else s[:n - 1] + "…"


def _number(job: dict, key: str, lo: float, hi: float, integer: bool = False, lo_open: bool = False) -> None:
    if key not in job or job[key] is None:
        job.pop(key, None)
        return
    v = job[key]
    kind = "a whole number" if integer else "a number"
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise JobError(f"\"{key}\" must be {kind}, got {_show(v)}")
    if integer and v != int(v):
        raise JobError(f"\"{key}\" must be {kind}, got {_show(v)}")
    if (v <= lo if lo_open else v < lo) or v > hi:
        fmt = (lambda x: str(int(x))) if integer else (lambda x: f"{x:g}")
        low = f"above {fmt(lo)} and at most" if lo_open else f"from {fmt(lo)} to"
        raise JobError(f"\"{key}\" must be {low} {fmt(hi)}, got {_show(v)}")
    job[key] = int(v) if integer else float(v)


def _texts(job: dict, key: str, what: str, limit: int) -> list[str]:
    v = job[key]
    items = [v] if isinstance(v, str) else v
    if not isinstance(items, list) or not items or not all(isinstance(x, str) for x in items):
        raise JobError(f"\"{key}\" must be {what} or a list of {'texts' if what == 'text' else 'them'}, "
                       f"got {_show(v)}")
    if not all(x.strip() for x in items):
        raise JobError(f"\"{key}\" holds an empty {'text' if what == 'text' else 'file name'}")
    if len(items) > limit:
        raise JobError(f"\"{key}\" holds {len(items)} entries; a job takes at most {limit}")
    return items


def check_job(job: dict) -> None:
    """The job schema, checked before any work (raises JobError with the reason, normalises ``job`` in place)."""
    unknown = sorted(k for k in job if k not in JOB_KEYS and not k.startswith("_"))
    if unknown:
        k = unknown[0]
        near = difflib.get_close_matches(k, sorted(JOB_KEYS), n=1, cutoff=0.6)
        hint = f" (did you mean \"{near[0]}\"?)" if near else f"; the keys are {', '.join(sorted(JOB_KEYS))}"
        raise JobError(f"unknown key \"{k}\"{hint}")
    for k in BOOL_KEYS:
        if k in job and not isinstance(job[k], bool):
            raise JobError(f"\"{k}\" must be true or false, got {_show(job[k])}")
    for k in TEXT_KEYS:
        if k in job and job[k] is not None and (not isinstance(job[k], str) or not job[k].strip()):
            raise JobError(f"\"{k}\" must be a non-empty text, got {_show(job[k])}")
    if bool(job.get("mesh")) == bool(job.get("preset")):
        raise JobError("give exactly one of \"mesh\" (a file) or \"preset\" (a template species)")
    if "prompt" in job and "prompts" in job:
        raise JobError("give \"prompt\" or \"prompts\", not both")
    pkey = "prompts" if "prompts" in job else "prompt" if "prompt" in job else None
    prompts = _texts(job, pkey, "text", MAX_PROMPTS) if pkey and job[pkey] is not None else []
    motions = _texts(job, "motions", "a file name", MAX_MOTIONS) if job.get("motions") is not None else []
    if motions and batch_motions.check(motions):                  # (kinds and '#' picks; no file is read here)
        raise JobError(batch_motions.check(motions))
    direct = job.get("direct")
    if sum(map(bool, (prompts, motions, direct is not None))) != 1:
        raise JobError("give one of \"prompts\" (generation), \"motions\" (files to retarget) or \"direct\" (a "
                       "directed take: segments, a path, marks, in-between, join or re-do)")
    if direct is not None:
        from kirin_core.diffusion.direct import check_spec
        try:
            check_spec(direct)
        except KirinError as exc:
            raise JobError(f"\"direct\": {str(exc)[0].lower()}{str(exc)[1:]}") from None
    if prompts:
        job["prompts"] = prompts
        job.pop("prompt", None)
    elif motions:
        job["motions"] = motions
    fmts = job.get("formats", ["glb"])
    if isinstance(fmts, str):
        fmts = [fmts]
    if not isinstance(fmts, list) or not fmts or not all(isinstance(f, str) for f in fmts):
        raise JobError(f"\"formats\" must be a list such as [\"glb\", \"fbx\"], got {_show(job.get('formats'))}")
    bad = [f for f in fmts if f.lower() not in FORMATS]
    if bad:
        raise JobError(f"unknown format {_show(bad[0])}; Kirin writes glb and fbx")
    job["formats"] = list(dict.fromkeys(f.lower() for f in fmts))
    for key, allowed in (("bone_names", ("smal", "blender", "unreal")), ("ground", ("root_motion", "in_place"))):
        if key in job and job[key] is not None and job[key] not in allowed:
            raise JobError(f"\"{key}\" must be one of {', '.join(allowed)}, got {_show(job[key])}")
    if "mode" in job and job["mode"] not in MODES:
        raise JobError(f"\"mode\" must be \"clean\" or \"paper\", got {_show(job['mode'])}")
    from kirin_core import pipeline as pl
    _number(job, "seconds", MIN_SECONDS, MAX_SECONDS)
    _number(job, "seed", 0, pl.MAX_SEED, integer=True)
    _number(job, "guidance", 0, pl.MAX_GUIDANCE, lo_open=True)
    _number(job, "flight_guidance", 0, pl.MAX_FLIGHT_GUIDANCE)
    _number(job, "variations", 1, pl.MAX_VARIATIONS, integer=True)
    _number(job, "candidates", 1, pl.MAX_CANDIDATES, integer=True)
    _number(job, "fps", 1, pl.MAX_FPS, integer=True)
    if job.get("engine") and job["engine"].lower() != "none":
        key = job["engine"].lower().replace(".", "").replace(" ", "")
        engines = ("unity", "unreal", "godot")
        try:
            from .export import ENGINE_PRESETS
            engines = tuple(ENGINE_PRESETS)
        except Exception:  # noqa: BLE001 - outside Blender: the names as documented
            pass
        if key not in engines:
            raise JobError(f"unknown engine preset {_show(job['engine'])}; choose one of {', '.join(engines)}")


def _check_id(raw) -> str:
    if not isinstance(raw, str):
        raise JobError(f"\"id\" must be text, got {_show(raw)}")
    s = raw                                   # kept exactly as written (no normalisation, no rewriting)
    if not s.strip():
        raise JobError("\"id\" is empty")
    if len(s) > MAX_ID:
        raise JobError(f"the id {_show(s)} is longer than {MAX_ID} characters")
    bad = sorted({c for c in s if c in '/\\<>:"|?*' or unicodedata.category(c).startswith("C")})
    if bad or s in (".", "..") or s != s.strip() or s.endswith(".") or s.startswith("."):
        what = f"the character(s) {' '.join(repr(c) for c in bad)}" if bad else "leading or trailing dots or spaces"
        raise JobError(f"the id {_show(s)} cannot be a folder name ({what}); use letters, digits, '_', '-' and '.'")
    return s


def _auto_id(d: dict, n: int) -> str:
    src = d.get("mesh") if isinstance(d.get("mesh"), str) else d.get("preset")
    stem = Path(src).stem if isinstance(src, str) and src.strip() else "job"
    safe = re.sub(r"[^\w.-]+", "_", stem).strip("._") or "job"
    return f"{safe}_{n}"


def read_jobs(path: Path) -> list[dict]:
    """Parsed, checked jobs; a line that is not a valid job becomes ``{"id": …, "_line": N, "_error": sentence}``."""
    if path.is_dir():
        raise JobError(f"The jobs file {path} is a folder, not a .jsonl file.")
    if not path.is_file():
        raise JobError(f"The jobs file {path} does not exist.")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise JobError(f"The jobs file {path} is not UTF-8 text (byte {exc.start}).") from None
    except OSError as exc:
        raise JobError(f"The jobs file {path} cannot be read ({exc.strerror or exc}).") from None
    jobs, ids = [], set()
    for n, line in enumerate(text.splitlines(), 1):
        s = line.strip().lstrip("\ufeff")
        if not s or s.startswith("#"):
            continue
        job: dict = {"_line": n}
        checked_id = None
        try:
            try:
                d = json.loads(s)
            except (json.JSONDecodeError, RecursionError) as exc:
                raise JobError(getattr(exc, "msg", "the JSON is nested too deeply")) from None
            if not isinstance(d, dict):
                raise JobError(f"a job must be a JSON object {{…}}, got {_show(d)}")
            job.update(d)                   # (keys starting with "_" come from a worker's share of the jobs)
            job["_line"] = d.get("_line", n)
            job["id"] = checked_id = _check_id(d["id"]) if "id" in d else _auto_id(d, n)
            if job["id"] in ids:
                checked_id = None
                raise JobError(f"the id {_show(job['id'])} is used twice")
            check_job(job)
        except JobError as exc:
            job = {"id": checked_id or f"line{n}", "_line": n,
                   "_error": f"line {n} of {path.name}: {_sentence(str(exc))}"}
        ids.add(job["id"])
        jobs.append(job)
    return jobs
