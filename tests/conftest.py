"""Shared pytest set-up: the repository root on sys.path and a procedural ``toy_model`` fixture."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "tests"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

from toy_model import make_toy_model  # noqa: E402


@pytest.fixture(scope="session")
def _toy_model_cached():
    return make_toy_model()


@pytest.fixture
def toy_model(_toy_model_cached):
    """A small procedural 35-joint BodyModel (4 shape directions); a fresh copy per test."""
    import copy
    return copy.deepcopy(_toy_model_cached)


_EXIT = {}


def pytest_sessionfinish(session, exitstatus):
    _EXIT["status"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """Leave at once when the PyPI ``bpy`` module was imported: its C++ static destructors can deadlock at process
    exit (bpy 4.5: ``GlobalState::~GlobalState`` waits on a condition variable its own ``delayed_close_thread`` still
    waits on; ``pytest tests/bpy`` printed "140 passed" and then hung until killed). Everything pytest writes is
    written by now; the exit status is the session's."""
    if "bpy" in sys.modules and "status" in _EXIT:
        import os
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT["status"])
