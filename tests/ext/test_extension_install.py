"""build.py's linux-x64 zip installed as a real extension into the PyPI bpy module (Blender's own
``extensions.package_install_files``), enabled, and driven through its operators — in a subprocess with its own
Blender user folder, so the test process and ~/.config stay untouched.

Slow (a 90 MB build + install). Offline it reuses the wheel cache ``.cache/wheels``; without cache and network it
skips with the reason."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("bpy", reason="the PyPI bpy module is not installed")
ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
import build  # noqa: E402

pytestmark = [pytest.mark.slow, pytest.mark.bpy]


@pytest.fixture(scope="module")
def linux_zip(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    try:
        return build.build("linux-x64", "3.11", out, offline=False, say=lambda *a: None)
    except build.BuildError as exc:
        pytest.skip(f"cannot build the extension here (no cached wheels and no index?): {exc}")


def test_zip_layout(linux_zip):
    import zipfile
    names = zipfile.ZipFile(linux_zip).namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names
    assert "kirin_core/__init__.py" in names and "models/kirin_quadruped.npz" in names
    wheels = [n for n in names if n.startswith("wheels/")]
    assert {w.split("/")[1].split("-")[0] for w in wheels} == {"scipy", "onnxruntime", "tokenizers", "pillow"}
    assert not any("numpy" in n for n in wheels)
    assert not any("__pycache__" in n for n in names)
    manifest = zipfile.ZipFile(linux_zip).read("blender_manifest.toml").decode()
    assert 'platforms = ["linux-x64"]' in manifest and "./wheels/scipy" in manifest
    assert linux_zip.stat().st_size < 120e6


@pytest.fixture(scope="module")
def denoiser(tmp_path_factory):
    """A tiny test denoiser (needs torch), so the installed extension runs a real generation; "" without torch."""
    try:
        import torch  # noqa: F401
    except ImportError:
        return ""
    sys.path.insert(0, str(ROOT / "tests"))
    from tiny_denoiser import make_tiny_denoiser
    return str(make_tiny_denoiser(tmp_path_factory.mktemp("tinyden")))


def test_install_enable_and_run(linux_zip, denoiser, tmp_path):
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "res"), BLENDER_USER_CONFIG=str(tmp_path / "cfg"),
               BLENDER_USER_SCRIPTS=str(tmp_path / "scripts"), OMP_NUM_THREADS="1")
    r = subprocess.run([sys.executable, str(Path(__file__).with_name("install_and_run.py")), str(linux_zip),
                        denoiser],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("KIRIN_RESULT ")]
    assert r.returncode == 0 and line, r.stdout[-2000:] + r.stderr[-2000:]
    res = json.loads(line[-1].split(" ", 1)[1])
    assert res["install"] == ["FINISHED"] and res["enabled"]
    # the core and the models come from inside the installed extension, not from this checkout
    # (`import kirin_core` is the copy bundled inside the extension: kirin_addon._core.install)
    assert Path(res["core_file"]).parent == Path(res["core_bundled"]) == Path(res["addon_file"]).parent / "kirin_core"
    assert str(tmp_path) in res["core_file"] and str(tmp_path) in res["model_file"] and res["one_error"]
    site = [Path(p) for p in res["wheel_site"]]
    assert any((p / "scipy").is_dir() and (p / "onnxruntime").is_dir() for p in site), res["wheel_site"]
    assert res["auto_rig"] == ["FINISHED"] and res["bones"] == 35 and res["groups"] >= 35
    if denoiser:                    # a real generation through the installed operator (bundled core, ONNX path)
        assert res["generate"] == ["FINISHED"], res.get("generate_error")
        assert res["action"]
    elif res["generate"] != ["FINISHED"]:          # no denoiser at all: one clear sentence, not a traceback
        assert "denoiser" in res["generate_error"].lower()
    # Rodin: refused while offline; online, the stub's mesh lands in the extension's own user folder and imports
    assert res["rodin_offline_poll"] is False
    assert res["rodin"] == ["FINISHED"], res.get("rodin_error")
    assert res["rodin_vertices"] > 1000
    cache = Path(res["rodin_cache"])
    assert str(tmp_path) in str(cache) and cache.name == "rodin" and list(cache.glob("rodin_wolf_*.glb"))
