"""A user's checkpoint or evaluator file is read as data only (issue 20): a crafted torch file that would run code
when unpickled is refused with one sentence, and its code never runs."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from kirin_core.errors import KirinError  # noqa: E402
from kirin_core.fileio import load_torch_data  # noqa: E402


class _Payload:
    """Unpickling this calls ``exec`` — what a malicious checkpoint does."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (exec, (f"open({str(self.marker)!r}, 'w').write('ran')",))


def _crafted(tmp_path: Path, name: str) -> tuple[Path, Path]:
    marker = tmp_path / f"{name}.ran"
    path = tmp_path / f"{name}.pt"
    torch.save({"format": "kirin-denoiser-checkpoint", "model": _Payload(marker)}, path)
    return path, marker


def test_a_crafted_checkpoint_is_refused_and_runs_nothing(tmp_path):
    from kirin_core.diffusion.train import load_checkpoint
    path, marker = _crafted(tmp_path, "ckpt")
    with pytest.raises(KirinError, match="names code to run"):
        load_checkpoint(path)
    assert not marker.exists()


def test_a_crafted_evaluator_is_refused_and_runs_nothing(tmp_path):
    from kirin_core.eval.evaluator import Evaluator
    path, marker = _crafted(tmp_path, "evaluator")
    with pytest.raises(KirinError):
        Evaluator.load(path)
    assert not marker.exists()


def test_the_export_command_says_one_sentence_and_runs_nothing(tmp_path):
    path, marker = _crafted(tmp_path, "cli")
    out = subprocess.run([sys.executable, "-m", "kirin_core.cli", "export", "denoiser", str(path), "--out",
                          str(tmp_path / "m.onnx")], capture_output=True, text=True, timeout=300)
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr and "names code to run" in out.stderr
    assert not marker.exists() and not (tmp_path / "m.onnx").exists()


def test_plain_arrays_and_dicts_still_load(tmp_path):
    path = tmp_path / "ok.pt"
    torch.save({"w": torch.ones(3), "mean": np.arange(4.0), "cfg": {"steps": 3}, "n": np.float32(2.0)}, path)
    d = load_torch_data(path, "checkpoint")
    assert d["cfg"] == {"steps": 3} and np.allclose(d["mean"], np.arange(4.0)) and float(d["w"].sum()) == 3.0
