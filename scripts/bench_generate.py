"""Speed of `kirin generate`'s run-time path (same as `kirin bench generate`): python scripts/bench_generate.py [--json]"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from kirin_core.cli import main  # noqa: E402

if __name__ == "__main__":
    raise SystemExit(main(["bench", "generate", *sys.argv[1:]]))
