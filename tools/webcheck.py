"""Checks of exported GLBs outside Blender: the Khronos glTF-Validator (node) and three.js in headless Chromium.

    python tools/webcheck.py validate out/kirin_demo.glb
    python tools/webcheck.py three out/kirin_demo.glb --screenshot docs/threejs.png

Needs ``npm ci`` in tools/node (gltf-validator and three from package-lock.json) and Debian's ``chromium``.
:func:`missing` says in one sentence what is missing, so tests skip with that reason.
"""
from __future__ import annotations

import argparse
import contextlib
import functools
import http.server
import json
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

NODE_DIR = Path(__file__).resolve().parent / "node"
MODULES = NODE_DIR / "node_modules"


def chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        p = shutil.which(name)
        if p:
            return p
    return None


def missing(need_browser: bool = False) -> str | None:
    """None when everything the check needs is there, else one sentence saying what is not."""
    if shutil.which("node") is None:
        return "node is not installed (apt-get install nodejs npm)"
    for pkg in ("gltf-validator", "three"):
        if not (MODULES / pkg / "package.json").exists():
            return f"tools/node/node_modules/{pkg} is missing (run: npm ci --prefix tools/node)"
    if need_browser and chromium() is None:
        return "chromium is not installed (apt-get install -y chromium)"
    return None


def validate_glb(path: str | Path) -> dict:
    """The validator's summary: errors, warnings, messages (severity ≤ 1), info."""
    r = subprocess.run(["node", str(NODE_DIR / "validate.mjs"), str(Path(path).resolve())], capture_output=True,
                       text=True, timeout=120)
    try:
        return json.loads(r.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        raise RuntimeError(f"gltf-validator failed: {r.stderr.strip()[-500:]}")


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@contextlib.contextmanager
def _serve(folder: Path):
    handler = functools.partial(_Quiet, directory=str(folder))
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    t = threading.Thread(target=srv.serve_forever, daemon=True)
    t.start()
    try:
        yield f"http://127.0.0.1:{srv.server_address[1]}"
    finally:
        srv.shutdown()
        srv.server_close()


def _chrome(url: str, extra: list[str], timeout: float) -> subprocess.CompletedProcess:
    exe = chromium()
    with tempfile.TemporaryDirectory(prefix="kirin-chrome-") as profile:
        cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu-sandbox", "--use-angle=swiftshader",
               "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--no-first-run", "--disable-extensions",
               "--hide-scrollbars", f"--user-data-dir={profile}", "--window-size=800,500",
               "--virtual-time-budget=20000", *extra, url]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def threejs_check(path: str | Path, screenshot: str | Path | None = None, timeout: float = 120) -> dict:
    """Load the GLB with three.js's GLTFLoader in headless Chromium, play its first clip, report; screenshot."""
    import html
    import re
    with tempfile.TemporaryDirectory(prefix="kirin-three-") as tmp:
        root = Path(tmp)
        shutil.copy2(NODE_DIR / "three_view.html", root / "index.html")
        (root / "three").symlink_to(MODULES / "three")
        shutil.copy2(path, root / "model.glb")
        with _serve(root) as base:
            r = _chrome(f"{base}/index.html", ["--dump-dom"], timeout)
            m = re.search(r'<pre id="result">(.*?)</pre>', r.stdout, re.S)
            if not m:
                raise RuntimeError(f"chromium gave no result: {(r.stderr or r.stdout).strip()[-600:]}")
            res = json.loads(html.unescape(m.group(1))) if m.group(1).strip() != "pending" else \
                {"ok": False, "error": "the page did not finish (timeout)"}
            if screenshot is not None:
                shot = Path(screenshot).resolve()
                shot.parent.mkdir(parents=True, exist_ok=True)
                _chrome(f"{base}/index.html", [f"--screenshot={shot}"], timeout)
                res["screenshot"] = str(shot) if shot.exists() else None
        return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("what", choices=["validate", "three"])
    ap.add_argument("glb")
    ap.add_argument("--screenshot", default=None)
    a = ap.parse_args(argv)
    why = missing(a.what == "three")
    if why:
        print(f"webcheck: {why}", file=sys.stderr)
        return 2
    res = validate_glb(a.glb) if a.what == "validate" else threejs_check(a.glb, a.screenshot)
    print(json.dumps(res, indent=1))
    return 0 if (res.get("errors", 0) == 0 if a.what == "validate" else res.get("ok")) else 1


if __name__ == "__main__":
    raise SystemExit(main())
