"""The clean exports (issue 19 §1) in the real Blender 4.3 with the installed extension: GLB with Blender bone names
and a ground bone, FBX with the Unity preset and an in-place ground bone, each re-imported by that Blender."""
from __future__ import annotations

import json

from conftest import ROOT, WORK, missing_wheels


def test_exports_reimport_in_the_real_blender(installed, real_blender):
    out = WORK / "exports"
    out.mkdir(parents=True, exist_ok=True)
    r = real_blender.run("-b", "--factory-startup", "-P", "tests/real/export_check.py", "--",
                         "/project/" + out.relative_to(ROOT).as_posix())
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("KIRIN_RESULT ")]
    assert lines, (r.stdout[-3000:], r.stderr[-3000:])
    res = json.loads(lines[-1].split(" ", 1)[1])
    assert "error" not in res, res["error"]
    assert res["blender"].startswith("4.3") and res["scene_kept"]
    assert missing_wheels() == [], missing_wheels()     # its empty scenes left the preferences alone
    for fmt, side_names in (("glb", True), ("fbx", False)):
        got = res[fmt]
        assert got["bones"] == 36 and got["root_parent"] == "ground", (fmt, got)
        assert got["has_side_names"] is side_names and got["max_weights"] <= 4, (fmt, got)
        takes = got["animations"] if fmt == "glb" else [a.split("|")[-1] for a in got["actions"]]
        assert takes == ["Horse_stand", "Horse_walk"], (fmt, got)
        assert got["frames"] == 60, (fmt, got)            # 2 s at 20 fps → 59 whole 30 fps frames + 1
