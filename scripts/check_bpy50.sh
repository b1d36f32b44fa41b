#!/usr/bin/env bash
# The headless artist-session, directing, export and Rigify tests under the PyPI bpy 5.0 (the suite's .venv has 4.5 LTS).
# Usage: bash scripts/check_bpy50.sh   (first run installs a separate venv in .venv-bpy50, about 2 minutes)
set -euo pipefail
cd "$(dirname "$0")/.."
V=.venv-bpy50
if [ ! -x "$V/bin/python" ]; then
  python3 -m venv "$V"
  # (the other packages at requirements.txt's pins; bpy 5.0 instead of its 4.5)
  "$V/bin/pip" install -q "bpy==5.0.1" -c <(grep -v '^bpy==' requirements.txt) numpy scipy trimesh onnxruntime \
    tokenizers pillow tqdm pytest
fi
PYTHONPATH="$PWD" OMP_NUM_THREADS=1 "$V/bin/python" -m pytest -q -p no:cacheprovider \
  tests/bpy/test_artist_session.py tests/bpy/test_direct_ui.py tests/bpy/test_clean_exports.py tests/bpy/test_parity.py \
  tests/bpy/test_rigify_rig.py
