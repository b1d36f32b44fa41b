"""Kirin for Blender: rigged, animated quadrupeds (Blender 4.2+ extension; manifest in blender_manifest.toml).

Thin by design (DESIGN.md §1): operators and panels turn Blender data into arrays, call ``kirin_core`` and write the
results back through :mod:`.blender_io`. Its modules import the core like any package (``from kirin_core… import``);
in the installed extension :mod:`._core` makes the bundled copy that name first. Heavy imports (numpy, most of
kirin_core) happen inside operators, so enabling the add-on stays fast. The package is also a plain Python package
usable with the PyPI ``bpy`` module (``import kirin_addon.blender_io``) — importing it registers nothing.
"""
from __future__ import annotations

from . import _core

_core.install()

_registered: list = []


def _classes() -> list:
    # One list, registered in order and unregistered in reverse (property groups before what points at them).
    from . import operators, panels, properties
    return [*properties.CLASSES, *operators.CLASSES, *panels.CLASSES]


def register() -> None:
    import bpy

    from . import properties
    for cls in _classes():
        bpy.utils.register_class(cls)
        _registered.append(cls)
    properties.attach()


def unregister() -> None:
    import bpy

    from . import properties
    properties.detach()
    while _registered:
        bpy.utils.unregister_class(_registered.pop())
