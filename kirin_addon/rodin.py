"""Hyper3D Rodin as an optional mesh source: the reference picture goes to the Rodin API, the GLB it generates comes
back into the add-on's cache folder and is imported like any mesh file (:func:`.import_mesh.import_mesh_file`),
ready for Auto-Rig (DESIGN.md §8).

Online only when Blender allows it (``bpy.app.online_access``: *Preferences → System → Network → Allow Online
Access*, or ``--online-mode`` on the command line) and a key is set (the add-on preferences, else
``$RODIN_API_KEY``). Everything else in Kirin works offline. The HTTP client is :mod:`kirin_core.rodin` (bpy-free);
this module gathers the settings from Blender data in the main thread, runs the client (directly, or in a worker
thread for the modal operator: :class:`RodinJob`) and imports the result.
"""
from __future__ import annotations

import os
import tempfile
import threading
from pathlib import Path
from typing import Callable

import bpy

from kirin_core.errors import KirinError


# Why Rodin cannot run: (one sentence for reports and the operator's poll message, a short line for the sidebar).
OFFLINE = ("Online access is off; allow it in Preferences → System → Network to generate meshes with Hyper3D Rodin.",
           "Rodin needs online access")
NO_KEY = ("No Hyper3D Rodin API key is set; add one in the Kirin add-on preferences.",
          "Rodin needs an API key")


def online_access() -> bool:
    """Blender's own switch for add-ons that go online (4.2+); nothing is sent anywhere while it is off."""
    return bool(getattr(bpy.app, "online_access", False))


def api_key() -> str:
    """The Rodin key from the add-on preferences, else ``$RODIN_API_KEY``; empty when neither. Main thread only."""
    from .properties import preferences
    prefs = preferences()
    key = (getattr(prefs, "rodin_key", "") or "").strip() if prefs is not None else ""
    return key or os.environ.get("RODIN_API_KEY", "").strip()


def unavailable() -> tuple[str, str] | None:
    """``(sentence, short line)`` saying why Rodin cannot run now, or None when it can."""
    if not online_access():
        return OFFLINE
    if not api_key():
        return NO_KEY
    return None


def cache_folder() -> str:
    """Where downloaded GLBs are kept: the extension's user folder (``rodin/``), or a temporary folder when the
    package is not installed as an extension (PyPI bpy, a development checkout)."""
    try:
        return bpy.utils.extension_path_user(__package__, path="rodin", create=True)
    except (ValueError, RuntimeError, TypeError):
        folder = os.path.join(tempfile.gettempdir(), "kirin_rodin")
        os.makedirs(folder, exist_ok=True)
        return folder


def settings(image: str, api_url: str = "", poll_interval: float = 5.0, timeout: float = 600.0) -> dict:
    """Check everything that can be checked before going online and return the keyword arguments of
    :func:`download`. Main thread only (reads preferences)."""
    why = unavailable()
    if why is not None:
        raise KirinError(why[0])
    image = (image or "").strip()
    if not image:
        raise KirinError("Choose a reference image of the animal (Asset panel) for Hyper3D Rodin to build a mesh "
                         "from.")
    image = bpy.path.abspath(image)
    if not os.path.isfile(image):
        raise KirinError(f"The image {image} does not exist.")
    return dict(image=image, key=api_key(), out_dir=cache_folder(), base_url=api_url.strip() or None,
                poll_interval=float(poll_interval), timeout=float(timeout))


def download(image: str, key: str, out_dir: str, base_url: str | None = None, poll_interval: float = 5.0,
             timeout: float = 600.0, progress: Callable[[float, str], None] | None = None,
             cancelled: Callable[[], bool] | None = None) -> Path:
    """Run the Rodin job and return the downloaded GLB (:func:`kirin_core.rodin.generate_mesh`). Touches no
    Blender data, so it may run in a worker thread."""
    from kirin_core.rodin import generate_mesh
    path = generate_mesh(image, out_dir, key, base_url=base_url, poll_interval=poll_interval,
                         timeout=timeout, progress=progress, cancelled=cancelled)
    _prune(Path(out_dir), keep=KEEP, current=path)
    return path


KEEP = 10       # downloaded GLBs kept in the cache (an imported mesh no longer needs its file: images are packed)


def _prune(folder: Path, keep: int, current: Path) -> None:
    """Delete all but the ``keep`` newest ``rodin_*.glb`` of the cache (never ``current``)."""
    try:
        old = sorted(folder.glob("rodin_*.glb"), key=lambda p: p.stat().st_mtime, reverse=True)[keep:]
        for p in old:
            if p != current:
                p.unlink(missing_ok=True)
    except OSError:
        pass            # a cache that cannot be tidied is not an error


def import_result(path: str | Path, image: str):
    """Import the downloaded GLB as one mesh object named after the picture (the same import as *Import Mesh*)."""
    from .import_mesh import import_mesh_file
    obj = import_mesh_file(path, strip_rig=True, name=f"Rodin_{Path(image).stem}"[:60])
    obj["kirin_rodin_source"] = str(image)
    return obj


def mesh_from_image(image: str, api_url: str = "", poll_interval: float = 5.0, timeout: float = 600.0,
                    progress: Callable[[float, str], None] | None = None):
    """The synchronous path (background mode, scripts): settings → Rodin → import. Returns the new mesh object."""
    s = settings(image, api_url, poll_interval, timeout)
    path = download(**s, progress=progress)
    return import_result(path, s["image"])


class RodinJob:
    """The interactive path's worker: :func:`download` in a daemon thread, its progress readable from the main
    thread's timer, :meth:`cancel` noticed within a tenth of a second between requests (a request in flight ends
    at its own timeout; its result is dropped)."""

    def __init__(self, settings: dict):
        self.settings = settings
        self.fraction, self.message = 0.0, "starting"
        self.path: Path | None = None
        self.error: BaseException | None = None
        self._cancel = threading.Event()
        self._thread = threading.Thread(target=self._work, name="kirin-rodin", daemon=True)

    def start(self) -> "RodinJob":
        self._thread.start()
        return self

    def cancel(self) -> None:
        self._cancel.set()

    @property
    def cancelled(self) -> bool:
        return self._cancel.is_set()

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def join(self, timeout: float | None = None) -> None:
        self._thread.join(timeout)

    def _progress(self, fraction: float, message: str) -> None:
        self.fraction, self.message = fraction, message

    def _work(self) -> None:
        try:
            self.path = download(**self.settings, progress=self._progress, cancelled=self._cancel.is_set)
        except Exception as exc:  # reported in the main thread
            self.error = exc
