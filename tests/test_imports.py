"""kirin_core never imports bpy, and importing it (or any of its modules) does not pull in torch.

Modules that are training / ONNX-export / research tools may import torch; they must be listed in
TORCH_ALLOWED. They are imported last, so a run-time module that imports torch cannot hide behind one of them.
Nothing in kirin_core may import bpy, ever.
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
