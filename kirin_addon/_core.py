"""How ``import kirin_core`` finds the core, bundled or in development, so the add-on imports it like any package.

In the installed extension ``build.py`` bundles ``kirin_core`` inside the add-on (``<extension>/kirin_core``).
:func:`install` — run by the add-on package's ``__init__`` before any of its modules is imported — loads that copy
under its own top-level name ``kirin_core`` (once; it does not touch ``sys.path``), so every add-on module imports
the core statically (``from kirin_core.errors import KirinError``) and readers and tools can follow the path. In a
development checkout (and with the PyPI ``bpy`` module) there is no bundled copy and ``kirin_core`` is the sibling
package, found the ordinary way. A ``kirin_core`` already imported is kept (one copy per session, so one
``KirinError``); like the extension's wheels, a new version of the bundled core takes effect after a restart.
"""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

NAME = "kirin_core"


def bundled_dir() -> Path | None:
    """The ``kirin_core`` folder inside the installed extension, or None in a development checkout."""
    here = Path(__file__).resolve().parent / NAME
    return here if (here / "__init__.py").is_file() else None


def install() -> None:
    """Make the bundled ``kirin_core`` (if any) importable as ``kirin_core``; nothing to do in development."""
    here = bundled_dir()
    if here is None or NAME in sys.modules:
        return
    spec = importlib.util.spec_from_file_location(NAME, here / "__init__.py", submodule_search_locations=[str(here)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[NAME] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[NAME]
        raise
