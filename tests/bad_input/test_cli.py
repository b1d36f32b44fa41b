"""The bad-input corpus (issue 20), CLI part: one table of cases, each run through ``kirin_core.cli.main`` in this
process; each must exit 2 with one sentence (no traceback) and leave the output folder exactly as it was."""
import hashlib
from pathlib import Path

import pytest

from kirin_core.cli import main

PROMPT = ["generate", "--prompt", "a dog walks"]

# (case id, argv after `kirin`, a phrase the one sentence must contain). "{out}" is a path in the case's folder.
CASES = [
    ("generate-seed-negative", PROMPT + ["--seed", "-1", "--out", "{out}/a.npz"], "seed must be a whole number"),
    ("generate-guidance-huge", PROMPT + ["--guidance", "1e9", "--out", "{out}/a.npz"], "at most 20"),
    ("generate-guidance-nan", PROMPT + ["--guidance", "nan", "--out", "{out}/a.npz"], "finite number"),
    ("generate-guidance-zero", PROMPT + ["--guidance", "0", "--out", "{out}/a.npz"], "above 0"),
    ("generate-flight-guidance-negative", PROMPT + ["--flight-guidance", "-1", "--out", "{out}/a.npz"], "from 0 to"),
    ("generate-variations-1000", PROMPT + ["--variations", "1000", "--out", "{out}/a.npz"], "from 1 to 16"),
    ("generate-variations-0", PROMPT + ["--variations", "0", "--out", "{out}/a.npz"], "from 1 to 16"),
    ("generate-steps-0", PROMPT + ["--steps", "0", "--out", "{out}/a.npz"], "sampling steps must be from 1"),
    ("generate-steps-huge", PROMPT + ["--steps", "100000", "--out", "{out}/a.npz"], "sampling steps must be from 1"),
    ("generate-empty-prompt", ["generate", "--prompt", "  ", "--out", "{out}/a.npz"], "prompt is empty"),
    ("generate-missing-image", ["generate", "--image", "{out}/nope.png", "--out", "{out}/a.npz"], "does not exist"),
    ("generate-output-folder", PROMPT + ["--out", "{out}"], "must end in"),
    ("generate-existing-output", PROMPT + ["--out", "{out}/existing.npz"], "already exists"),
]


def _snapshot(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha1(p.read_bytes()).hexdigest() if p.is_file() else "dir"
            for p in sorted(folder.rglob("*"))}


@pytest.mark.parametrize("case_id,argv,phrase", CASES, ids=[c[0] for c in CASES])
def test_bad_input_gets_one_sentence_and_changes_nothing(case_id, argv, phrase, tmp_path, capsys):
    (tmp_path / "existing.npz").write_bytes(b"not touched")
    before = _snapshot(tmp_path)
    code = main([a.replace("{out}", str(tmp_path)) for a in argv])
    err = capsys.readouterr().err
    assert code == 2, (case_id, err)
    assert phrase in err and "Traceback" not in err, (case_id, err)
    assert err.strip().count("\n") == 0, (case_id, err)                           # one sentence, one line
    assert _snapshot(tmp_path) == before, case_id
