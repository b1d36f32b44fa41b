"""Headless Blender tests with the PyPI ``bpy`` module: the whole folder is skipped cleanly when bpy is missing.

Every test starts and ends in Blender's factory settings with an empty scene.
"""
from __future__ import annotations

import pytest

bpy = pytest.importorskip("bpy", reason="the PyPI bpy module is not installed; headless Blender tests skipped")

from kirin_core.body.model import default_model_path  # noqa: E402


def pytest_collection_modifyitems(config, items):
    for item in items:
        if "tests/bpy/" in str(item.fspath).replace("\\", "/"):
            item.add_marker(pytest.mark.bpy)


@pytest.fixture(autouse=True)
def factory_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield bpy.context.scene
    bpy.ops.wm.read_factory_settings(use_empty=True)


@pytest.fixture(scope="session")
def shipped_template():
    """The shipped template, or a skip while models/kirin_quadruped.npz has not been built."""
    path = default_model_path()
    if not path.exists():
        pytest.skip(f"{path} is not built yet")
    from kirin_core.body.model import load_default_model
    return load_default_model()
