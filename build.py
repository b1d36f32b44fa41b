#!/usr/bin/env python3
"""Build the installable Blender extension zips: ``dist/kirin-<version>-<platform>.zip``.

    python build.py                                   # Python 3.11 (Blender 4.2–5.0), every platform
    python build.py --platform linux-x64              # one platform
    python build.py --python 3.13 --platform linux-x64    # Blender 5.1+ and Debian's Blender 4.3 (Python 3.13)
    python build.py --offline                         # only the wheel cache, never the network

Layout of one zip (the extension's root *is* the add-on package, DESIGN.md §8):

    blender_manifest.toml   the repository's manifest + ``wheels = [...]`` and ``platforms = [<this one>]``
    __init__.py …           kirin_addon's modules
    kirin_core/             the bpy-free core, bundled inside the add-on (``kirin_addon/_core.py`` finds it)
    models/                 the shipped template, encoders and (when present) the denoiser
    wheels/*.whl            pinned run-time wheels for that platform and Python: scipy, onnxruntime, tokenizers,
                            pillow — never numpy (Blender ships it). Installed by Blender itself.

Wheels come from ``pip download --only-binary=:all: --no-deps --platform … --python-version …`` into the cache
``.cache/wheels/cp<XY>/<platform>/``; a cached wheel is reused without touching the network. The run-time imports of
kirin_core on the Blender path are numpy, scipy (rig fit, kNN), onnxruntime + tokenizers (encoders, denoiser) and
Pillow (reference images); onnxruntime imports none of its declared dependencies (sympy, protobuf, coloredlogs,
flatbuffers, packaging) at run time, so ``--no-deps`` keeps the zips small. trimesh is used only outside Blender.

Zips of Python 3.11 are named ``kirin-<version>-<platform>.zip``; those of 3.13 ``kirin-<version>-cp313-<platform>.zip``
(Blender's manifest has no Python field, so the name says it). Every zip is built and then validated by Blender's own
extension tool (``blender_ext.py`` from the bpy module or a Blender found on PATH: the same code as
``blender --command extension build/validate``).
"""
from __future__ import annotations

import argparse
import fnmatch
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent
CACHE = ROOT / ".cache" / "wheels"

REQUIREMENTS = ROOT / "requirements.txt"      # the one place for exact versions (the wheels below take theirs)
# The run-time wheels bundled in the extension. Never numpy (Blender ships it).
RUNTIME_WHEELS = ("scipy", "onnxruntime", "tokenizers", "pillow")


def requirement_pins(path: Path = REQUIREMENTS) -> dict[str, str]:
    """``{distribution: version}`` of every ``name==version`` line of a requirements file (names lower-case, ``_``
    as ``-``; comments and other lines ignored)."""
    pins = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        m = re.match(r"^\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*==\s*([^\s#;]+)", line)
        if m:
            pins[m.group(1).lower().replace("_", "-")] = m.group(2)
    return pins


def runtime_wheels(path: Path = REQUIREMENTS) -> dict[str, str]:
    """The bundled wheels at the versions ``requirements.txt`` pins (a wheel it does not pin is a BuildError)."""
    pins = requirement_pins(path)
    missing = [d for d in RUNTIME_WHEELS if d not in pins]
    if missing:
        raise BuildError(f"{path.name} pins no version of {', '.join(missing)} (a bundled wheel needs name==version).")
    return {d: pins[d] for d in RUNTIME_WHEELS}


PYTHONS = ("3.11", "3.13")
# Blender platform → pip --platform tags, most specific last (pip accepts any of them).
PLATFORM_TAGS = {
    "linux-x64": ["manylinux2014_x86_64", "manylinux_2_17_x86_64", "manylinux_2_27_x86_64",
                  "manylinux_2_28_x86_64"],
    "windows-x64": ["win_amd64"],
    "macos-arm64": ["macosx_11_0_arm64", "macosx_12_0_arm64", "macosx_13_0_arm64", "macosx_14_0_arm64",
                    "macosx_11_0_universal2", "macosx_13_0_universal2"],
    "macos-x64": ["macosx_10_9_x86_64", "macosx_10_10_x86_64", "macosx_10_11_x86_64", "macosx_10_12_x86_64", "macosx_10_14_x86_64", "macosx_10_13_x86_64", "macosx_10_15_x86_64", "macosx_11_0_x86_64",
                  "macosx_12_0_x86_64", "macosx_13_0_x86_64", "macosx_14_0_x86_64", "macosx_10_9_universal2",
                  "macosx_13_0_universal2"],
}
OPTIONAL_PLATFORMS = {"macos-x64"}      # built only where every pinned wheel exists
MODEL_FILES = ("*.npz", "*.onnx", "*.json", "MODEL_CARD.md")
SKIP = ("__pycache__", "*.pyc", "*.pyo", ".*")


class BuildError(Exception):
    pass


WHEELS = runtime_wheels()


def package_version() -> str:
    """Kirin's version, defined once: ``kirin_core.__version__`` (pyproject.toml reads it too)."""
    m = re.search(r'^__version__\s*=\s*"([^"]+)"', (ROOT / "kirin_core" / "__init__.py").read_text(), re.M)
    if not m:
        raise BuildError("kirin_core/__init__.py has no __version__.")
    return m.group(1)


def manifest_version() -> str:
    """The version blender_manifest.toml states (Blender reads it there), which must be Kirin's own."""
    text = (ROOT / "blender_manifest.toml").read_text()
    m = re.search(r'^version\s*=\s*"([^"]+)"', text, re.M)
    if not m:
        raise BuildError("blender_manifest.toml has no version.")
    if m.group(1) != package_version():
        raise BuildError(f"blender_manifest.toml says version {m.group(1)}, kirin_core.__version__ says "
                         f"{package_version()}; set the manifest's to match.")
    return m.group(1)


def zip_name(version: str, platform: str, python: str) -> str:
    tag = "" if python == "3.11" else f"cp{python.replace('.', '')}-"
    return f"kirin-{version}-{tag}{platform}.zip"


# ---- wheels -------------------------------------------------------------------------------------------------------
def _wheel_ok(name: str, platform: str, py: str) -> bool:
    """Does the wheel file name fit the platform and Python (cpXY or abi3)?"""
    parts = name[:-4].split("-")
    pytag, abi, plat = parts[-3], parts[-2], parts[-1]
    cp = "cp" + py.replace(".", "")
    if not (cp in pytag.split(".") or (abi == "abi3" and pytag.startswith("cp3"))):
        return False
    return any(t in plat.split(".") for t in PLATFORM_TAGS[platform])


def cached_wheel(dist: str, version: str, platform: str, py: str) -> Path | None:
    folder = CACHE / f"cp{py.replace('.', '')}" / platform
    for p in sorted(folder.glob(f"{dist}-{version}-*.whl")):
        if _wheel_ok(p.name, platform, py):
            return p
    return None


def fetch_wheel(dist: str, version: str, platform: str, py: str, offline: bool) -> Path:
    hit = cached_wheel(dist, version, platform, py)
    if hit is not None:
        return hit
    if offline:
        raise BuildError(f"{dist}=={version} for {platform}/cp{py} is not in {CACHE} and --offline was given.")
    folder = CACHE / f"cp{py.replace('.', '')}" / platform
    folder.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "pip", "download", "--quiet", "--disable-pip-version-check", "--only-binary=:all:",
           "--no-deps", "--python-version", py, "--implementation", "cp", "--dest", str(folder)]
    for t in PLATFORM_TAGS[platform]:
        cmd += ["--platform", t]
    cmd.append(f"{dist}=={version}")
    r = subprocess.run(cmd, capture_output=True, text=True)
    hit = cached_wheel(dist, version, platform, py)
    if r.returncode != 0 or hit is None:
        last = (r.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise BuildError(f"No {dist}=={version} wheel for {platform}/cp{py}: {last}")
    return hit


# ---- staging ------------------------------------------------------------------------------------------------------
def _ignore(_dir, names):
    return [n for n in names if any(fnmatch.fnmatch(n, p) for p in SKIP)]


def manifest_text(wheels: list[str], platform: str) -> str:
    """The repository's manifest with this build's ``platforms`` and ``wheels`` (and build excludes)."""
    text = (ROOT / "blender_manifest.toml").read_text()
    text = re.sub(r"^platforms\s*=.*$", f'platforms = ["{platform}"]', text, flags=re.M)
    text = re.sub(r"^wheels\s*=.*$", "", text, flags=re.M)
    lines = ",\n".join(f'  "./wheels/{w}"' for w in wheels)
    head, sep, tail = text.partition("\n[")         # top-level keys must precede any [table]
    text = head.rstrip() + f"\n\nwheels = [\n{lines},\n]\n" + (sep + tail if sep else "\n")
    if "[build]" not in text:
        text += '\n[build]\npaths_exclude_pattern = ["__pycache__/", "*.pyc", ".*"]\n'
    return text


def stage(dest: Path, wheels: list[Path], platform: str) -> None:
    shutil.copytree(ROOT / "kirin_addon", dest, ignore=_ignore)
    shutil.copytree(ROOT / "kirin_core", dest / "kirin_core", ignore=_ignore)
    (dest / "models").mkdir()
    for pat in MODEL_FILES:
        for f in sorted((ROOT / "models").glob(pat)):
            shutil.copy2(f, dest / "models" / f.name)
    (dest / "wheels").mkdir()
    for w in wheels:
        shutil.copy2(w, dest / "wheels" / w.name)
    (dest / "blender_manifest.toml").write_text(manifest_text([w.name for w in wheels], platform))
    lic = ROOT / "LICENSE"
    if lic.exists():
        shutil.copy2(lic, dest / "LICENSE")


# ---- Blender's extension tool -------------------------------------------------------------------------------------
def blender_ext_tool() -> list[str] | None:
    """A command running Blender's ``blender_ext.py`` (from the bpy module), or ``blender --command extension``."""
    try:
        import importlib.util
        spec = importlib.util.find_spec("bpy")
    except (ImportError, ValueError):
        spec = None
    if spec is not None and spec.origin:
        for p in sorted(Path(spec.origin).parent.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py")):
            return [sys.executable, str(p)]
    blender = shutil.which("blender")
    return [blender, "--factory-startup", "--command", "extension"] if blender else None


def run_tool(tool: list[str], args: list[str]) -> str:
    r = subprocess.run(tool + args, capture_output=True, text=True)
    out = (r.stdout + r.stderr).strip()
    if r.returncode != 0 or "error:" in out.lower():
        raise BuildError(f"Blender's extension tool failed ({' '.join(args[:1])}): {out[-800:]}")
    return out


def write_zip(src: Path, out: Path) -> None:
    """Fallback packer (no Blender tool found): the files of ``src`` at the zip's root."""
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for f in sorted(src.rglob("*")):
            if f.is_file():
                ct = zipfile.ZIP_STORED if f.suffix in (".whl", ".onnx") else zipfile.ZIP_DEFLATED
                z.write(f, f.relative_to(src).as_posix(), compress_type=ct)


def build(platform: str, py: str, out_dir: Path, offline: bool = False, validate: bool = True,
          say=print) -> Path:
    version = manifest_version()
    wheels = [fetch_wheel(d, v, platform, py, offline) for d, v in WHEELS.items()]
    out_dir.mkdir(parents=True, exist_ok=True)
    out = out_dir / zip_name(version, platform, py)
    tool = blender_ext_tool() if validate else None
    with tempfile.TemporaryDirectory(prefix="kirin-build-", dir=out_dir) as tmp:
        src = Path(tmp) / "kirin"
        stage(src, wheels, platform)
        part = Path(tmp) / out.name
        if tool is not None:
            run_tool(tool, ["build", "--source-dir", str(src), "--output-filepath", str(part)])
            run_tool(tool, ["validate", str(part)])
        else:
            write_zip(src, part)
        os.replace(part, out)             # atomic: a half-built zip never appears under dist/
    mb = out.stat().st_size / 1e6
    say(f"{out.relative_to(ROOT) if out.is_relative_to(ROOT) else out}: {mb:.1f} MB "
        f"({', '.join(w.name for w in wheels)}){'; validated' if tool else '; NOT validated (no Blender tool)'}")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--platform", action="append", choices=sorted(PLATFORM_TAGS),
                    help="build only this platform (repeatable); default: all")
    ap.add_argument("--python", default="3.11", choices=PYTHONS,
                    help="Python of the targeted Blender: 3.11 = Blender 4.2–5.0, 3.13 = 5.1+ and Debian's 4.3")
    ap.add_argument("--out", default=str(ROOT / "dist"))
    ap.add_argument("--offline", action="store_true", help="use only the wheel cache")
    ap.add_argument("--no-validate", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    platforms = args.platform or list(PLATFORM_TAGS)
    t0, built, failed = time.perf_counter(), [], []
    for plat in platforms:
        try:
            built.append(build(plat, args.python, Path(args.out), args.offline, not args.no_validate))
        except BuildError as exc:
            if plat in OPTIONAL_PLATFORMS and not args.platform:
                print(f"build.py: skipped {plat}: {exc}", file=sys.stderr)
            else:
                failed.append(plat)
                print(f"build.py: {plat}: {exc}", file=sys.stderr)
    if args.json:
        print(json.dumps({"built": [str(p) for p in built], "failed": failed,
                          "seconds": round(time.perf_counter() - t0, 1)}))
    return 1 if failed or not built else 0


if __name__ == "__main__":
    raise SystemExit(main())
