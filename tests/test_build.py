"""build.py's pieces that need no network: zip names, wheel tag matching, the packaged manifest."""
from __future__ import annotations

import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import build  # noqa: E402


def test_zip_names():
    assert build.zip_name("0.1.0", "linux-x64", "3.11") == "kirin-0.1.0-linux-x64.zip"
    assert build.zip_name("0.1.0", "macos-arm64", "3.13") == "kirin-0.1.0-cp313-macos-arm64.zip"


def test_wheel_tags():
    ok = build._wheel_ok
    assert ok("scipy-1.15.3-cp311-cp311-manylinux_2_17_x86_64.manylinux2014_x86_64.whl", "linux-x64", "3.11")
    assert not ok("scipy-1.15.3-cp313-cp313-manylinux_2_17_x86_64.manylinux2014_x86_64.whl", "linux-x64", "3.11")
    assert ok("tokenizers-0.21.1-cp39-abi3-macosx_11_0_arm64.whl", "macos-arm64", "3.13")
    assert ok("onnxruntime-1.22.1-cp311-cp311-macosx_13_0_universal2.whl", "macos-x64", "3.11")
    assert not ok("pillow-11.2.1-cp311-cp311-win_amd64.whl", "linux-x64", "3.11")


def test_packaged_manifest_is_valid_toml_with_wheels_and_one_platform():
    text = build.manifest_text(["scipy-1.15.3-cp311-cp311-win_amd64.whl", "pillow-11.2.1-cp311-cp311-win_amd64.whl"],
                               "windows-x64")
    m = tomllib.loads(text)
    assert m["id"] == "kirin" and m["blender_version_min"] == "4.2.0"
    assert m["platforms"] == ["windows-x64"]
    assert m["wheels"] == ["./wheels/scipy-1.15.3-cp311-cp311-win_amd64.whl",
                           "./wheels/pillow-11.2.1-cp311-cp311-win_amd64.whl"]
    assert "numpy" not in build.WHEELS
    assert "files" in m["permissions"] and len(m["tagline"]) <= 64
    # network only for the optional Hyper3D Rodin mesh source; permission reasons are terse (≤ 64, no end stop)
    assert set(m["permissions"]) == {"files", "network"} and "Rodin" in m["permissions"]["network"]
    assert all(len(v) <= 64 and v[-1].isalnum() for v in m["permissions"].values())


def test_pins_are_in_one_place():
    """requirements.txt holds every exact version: the bundled wheels take theirs from it, pyproject.toml's ranges
    admit them, and no other build file repeats a version of a pinned package."""
    from packaging.requirements import Requirement
    pins = build.requirement_pins()
    assert build.WHEELS == {d: pins[d] for d in build.RUNTIME_WHEELS} and "numpy" not in build.WHEELS
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = [*project["dependencies"], *(r for extra in project["optional-dependencies"].values() for r in extra)]
    for text in reqs:
        r = Requirement(text)
        name = r.name.lower().replace("_", "-")
        assert name in pins, f"{name} has a range in pyproject.toml but no pin in requirements.txt"
        assert r.specifier.contains(pins[name], prereleases=True), f"{text} does not admit the pin {pins[name]}"
        assert "==" not in str(r.specifier), f"{text}: the exact version belongs in requirements.txt only"
    import re
    build_py = (ROOT / "build.py").read_text()
    for name, version in pins.items():
        assert not re.search(rf'"{re.escape(version)}"', build_py), f"build.py repeats {name}'s version"
    for path in (ROOT / "scripts" / "check_bpy50.sh", ROOT / "blender_manifest.toml"):
        text = path.read_text()
        repeated = [n for n, v in pins.items() if n != "bpy" and f"{n}=={v}" in text]
        assert not repeated, f"{path.name} repeats the pins of {repeated}"


def test_requirement_pins_parse_names_and_comments(tmp_path):
    f = tmp_path / "r.txt"
    f.write_text("# c\nNumPy==1.2.3\nfoo_bar==0.1  # note\nbaz>=2\n\nqux == 4.5\n")
    assert build.requirement_pins(f) == {"numpy": "1.2.3", "foo-bar": "0.1", "qux": "4.5"}
    f.write_text("scipy==1\n")
    try:
        build.runtime_wheels(f)
    except build.BuildError as exc:
        assert "onnxruntime" in str(exc)
    else:
        raise AssertionError("a bundled wheel without a pin was accepted")


def test_one_version():
    """The version is defined once (kirin_core.__version__); pyproject reads it, Blender's manifest must agree."""
    import kirin_core
    assert build.package_version() == kirin_core.__version__ == build.manifest_version()
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in pyproject["project"] and pyproject["project"]["dynamic"] == ["version"]
    assert pyproject["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "kirin_core.__version__"}
