"""`kirin bench batch` (the soak benchmark of issue 20) in a small run: the corrupt jobs — and only they — fail,
nothing is left behind, a second round keeps the first report as report.prev.json, memory is sampled."""
from __future__ import annotations

from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads memory from /proc")


def test_soak_bench_small(shipped_template):
    from kirin_addon.bench_batch import bench_batch
    res = bench_batch(n_jobs=8, corrupt=0.25, workers=2, rounds=2, sample_s=0.25)
    assert res["corrupt"] == 2 and len(res["rounds"]) == 2
    for r in res["rounds"]:
        assert r["exit_code"] == 1 and r["exactly_the_corrupt_failed"], r
        assert r["ok"] == 6 and r["leftovers"] == [] and r["samples"] >= 2 and r["peak_workers_mb"] > 0, r
    assert res["report_prev_kept"]          # (tmp_entries_left is not asserted: other processes share /tmp)
