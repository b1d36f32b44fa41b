"""Tests in the real Blender application (Debian's Blender 4.3, Python 3.13, numpy 2) through
``../shared/tools/real-blender``. Skipped cleanly when the tool or its root folder (``real-blender setup``) is
missing. Outputs go under build/real/ (git-ignored) and the screenshots under docs/."""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TOOL = Path(os.environ.get("REAL_BLENDER_TOOL", ROOT.parent / "shared" / "tools" / "real-blender"))
RB_ROOT = Path(os.environ.get("REAL_BLENDER_ROOT", ROOT / ".real-blender"))
WORK = ROOT / "build" / "real"
# Where Blender 4.3 installs the enabled extensions' wheels (one folder shared by every extension and process).
EXT_SITE = RB_ROOT / "root" / ".config" / "blender" / "4.3" / "extensions" / ".local" / "lib" / "python3.13" / \
    "site-packages"


def missing_wheels() -> list[str]:
    """The extension's run-time packages that are missing from Blender's extension site-packages (empty: all there)."""
    return [m for m in ("onnxruntime", "scipy", "tokenizers", "PIL") if not (EXT_SITE / m / "__init__.py").is_file()]


def pytest_collection_modifyitems(config, items):
    for item in items:
        if "tests/real/" in str(item.fspath).replace("\\", "/"):
            item.add_marker(pytest.mark.slow)


class RealBlender:
    def run(self, *args: str, ui: bool = False, timeout: float = 600) -> subprocess.CompletedProcess:
        cmd = [str(TOOL), "run", *(["--ui"] if ui else []), "--", *args]
        return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)

    def sh(self, command: str, timeout: float = 600) -> subprocess.CompletedProcess:
        return subprocess.run([str(TOOL), "sh", "--", command], cwd=ROOT, capture_output=True, text=True,
                              timeout=timeout)


@pytest.fixture(scope="session")
def real_blender():
    if not TOOL.exists():
        pytest.skip(f"the real-blender tool is missing ({TOOL})")
    if not (RB_ROOT / "usr" / "bin" / "blender").exists():
        pytest.skip(f"the real Blender root folder is missing ({RB_ROOT}); run: {TOOL} setup")
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        pytest.skip("real-blender needs root and unshare")
    WORK.mkdir(parents=True, exist_ok=True)
    rb = RealBlender()
    # Debian's blender package depends on python3-numpy; a minimal root folder may lack it (Blender ships numpy
    # everywhere else, so the extension never bundles it).
    rb.sh('python3 -c "import numpy" 2>/dev/null || (apt-get update -qq && DEBIAN_FRONTEND=noninteractive '
          'apt-get install -y -qq python3-numpy >/dev/null)', timeout=600)
    return rb


@pytest.fixture(scope="session")
def installed(real_blender):
    """Build the cp313 linux zip, install + enable it with Blender's own extension commands (fresh each session)."""
    import sys
    sys.path.insert(0, str(ROOT))
    import build
    try:
        zip_path = build.build("linux-x64", "3.13", WORK / "dist", say=lambda *a: None)
    except build.BuildError as exc:
        pytest.skip(f"cannot build the cp313 extension here: {exc}")
    rel = zip_path.relative_to(ROOT).as_posix()
    real_blender.run("--command", "extension", "remove", "user_default.kirin", timeout=300)
    r = real_blender.run("--command", "extension", "install-file", "--repo", "user_default", "--enable",
                         f"/project/{rel}", timeout=600)
    return {"zip": zip_path, "install": r}
