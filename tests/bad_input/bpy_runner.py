"""Runs the bad-input cases that need Blender in ONE process (the PyPI bpy module): ``kirin`` CLI cases through
``kirin_core.cli.main``, batch argument cases through ``kirin_addon.batch.main``, and one batch of bad jobs.

    python tests/bad_input/bpy_runner.py CASES.json RESULTS.json

CASES.json: {"inputs": DIR, "work": DIR, "cli": [[id, argv], …], "batch_args": [[id, argv], …],
"jobs": [[id, line], …]}. Each CLI/batch case runs in its own folder ``work/<id>`` (made with the same fixtures as
test_cli.py's); the result holds the exit code, stderr, and the folder's snapshot before and after."""
from __future__ import annotations

import contextlib
import hashlib
import io
import json
import sys
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))


def snapshot(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha1(p.read_bytes()).hexdigest() if p.is_file() else "dir"
            for p in sorted(folder.rglob("*"))}


def case_folder(work: Path, cid: str) -> Path:
    d = work / cid
    d.mkdir(parents=True)
    (d / "existing.glb").write_bytes(b"not touched")
    (d / "a_dir").mkdir()
    (d / "a_dir.glb").mkdir()
    (d / "a_file").write_text("a file\n")
    (d / "a_file.jsonl").write_text("")
    return d


def run(fn, argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = fn(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
        except BaseException:  # noqa: BLE001 - a traceback is what the corpus looks for
            traceback.print_exc(file=err)
            code = -1
    return code, err.getvalue()


def main() -> int:
    spec = json.loads(Path(sys.argv[1]).read_text(encoding="utf-8"))
    inputs, work = Path(spec["inputs"]), Path(spec["work"])
    from kirin_addon import batch
    from kirin_core.cli import main as kirin
    results = {}
    for group, fn in (("cli", kirin), ("batch_args", batch.main)):
        for cid, argv in spec[group]:
            d = case_folder(work, cid)
            before = snapshot(d)
            code, err = run(fn, [a.replace("{out}", str(d)).replace("{in}", str(inputs)) for a in argv])
            results[cid] = {"code": code, "err": err, "changed": snapshot(d) != before}
    # the bad jobs: one batch, one line each (plus one good job that must still run)
    d = work / "jobs"
    d.mkdir()
    jobs = d / "jobs.jsonl"
    jobs.write_text("".join(line.replace("{in}", json.dumps(str(inputs))[1:-1]) + "\n"
                            for _, line in spec["jobs"]), encoding="utf-8")
    out = d / "out"
    code, err = run(batch.main, ["--jobs", str(jobs), "--out", str(out)])
    report = json.loads((out / "report.json").read_text(encoding="utf-8")) if (out / "report.json").exists() else {}
    by_line = {r.get("line"): r for r in report.get("jobs", [])}
    results["_batch"] = {"code": code, "err": err, "listing": sorted(str(p.relative_to(out)) for p in out.rglob("*"))}
    for n, (cid, _) in enumerate(spec["jobs"], 1):
        results[cid] = {"record": by_line.get(n)}
    Path(sys.argv[2]).write_text(json.dumps(results, ensure_ascii=False), encoding="utf-8")
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    import os
    os._exit(code)
