"""Run inside a fresh Python with the PyPI bpy module (BLENDER_USER_RESOURCES points at an empty folder):
install the extension zip with Blender's own operator, enable it, auto-rig a mesh through the operator, try a
generation, get a mesh from Hyper3D Rodin (the local stub of tests/rodin_stub.py; refused first while offline), and
print one JSON line of what happened. Used by tests/ext/test_extension_install.py."""
import importlib
import json
import sys
import time

import bpy

zip_path = sys.argv[1]
denoiser = sys.argv[2] if len(sys.argv) > 2 else ""
out = {}
t = time.perf_counter()
res = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
out["install"] = sorted(res)
out["install_s"] = time.perf_counter() - t
import addon_utils  # noqa: E402
out["enabled"] = "bl_ext.user_default.kirin" in bpy.context.preferences.addons
addon = importlib.import_module("bl_ext.user_default.kirin")
core = importlib.import_module("kirin_core")
out["core_file"] = core.__file__
out["core_bundled"] = str(importlib.import_module("bl_ext.user_default.kirin._core").bundled_dir())
out["addon_file"] = addon.__file__
# the add-on's modules and the core share one KirinError (one core per session)
out["one_error"] = (importlib.import_module("bl_ext.user_default.kirin.blender_io").KirinError
                    is importlib.import_module("kirin_core.errors").KirinError)
body_model = importlib.import_module("kirin_core.body.model")
model = body_model.load_default_model()
out["model_file"] = str(body_model.default_model_path())
site = [p for p in sys.path if p.replace("\\", "/").endswith("extensions/.local/lib/python3.11/site-packages")
        or "/extensions/.local/" in p.replace("\\", "/")]
out["wheel_site"] = site
# a mesh to rig: the template's husky shape, no rig of its own
bpy.ops.wm.read_homefile(use_empty=True)
io = importlib.import_module("bl_ext.user_default.kirin.blender_io")
obj = io.mesh_object_from_arrays("Dog", model.shaped_vertices("husky"), model.faces)
bpy.context.view_layer.objects.active = obj
obj.select_set(True)
t = time.perf_counter()
out["auto_rig"] = sorted(bpy.ops.kirin.auto_rig())
out["auto_rig_s"] = time.perf_counter() - t
arm = bpy.context.view_layer.objects.active
out["bones"] = len(arm.data.bones) if arm and arm.type == "ARMATURE" else 0
out["groups"] = len(obj.vertex_groups)
if hasattr(bpy.types, "KIRIN_OT_generate"):
    try:
        r = bpy.ops.kirin.generate(prompt="a dog trots forward", seconds=2.0, model=denoiser)
        out["generate"] = sorted(r)
        act = arm.animation_data.action if arm.animation_data else None
        out["action"] = act.name if act else None
    except RuntimeError as exc:               # operator reported an error (e.g. the denoiser is not shipped yet)
        out["generate"] = ["ERROR"]
        out["generate_error"] = str(exc).strip()

# Rodin, the optional online mesh source, through the installed operator and its preferences
sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1]))   # tests/: the stub
from rodin_stub import RodinStub, make_glb, tiny_png  # noqa: E402
bpy.ops.wm.read_homefile(use_empty=True)
prefs = bpy.context.preferences.addons["bl_ext.user_default.kirin"].preferences
prefs.rodin_key = "test-key"
bpy.context.preferences.system.use_online_access = False
out["rodin_offline_poll"] = bpy.ops.kirin.rodin_mesh.poll()
bpy.context.preferences.system.use_online_access = True
png = __import__("pathlib").Path("wolf.png").resolve()
png.write_bytes(tiny_png())
with RodinStub(make_glb(model.shaped_vertices("husky"), model.faces)) as stub:
    try:
        out["rodin"] = sorted(bpy.ops.kirin.rodin_mesh(filepath=str(png), api_url=stub.base_url, poll_interval=0.02))
    except RuntimeError as exc:
        out["rodin"], out["rodin_error"] = ["ERROR"], str(exc).strip()
obj = bpy.context.view_layer.objects.active
out["rodin_vertices"] = len(obj.data.vertices) if obj is not None and obj.type == "MESH" else 0
out["rodin_cache"] = importlib.import_module("bl_ext.user_default.kirin.rodin").cache_folder()
print("KIRIN_RESULT " + json.dumps(out))
