"""Where the add-on finds ``kirin_core``.

In the installed extension ``build.py`` bundles ``kirin_core`` inside the add-on package (``<extension>/kirin_core``),
so it is reached relatively; in a development checkout (and with the PyPI ``bpy`` module) it is the sibling top-level
package. Every add-on module imports the core through :func:`core` so the two layouts behave the same.
"""
from __future__ import annotations

import importlib
from types import ModuleType

_BASE: str | None = None


def _base() -> str:
    global _BASE
    if _BASE is None:
        try:
            importlib.import_module(f"{__package__}.kirin_core")
            _BASE = f"{__package__}.kirin_core"
        except ImportError:
            importlib.import_module("kirin_core")
            _BASE = "kirin_core"
    return _BASE


def core(name: str = "") -> ModuleType:
    """``core("body.bone_frames")`` → the module ``kirin_core.body.bone_frames`` (bundled or sibling)."""
    return importlib.import_module(_base() + (f".{name}" if name else ""))
