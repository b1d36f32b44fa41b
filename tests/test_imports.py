"""kirin_core never imports bpy, and importing it (or any of its modules) does not pull in torch.

Modules that are training / ONNX-export / research tools may import torch; they must be listed in
TORCH_ALLOWED. They are imported last, so a run-time module that imports torch cannot hide behind one of them.
Nothing in kirin_core may import bpy, ever. Layering: no module-level import circle in kirin_core, kirin_core.motion
never imports kirin_core.diffusion, and no circle inside kirin_core.diffusion even through imports inside functions.
"""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "kirin_core"

# Modules documented as training/export/research tools, allowed to import torch at import time. Keep explicit.
TORCH_ALLOWED: frozenset[str] = frozenset({
    "kirin_core.diffusion.denoiser",      # the torch network (training, ONNX export)
    "kirin_core.diffusion.train",         # `kirin train`
    "kirin_core.diffusion.export_onnx",   # torch → ONNX
    "kirin_core.diffusion.export_scorer", # `kirin export scorer`: trains the prompt scorer, torch → ONNX
    "kirin_core.diffusion.onnx_weights",  # ONNX → torch state dict (warm starts for training)
    "kirin_core.eval.evaluator",          # the contrastive text–motion evaluator (trained with torch)
})

_PROBE = r"""
import importlib, json, pkgutil, sys
import kirin_core
report = {"after_package": sorted(m for m in ("bpy", "torch") if m in sys.modules), "modules": {}, "errors": {}}
# __main__ is the `python -m kirin_core` script: importing it runs the CLI, so it is not probed.
allowed = set(json.loads(sys.argv[1]))
names = [m.name for m in pkgutil.walk_packages(kirin_core.__path__, "kirin_core.", onerror=lambda n: None)
         if not m.name.endswith(".__main__")]
names = [n for n in names if n not in allowed] + [n for n in names if n in allowed]
for name in names:
    before = {m for m in ("bpy", "torch") if m in sys.modules}
    try:
        importlib.import_module(name)
    except Exception as exc:  # report, do not hide
        report["errors"][name] = f"{type(exc).__name__}: {exc}"
    report["modules"][name] = sorted({m for m in ("bpy", "torch") if m in sys.modules} - before)
print(json.dumps(report))
"""


def _probe() -> dict:
    out = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(sorted(TORCH_ALLOWED))], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_importing_kirin_core_pulls_neither_bpy_nor_torch():
    report = _probe()
    assert report["after_package"] == [], "import kirin_core imported " + ", ".join(report["after_package"])
    assert report["modules"], "no kirin_core modules were found"
    assert not report["errors"], f"kirin_core modules fail to import: {report['errors']}"
    offenders = {m: heavy for m, heavy in report["modules"].items() if "bpy" in heavy}
    assert not offenders, f"modules importing bpy: {offenders}"
    torch_users = {m for m, heavy in report["modules"].items() if "torch" in heavy} - TORCH_ALLOWED
    assert not torch_users, f"modules importing torch at import time (not in TORCH_ALLOWED): {sorted(torch_users)}"


_BPY_IMPORT = re.compile(r"^\s*(import\s+bpy\b|from\s+bpy(\.|\s)|import\s+[\w\s,]*\bbpy\b)", re.MULTILINE)


def test_no_file_in_kirin_core_imports_bpy():
    offenders = []
    for path in CORE.rglob("*.py"):
        text = path.read_text(encoding="utf-8", errors="replace")
        if _BPY_IMPORT.search(text) or "importlib.import_module(\"bpy\")" in text \
                or "__import__(\"bpy\")" in text:
            offenders.append(str(path.relative_to(ROOT)))
    assert not offenders, f"bpy imported in kirin_core: {offenders}"


# ---- layering: who may import whom -------------------------------------------------------------------------------
def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


_MODULES = {_module_name(p): p for p in CORE.rglob("*.py")}


def _imports(path: Path, top_level_only: bool) -> set[str]:
    """The kirin_core modules a file imports (``from pkg import sub`` counts ``pkg.sub``); with ``top_level_only``
    the ones its module body imports, else also those inside functions. A module's own enclosing packages do not
    count (a submodule importing its package's other submodules is not a circle)."""
    import ast
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = set()
    for node in (tree.body if top_level_only else ast.walk(tree)):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1] + ([node.module] if node.module else []))
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)
    return {m for m in found if m in _MODULES and not (name == m or name.startswith(m + "."))}


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_circle_between_kirin_core_modules_at_import_time():
    graph = {m: _imports(p, top_level_only=True) for m, p in _MODULES.items()}
    assert not _circles(graph), f"module-level import circles in kirin_core: {_circles(graph)}"


def test_motion_never_imports_diffusion():
    """Motion features, clips and their decoding (kirin_core.motion.generated) do not depend on how the features were
    sampled: nothing in kirin_core.motion imports kirin_core.diffusion, not even inside a function."""
    offenders = {m: sorted(d for d in _imports(p, top_level_only=False) if d.startswith("kirin_core.diffusion"))
                 for m, p in _MODULES.items() if m.startswith("kirin_core.motion")}
    offenders = {m: d for m, d in offenders.items() if d}
    assert not offenders, f"kirin_core.motion imports kirin_core.diffusion: {offenders}"


def test_rig_never_imports_data_or_eval():
    """The auto-rig is what users run; its benchmarks (kirin_core.eval.rig_*) reach into the data folders, the rig
    never does: nothing in kirin_core.rig imports kirin_core.data or kirin_core.eval, not even inside a function."""
    offenders = {m: sorted(d for d in _imports(p, top_level_only=False)
                           if d.startswith(("kirin_core.data", "kirin_core.eval")))
                 for m, p in _MODULES.items() if m.startswith("kirin_core.rig")}
    offenders = {m: d for m, d in offenders.items() if d}
    assert not offenders, f"kirin_core.rig imports the data or the evaluations: {offenders}"


def test_no_import_circle_inside_diffusion_even_inside_functions():
    """The run-time path is one way: onnx_model (loading, checks) → sampler (guided sampling) → motion.generated
    (decoding); generate and direct above them."""
    diffusion = {m: p for m, p in _MODULES.items() if m.startswith("kirin_core.diffusion")}
    graph = {m: _imports(p, top_level_only=False) & set(diffusion) for m, p in diffusion.items()}
    assert not _circles(graph), f"import circles inside kirin_core.diffusion: {_circles(graph)}"
    assert "kirin_core.diffusion.onnx_model" not in _imports(diffusion["kirin_core.diffusion.sampler"], False)


def test_template_builder_is_in_no_import_circle_even_inside_functions():
    """The template builder (kirin_core.data.template) sits above rig/: it takes the skin groups from
    kirin_core.rig.skin_groups and the mesh primitives from kirin_core.rig.mesh_io, and the rig evaluations that build
    templates import it — no circle passes through it, not even through imports inside functions."""
    graph = {m: _imports(p, top_level_only=False) for m, p in _MODULES.items()}
    circles = [c for c in _circles(graph) if any(m.startswith("kirin_core.data.template") for m in c)]
    assert not circles, f"import circles through the template builder: {circles}"
    groups = _imports(_MODULES["kirin_core.rig.skin_groups"], top_level_only=False)
    assert groups <= {"kirin_core.body.skeleton"}, f"the skin groups import more than the skeleton: {sorted(groups)}"


def test_kirin_core_never_names_the_addon():
    """The core does not point at the add-on: no import of kirin_addon and no module path of it in a string (the
    `kirin` console script, kirin_addon.cli, joins the add-on's commands to the core's table)."""
    import ast
    offenders = []
    for name, path in _MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        docs = {id(n.body[0].value) for n in ast.walk(tree)
                if isinstance(n, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and n.body
                and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import) and any(a.name.split(".")[0] == "kirin_addon" for a in node.names):
                offenders.append(f"{name}:{node.lineno} import")
            elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "kirin_addon":
                offenders.append(f"{name}:{node.lineno} import")
            elif isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs \
                    and re.search(r"\bkirin_addon\.\w", node.value):
                offenders.append(f"{name}:{node.lineno} {node.value[:40]!r}")
    assert not offenders, f"kirin_core names kirin_addon: {offenders}"


def test_addon_imports_the_core_statically():
    """kirin_addon reaches kirin_core by ordinary imports (bundled in the extension, kirin_addon._core makes the copy
    inside it `kirin_core`), never by a module name in a string, so readers and tools can follow the path."""
    import ast
    offenders = []
    for path in sorted((ROOT / "kirin_addon").glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Call):
                f = node.func
                name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
                arg = node.args[0] if node.args else None
                text = arg.value if isinstance(arg, ast.Constant) and isinstance(arg.value, str) else ""
                if name == "core" or (name in ("import_module", "__import__") and text.startswith("kirin_core")):
                    offenders.append(f"{path.name}:{node.lineno}")
    assert not offenders, f"kirin_addon looks the core up by strings: {offenders}"


def test_addon_never_resets_the_preferences():
    """No add-on code calls ``wm.read_factory_settings``: it resets the preferences, so every enabled extension is
    disabled and Blender removes the extensions' wheels (a real Blender 4.3 batch did, under another process importing
    onnxruntime). An empty scene is ``blender_io.empty_scene`` (the factory startup file, preferences kept)."""
    import ast
    offenders = []
    for path in sorted((ROOT / "kirin_addon").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Attribute) and node.attr == "read_factory_settings":
                offenders.append(f"{path.name}:{node.lineno}")
    assert not offenders, f"kirin_addon resets Blender's preferences: {offenders}"
