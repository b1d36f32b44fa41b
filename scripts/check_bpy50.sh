#!/usr/bin/env bash
# The headless artist-session, directing and export tests under the PyPI bpy 5.0 (the suite's .venv has 4.5 LTS).
# Usage: bash scripts/check_bpy50.sh   (first run installs a separate venv in .venv-bpy50, about 2 minutes)
set -euo pipefail
cd "$(dirname "$0")/.."
V=.venv-bpy50
if [ ! -x "$V/bin/python" ]; then
  python3 -m venv "$V"
  "$V/bin/pip" install -q "bpy==5.0.1" numpy==1.26.4 scipy==1.15.3 trimesh==4.6.13 onnxruntime==1.22.1 \
    tokenizers==0.21.1 pillow==11.2.1 tqdm==4.67.1 pytest==8.4.1
fi
PYTHONPATH="$PWD" OMP_NUM_THREADS=1 "$V/bin/python" -m pytest -q -p no:cacheprovider \
  tests/bpy/test_artist_session.py tests/bpy/test_direct_ui.py tests/bpy/test_clean_exports.py tests/bpy/test_parity.py
