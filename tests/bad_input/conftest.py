"""Shared set-up of the bad-input corpus: the tiny input files (made once) and the snapshot helper."""
from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from .inputs import make_inputs


def snapshot(folder: Path) -> dict[str, str]:
    """Every path under ``folder`` with its content hash (folders as "dir"): equal before and after = no change."""
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        out[rel] = hashlib.sha1(p.read_bytes()).hexdigest() if p.is_file() else "dir"
    return out


@pytest.fixture(scope="session")
def inputs(tmp_path_factory):
    d = make_inputs(tmp_path_factory.mktemp("bad_inputs"))
    before = snapshot(d)
    yield d
    assert snapshot(d) == before, "a bad-input case changed the shared input files"
    assert not (d / "PWNED").exists(), "a crafted checkpoint ran code"
