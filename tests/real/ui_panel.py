"""Run with the window: ``real-blender run --ui -- -P tests/real/ui_panel.py -- CLIP [SHOTS_DIR]``.

Opens the Kirin tab of the sidebar on an unrigged dog mesh, screenshots the panel (kirin_panel.png), runs
Auto-Rig the interactive way (INVOKE: worker thread, progress, modal) in the 3D viewport, loads a motion take and
tries Generate through the UI path, screenshots the posed animal with the panels (kirin_posed.png), then runs
Generate Mesh with Rodin the interactive way against the local Rodin stub (tests/rodin_stub.py, in this process):
refused while offline, cancelled with Esc, then finished and imported; prints one JSON line and quits."""
import importlib
import json
import subprocess
import sys
import time

import os

import bpy

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
CLIP = argv[0] if argv else ""
DOCS = argv[1] if len(argv) > 1 else "/project/build/real/shots"
DENOISER = argv[2] if len(argv) > 2 else ""
state = {"step": 0, "t0": time.time(), "log": []}


def view3d():
    win = bpy.context.window_manager.windows[0]
    areas = [a for a in win.screen.areas if a.type == "VIEW_3D"]
    area = max(areas, key=lambda a: a.width * a.height)
    region = next(r for r in area.regions if r.type == "WINDOW")
    ui = next(r for r in area.regions if r.type == "UI")
    return win, area, region, ui


def shot(name, crop_ui=False):
    os.makedirs(DOCS, exist_ok=True)
    path = f"{DOCS}/{name}"
    cmd = ["import", "-window", "root"]
    if crop_ui:
        win, area, region, ui = view3d()
        h = win.height
        cmd += ["-crop", f"{ui.width}x{ui.height}+{ui.x}+{h - ui.y - ui.height}", "+repage"]
    subprocess.run(cmd + [path], check=True)
    state["log"].append(f"shot {path}")


def setup():
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)
    io = importlib.import_module("bl_ext.user_default.kirin.blender_io")
    model = importlib.import_module("kirin_core.body.model").load_default_model()
    v = model.shaped_vertices("husky")
    v = v - [0, 0, v[:, 2].min()]
    obj = io.mesh_object_from_arrays("Husky", v, model.faces)
    mat = bpy.data.materials.new("Coat")
    mat.diffuse_color = (0.55, 0.42, 0.30, 1.0)
    obj.data.materials.append(mat)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    scene = bpy.context.scene
    scene.kirin.prompt = "a husky trots forward, then sits"
    scene.render.fps = 30
    win, area, region, ui = view3d()
    space = area.spaces.active
    space.show_region_ui = True
    space.shading.type = "SOLID"
    space.shading.color_type = "MATERIAL"
    space.overlay.show_floor = True
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.view3d.view_axis(type="FRONT")
        bpy.ops.view3d.view_orbit(angle=0.7, type="ORBITLEFT")
        bpy.ops.view3d.view_orbit(angle=0.3, type="ORBITUP")
        bpy.ops.view3d.view_selected()


def tick():
    s = state
    try:
        if s["step"] == 0:
            # the panel as a fresh Blender shows it: online access off (restored to the user's choice on quit)
            s["_online_was"] = bpy.context.preferences.system.use_online_access
            bpy.context.preferences.system.use_online_access = False
            setup()
            s["step"] = 1
            return 1.0
        if s["step"] == 1:
            # Region.active_panel_category is read-only in Blender 4.3: click down the sidebar's tab strip (its
            # right edge) with xdotool, as a user would, until the Kirin tab is up.
            win, area, region, ui = view3d()
            if ui.active_panel_category != "Kirin" and s.setdefault("tab_tries", 0) < 60:
                s["tab_tries"] += 1
                x = ui.x + ui.width - 10
                y = win.height - (ui.y + ui.height) + 20 + 12 * s["tab_tries"]
                subprocess.run(["xdotool", "mousemove", str(x), str(y), "click", "1"], check=False)
                return 0.25
            s["ui_category"] = ui.active_panel_category
            shot("kirin_panel.png", crop_ui=True)
            # first an Auto-Rig that the user cancels with Esc: the scene must stay as it was
            s["objects_before_cancel"] = sorted(o.name for o in bpy.data.objects)
            with bpy.context.temp_override(window=win, area=area, region=region):
                bpy.ops.kirin.auto_rig("INVOKE_DEFAULT")
            s["modal_before_esc"] = [op.bl_idname for op in getattr(win, "modal_operators", [])]
            x, y = region.x + region.width // 2, win.height - (region.y + region.height // 2)
            subprocess.run(["xdotool", "mousemove", str(x), str(y), "sleep", "0.3", "key", "Escape"], check=False)
            s["step"] = 11
            return 2.0
        if s["step"] == 11:
            win, area, region, _ = view3d()
            s["objects_after_cancel"] = sorted(o.name for o in bpy.data.objects)
            s["modal_after_esc"] = [op.bl_idname for op in getattr(win, "modal_operators", [])]
            s["groups_after_cancel"] = len(bpy.data.objects["Husky"].vertex_groups)
            with bpy.context.temp_override(window=win, area=area, region=region):
                s["auto_rig_invoke"] = sorted(bpy.ops.kirin.auto_rig("INVOKE_DEFAULT"))
            s["rig_t0"] = time.time()
            s["step"] = 2
            return 0.5
        if s["step"] == 2:
            arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
            if not arms and time.time() - s["rig_t0"] < 240:
                return 0.5
            s["auto_rig_s"] = round(time.time() - s["rig_t0"], 1)
            s["bones"] = len(arms[0].data.bones) if arms else 0
            s["step"] = 3
            return 1.5
        if s["step"] == 3:
            win, area, region, _ = view3d()
            if CLIP:
                with bpy.context.temp_override(window=win, area=area, region=region):
                    s["load_motion"] = sorted(bpy.ops.kirin.load_motion(filepath=CLIP))
            sc = bpy.context.scene
            sc.frame_set(sc.frame_start + (sc.frame_end - sc.frame_start) // 3)
            with bpy.context.temp_override(window=win, area=area, region=region):
                bpy.ops.view3d.view_all()
            s["step"] = 4
            return 1.0
        if s["step"] == 4:
            subprocess.run(["xdotool", "mousemove", "700", "500"], check=False)
            shot("kirin_posed.png")
            win, area, region, _ = view3d()
            with bpy.context.temp_override(window=win, area=area, region=region):
                try:
                    s["takes_before"] = sum(1 for a in bpy.data.actions if a.get("kirin_take"))
                    s["generate_invoke"] = sorted(bpy.ops.kirin.generate("INVOKE_DEFAULT", model=DENOISER))
                except RuntimeError as exc:       # reported in one sentence (no shipped denoiser yet)
                    s["generate_invoke"] = str(exc).strip()
            s["step"] = 5
            return 3.0
        if s["step"] == 5:
            n = sum(1 for a in bpy.data.actions if a.get("kirin_take"))
            s.setdefault("gen_waits", 0)
            if DENOISER and n == s.get("takes_before", 0) and s["gen_waits"] < 120:
                s["gen_waits"] += 1                  # the modal Generate is sampling in its worker thread
                return 0.5
            s["takes_after"] = n
            s["generate_done"] = [o.animation_data.action.name for o in bpy.data.objects
                                  if o.type == "ARMATURE" and o.animation_data and o.animation_data.action]
            s["step"] = 6
            return 0.5
        if s["step"] == 6:
            # Rodin: offline the operator polls false; online (key in the installed add-on's preferences) a job the
            # user cancels with Esc imports nothing
            if "/project/tests" not in sys.path:
                sys.path.insert(0, "/project/tests")
            from rodin_stub import RodinStub, make_glb, tiny_png
            model = importlib.import_module("kirin_core.body.model").load_default_model()
            glb = make_glb(model.shaped_vertices("wolf"), model.faces)
            png = "/tmp/kirin_rodin_wolf.png"
            with open(png, "wb") as fh:
                fh.write(tiny_png())
            system = bpy.context.preferences.system
            system.use_online_access = False
            s["rodin_poll_offline"] = bpy.ops.kirin.rodin_mesh.poll()
            system.use_online_access = True
            bpy.context.preferences.addons["bl_ext.user_default.kirin"].preferences.rodin_key = "test-key"
            s["rodin_poll_online"] = bpy.ops.kirin.rodin_mesh.poll()
            s["_stub"] = RodinStub(glb, statuses=[["Waiting"]]).__enter__()
            s["_rodin"] = (glb, png)
            s["objects_before_rodin"] = sorted(o.name for o in bpy.data.objects)
            win, area, region, _ = view3d()
            with bpy.context.temp_override(window=win, area=area, region=region):
                s["rodin_cancel_invoke"] = sorted(bpy.ops.kirin.rodin_mesh("INVOKE_DEFAULT", filepath=png,
                                                                           api_url=s["_stub"].base_url,
                                                                           poll_interval=0.05))
            s["rodin_modal_before_esc"] = [op.bl_idname for op in getattr(win, "modal_operators", [])]
            x, y = region.x + region.width // 2, win.height - (region.y + region.height // 2)
            subprocess.run(["xdotool", "mousemove", str(x), str(y), "sleep", "0.5", "key", "Escape"], check=False)
            s["step"] = 61
            return 1.5
        if s["step"] == 61:
            win, area, region, _ = view3d()
            s["rodin_modal_after_esc"] = [op.bl_idname for op in getattr(win, "modal_operators", [])]
            s["objects_after_rodin_cancel"] = sorted(o.name for o in bpy.data.objects)
            s["rodin_cancel_polls"] = s["_stub"].polls
            s.pop("_stub").__exit__(None, None, None)
            from rodin_stub import RodinStub
            glb, png = s["_rodin"]
            s["_stub"] = RodinStub(glb).__enter__()           # Waiting → Generating → Done: a finished job
            with bpy.context.temp_override(window=win, area=area, region=region):
                s["rodin_invoke"] = sorted(bpy.ops.kirin.rodin_mesh("INVOKE_DEFAULT", filepath=png,
                                                                    api_url=s["_stub"].base_url, poll_interval=0.05))
            s["rodin_t0"] = time.time()
            s["step"] = 7
            return 0.5
        if s["step"] == 7:
            new = [o for o in bpy.data.objects if o.name.startswith("Rodin_")]
            if not new and time.time() - s["rodin_t0"] < 60:
                return 0.5
            s["rodin_s"] = round(time.time() - s.pop("rodin_t0"), 1)
            s["rodin_objects"] = [o.name for o in new]
            s["rodin_vertices"] = len(new[0].data.vertices) if new else 0
            s["rodin_active"] = bpy.context.view_layer.objects.active.name if bpy.context.view_layer.objects.active else ""
            s["rodin_polls"] = s["_stub"].polls
            s.pop("_stub").__exit__(None, None, None)
            s.pop("_rodin", None)
            s["step"] = 8
    except Exception:  # noqa: BLE001
        import traceback
        s["error"] = traceback.format_exc()
    s.pop("t0", None)
    if "_stub" in s:
        s.pop("_stub").__exit__(None, None, None)
    s.pop("_rodin", None)
    if "_online_was" in s:              # Blender saves its preferences on quit: leave them as they were
        bpy.context.preferences.system.use_online_access = s.pop("_online_was")
    addon = bpy.context.preferences.addons.get("bl_ext.user_default.kirin")
    if addon is not None:
        addon.preferences.rodin_key = ""
    print("KIRIN_RESULT " + json.dumps({k: v for k, v in s.items() if k not in ("rig_t0",)}), flush=True)
    bpy.ops.wm.quit_blender()
    return None


bpy.app.timers.register(tick, first_interval=2.0)
