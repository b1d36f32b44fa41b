"""blender -b -P tests/real/ext_check.py -- CLIP OUT.glb: the installed extension is enabled; Auto-Rig and Load
Motion through its operators; GLB export; prints one JSON line."""
import json
import sys
import time

import bpy

argv = sys.argv[sys.argv.index("--") + 1:]
clip, out_glb = argv[0], argv[1]
denoiser = argv[2] if len(argv) > 2 else ""
res = {"blender": bpy.app.version_string, "python": sys.version.split()[0]}
res["enabled"] = "bl_ext.user_default.kirin" in bpy.context.preferences.addons
try:
    import numpy
    import scipy
    res["numpy"], res["scipy"] = numpy.__version__, scipy.__version__
    import importlib
    core = importlib.import_module("bl_ext.user_default.kirin._core")
    res["core_file"] = importlib.import_module("kirin_core").__file__
    res["core_bundled"] = str(core.bundled_dir())
    model = importlib.import_module("kirin_core.body.model").load_default_model()
    io = importlib.import_module("bl_ext.user_default.kirin.blender_io")
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)
    obj = io.mesh_object_from_arrays("Dog", model.shaped_vertices("husky"), model.faces)
    bpy.context.view_layer.objects.active = obj
    t = time.perf_counter()
    res["auto_rig"] = sorted(bpy.ops.kirin.auto_rig())
    res["auto_rig_s"] = round(time.perf_counter() - t, 2)
    res["load_motion"] = sorted(bpy.ops.kirin.load_motion(filepath=clip))
    p = bpy.context.scene.kirin
    p.export_format, p.export_engine, p.export_path = "GLB", "threejs", out_glb
    res["export"] = sorted(bpy.ops.kirin.export())
    try:
        bpy.ops.kirin.generate(prompt="a dog trots forward", seconds=2.0, model=denoiser)
        res["generate"] = "FINISHED"
    except RuntimeError as exc:
        res["generate"] = str(exc).strip()
except Exception as exc:  # noqa: BLE001
    import traceback
    res["error"] = traceback.format_exc()
print("KIRIN_RESULT " + json.dumps(res))
sys.stdout.flush()
