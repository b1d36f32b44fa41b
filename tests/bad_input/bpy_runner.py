"""Runs the bad-input cases that need Blender in ONE process (the PyPI bpy module): ``kirin`` CLI cases through
``kirin_addon.cli.main`` (the console script), batch argument cases through ``kirin_addon.batch.main``, and one batch
of bad jobs.

    python tests/bad_input/bpy_runner.py CASES.json RESULTS.json

CASES.json: {"inputs": DIR, "work": DIR, "cli": [[id, argv], …], "batch_args": [[id, argv], …],
"jobs": [[id, line], …], "operators": [[id, operator, {property: value}, scene set-up], …]}. An operator case
runs in a fresh factory scene with the add-on registered; its result holds the operator's return (or the error it
reported: in background mode ``bpy.ops`` raises it as RuntimeError), and the data-block counts before and after.
Each CLI/batch case runs in its own folder ``work/<id>`` (made with the same fixtures as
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
    (d / "rep" / "report.json").mkdir(parents=True)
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


DATA = ("objects", "meshes", "armatures", "actions", "collections", "materials", "images", "cameras", "node_groups")


def _counts() -> dict:
    import bpy
    c = {k: len(getattr(bpy.data, k)) for k in DATA}
    c["scene_objects"] = len(bpy.context.scene.objects)
    c["nla_tracks"] = sum(len(o.animation_data.nla_tracks) for o in bpy.data.objects if o.animation_data)
    c["active_actions"] = sorted(o.animation_data.action.name for o in bpy.data.objects
                                 if o.animation_data and o.animation_data.action)
    return c


def _set_up(kind: str, inputs: Path) -> None:
    import bpy
    scene = bpy.context.scene
    if kind == "camera":
        cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
        scene.collection.objects.link(cam)
        bpy.context.view_layer.objects.active = cam
    elif kind.startswith("rig"):
        assert bpy.ops.kirin.add_template(preset="dog") == {"FINISHED"}
        if kind == "rig+take":
            assert bpy.ops.kirin.load_motion(filepath=str(inputs / "walk.npz")) == {"FINISHED"}
    elif kind == "nan_mesh":
        from kirin_addon import blender_io
        import numpy as np
        v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0.3, 0.5, 0.5]], float)
        f = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3], [1, 2, 4]])
        obj = blender_io.mesh_object_from_arrays("NaNMesh", v, f)
        obj.data.vertices[4].co = (float("nan"), 0.5, 0.5)       # (the arrays path drops NaN rows itself)
        bpy.context.view_layer.objects.active = obj
    elif kind == "empty_mesh":
        mesh = bpy.data.meshes.new("Empty")
        obj = bpy.data.objects.new("Empty", mesh)
        scene.collection.objects.link(obj)
        bpy.context.view_layer.objects.active = obj
    elif kind == "image_missing":
        assert bpy.ops.kirin.add_template(preset="dog") == {"FINISHED"}
        scene.kirin.use_image = True
        scene.kirin.image_path = str(inputs / "no_such.png")
    elif kind == "image_folder":
        assert bpy.ops.kirin.add_template(preset="dog") == {"FINISHED"}
        scene.kirin.use_image = True
        scene.kirin.image_path = str(inputs / "folder.png")
    elif kind != "empty":
        raise ValueError(kind)


def run_operators(cases, inputs: Path, work: Path) -> dict:
    import bpy

    import kirin_addon
    out = {}
    for cid, op, props, kind in cases:
        d = case_folder(work, cid)
        bpy.ops.wm.read_factory_settings(use_empty=True)
        kirin_addon.register()
        try:
            _set_up(kind, inputs)
            kw = {k: (v.replace("{out}", str(d)).replace("{in}", str(inputs)) if isinstance(v, str) else v)
                  for k, v in props.items()}
            before, files = _counts(), snapshot(d)
            group, name = op.split(".")
            err = io.StringIO()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                try:
                    ret, msg = sorted(getattr(getattr(bpy.ops, group), name)(**kw)), ""
                except RuntimeError as exc:
                    ret, msg = ["ERROR"], str(exc)
                except BaseException:  # noqa: BLE001
                    ret, msg = ["EXCEPTION"], traceback.format_exc()
            out[cid] = {"ret": ret, "msg": msg, "stderr": err.getvalue(), "counts": [before, _counts()],
                        "changed": snapshot(d) != files}
        except BaseException:  # noqa: BLE001 - a set-up failure is the case's failure
            out[cid] = {"ret": ["SETUP"], "msg": traceback.format_exc(), "stderr": "", "counts": [{}, {}],
                        "changed": False}
        finally:
            kirin_addon.unregister()
    return out


def main() -> int:
    spec = json.loads(Path(sys.argv[1]).read_text(encoding="utf-8"))
    inputs, work = Path(spec["inputs"]), Path(spec["work"])
    from kirin_addon import batch
    from kirin_addon.cli import main as kirin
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
    out.mkdir()
    (out / "jobfile").write_text("a file where the job's folder would go\n")
    code, err = run(batch.main, ["--jobs", str(jobs), "--out", str(out)])
    report = json.loads((out / "report.json").read_text(encoding="utf-8")) if (out / "report.json").exists() else {}
    by_line = {r.get("line"): r for r in report.get("jobs", [])}
    results["_batch"] = {"code": code, "err": err, "listing": sorted(str(p.relative_to(out)) for p in out.rglob("*"))}
    for n, (cid, _) in enumerate(spec["jobs"], 1):
        results[cid] = {"record": by_line.get(n)}
    results.update(run_operators(spec.get("operators", []), inputs, work))
    Path(sys.argv[2]).write_text(json.dumps(results, ensure_ascii=False), encoding="utf-8")
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    import os
    os._exit(code)
