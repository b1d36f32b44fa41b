"""The artist's session (issue 22) in the real Blender with a window:
``real-blender run --ui -- -P tests/real/ui_session.py -- MESH SHOTS_DIR OUT_DIR``.

On a mesh that is not the template (a Quaternius GLB, imported with its rig replaced): the Asset box with nothing
selected (the greyed Auto-Rig's tooltip), Import (its file browser: the folder and the name typed in), Auto-Rig the
interactive way (worker thread, modal, timer) once cancelled with a real Esc key and once to the end, the prompt
typed, Generate (2 variations, the shipped denoiser) once cancelled with Esc and once to the end, then Export from an
unsaved .blend (a file browser opens instead of writing to '//'), Export into a missing folder (created), and Export
again over the file (the confirmation answered with a real Return key). Every 0.05 s a timer samples what the panel
shows (the running job's fraction), and the worker's own progress trace is kept, so the longest stretch without
movement is measured per stage; Esc latency is the time from the key to the modal operator being gone.

Kirin's buttons and fields are pressed by real clicks: each is found on screen by right-clicking down the sidebar
(Blender's button context menu names the operator or property under the pointer), then left-clicked there; text is
typed with real keys. A few numeric settings (variations, seconds, seed, the export path/format/engine) are set by
the script. Screenshots of the panel at each step and of a posed and an animated frame go to SHOTS_DIR. Prints one
JSON line (KIRIN_RESULT …) and quits."""
import importlib
import json
import os
import subprocess
import sys
import time

import bpy

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
MESH = argv[0]
SHOTS = argv[1] if len(argv) > 1 else "/project/build/real/session_shots"
OUT = argv[2] if len(argv) > 2 else "/project/build/real/session_out"
EXT = "bl_ext.user_default.kirin"
ops_mod = importlib.import_module(f"{EXT}.operators")
common_mod = importlib.import_module(f"{EXT}.operators.common")     # where the modal feedback reads its settings
if len(argv) > 3:                      # an experiment: another least interval between progress redraws
    common_mod.REDRAW_INTERVAL = float(argv[3])
R_REDRAW = common_mod.REDRAW_INTERVAL
panels_mod = importlib.import_module(f"{EXT}.panels")

R: dict = {"shots": [], "redraw_interval_s": R_REDRAW}
S = {"step": "start", "t": time.time()}
SAMPLES: list = []          # (time, kind, fraction) as the panel would draw it


def view3d():
    win = bpy.context.window_manager.windows[0]
    area = max((a for a in win.screen.areas if a.type == "VIEW_3D"), key=lambda a: a.width * a.height)
    region = next(r for r in area.regions if r.type == "WINDOW")
    ui = next(r for r in area.regions if r.type == "UI")
    return win, area, region, ui


def shot(name, crop_ui=False, left=0, right=0, height=None):
    """A screenshot; ``crop_ui``: only the sidebar, widened ``left`` / ``right`` px and cut to ``height`` px."""
    os.makedirs(SHOTS, exist_ok=True)
    cmd = ["import", "-window", "root"]
    if crop_ui:
        win, area, region, ui = view3d()
        h = min(height or ui.height, ui.height)
        x0 = max(ui.x - left, 0)
        w = min(ui.x + ui.width + right, win.width) - x0
        cmd += ["-crop", f"{w}x{h}+{x0}+{win.height - ui.y - ui.height}", "+repage"]
    subprocess.run(cmd + [f"{SHOTS}/{name}"], check=True)
    R["shots"].append(name)


def scroll_sidebar(clicks):
    """Scroll the sidebar with the mouse wheel (positive: down), as the artist would to reach a lower panel."""
    win, area, region, ui = view3d()
    # (xdotool's wheel clicks do not reach Blender under Xvfb here; the sidebar's own View2D scroll operator does)
    with bpy.context.temp_override(window=win, area=area, region=ui):
        for _ in range(abs(clicks)):
            if clicks > 0:
                bpy.ops.view2d.scroll_down(deltay=40)
            else:
                bpy.ops.view2d.scroll_up(deltay=40)


def key(name, delay=0.2):
    win, area, region, ui = view3d()
    x, y = region.x + region.width // 2, win.height - (region.y + region.height // 2)
    subprocess.run(["xdotool", "mousemove", str(x), str(y), "sleep", str(max(delay, 0.05))], check=False)
    t = time.perf_counter()
    subprocess.run(["xdotool", "key", name], check=False)
    R.setdefault("xdotool_key_s", []).append(round(time.perf_counter() - t, 3))   # its start-up, for the record
    return t


def modal_names():
    win = bpy.context.window_manager.windows[0]
    return [op.bl_idname for op in getattr(win, "modal_operators", [])]


# ---- real clicks on Kirin's buttons ----------------------------------------------------------------------------
HIT: dict = {}
FIND: dict = {"busy": False}
POS: dict = {}              # operator id → the screen point where its button was last found
SCAN_STEP = 14              # px between right-click probes (a button row is about 20 px high)


def _context_menu_hook(self, context):
    """Drawn with Blender's button context menu: which operator's button (or property's field) the right-click
    landed on."""
    op = getattr(context, "button_operator", None)
    prop = getattr(context, "button_prop", None)
    HIT["op"] = (op.bl_rna.identifier if op is not None else
                 f"prop:{prop.identifier}" if prop is not None else None)


bpy.types.UI_MT_button_context_menu.append(_context_menu_hook)


def _sidebar_points(x=0.5):
    """Screen points down the sidebar's column at fraction ``x`` of its width, top to bottom."""
    win, area, region, ui = view3d()
    px = ui.x + int(x * ui.width)
    return [(px, win.height - (ui.y + y)) for y in range(ui.height - 10, 5, -SCAN_STEP)]


def _file_browser_points(fractions=(0.25, 0.4, 0.55, 0.7), regions=("UI", "EXECUTE")):
    """Screen points along the open file browser's path bar and file-name bar (the window's place on the screen
    from xdotool: Blender's own Window.x/y are not where Xvfb shows it)."""
    wm = bpy.context.window_manager
    win = next(w for w in wm.windows if any(a.type == "FILE_BROWSER" for a in w.screen.areas))
    area = next(a for a in win.screen.areas if a.type == "FILE_BROWSER")
    ids = subprocess.run(["xdotool", "search", "--name", "File View"], capture_output=True, text=True).stdout.split()
    geo = subprocess.run(["xdotool", "getwindowgeometry", ids[-1]], capture_output=True, text=True).stdout
    gx, gy = (int(v) for v in geo.split("Position:")[1].split()[0].split(","))
    pts = []
    for r in area.regions:
        if r.type in regions:
            pts += [(gx + int(r.x + fx * r.width), gy + int(win.height - (r.y + r.height / 2))) for fx in fractions]
    return pts


def _finder():
    f = FIND
    if f["phase"] == "read":                       # a right-click landed at f["pt"]: what was there?
        hit = HIT.pop("op", None)
        subprocess.run(["xdotool", "key", "Escape"], check=False)        # close the context menu
        f["phase"] = "click" if hit == f["want"] else "probe"
        return 0.15
    if f["phase"] == "click":
        x, y = f["pt"]
        POS[f["want"]] = f["pt"]
        subprocess.run(["xdotool", "mousemove", str(x), str(y), "sleep", "0.05"]
                       + ([] if f["hover"] else ["click", "1"]), check=False)
        f["t_click"] = time.time()
        R.setdefault("hovers" if f["hover"] else "clicks", []).append([f["want"], x, y, f["probes"]])
        f["busy"] = False
        return None
    if not f["pts"] and f["scrolls"] < f["max_scrolls"]:   # not in view: scroll down as the artist would, look again
        scroll_sidebar(8)
        f["scrolls"] += 1
        f["pts"] = f["points"]()
        return 0.5
    if not f["pts"]:                               # not on screen
        R.setdefault("click_failed", []).append(f["want"])
        f["busy"], f["t_click"] = False, None
        return None
    f["pt"] = f["pts"].pop(0)
    f["probes"] += 1
    HIT.pop("op", None)
    x, y = f["pt"]
    subprocess.run(["xdotool", "mousemove", str(x), str(y), "sleep", "0.05", "click", "3"], check=False)
    f["phase"] = "read"
    return 0.3


def left(now, seconds):
    """How much of ``seconds`` after the last click is still to wait (0 once it has passed)."""
    return max(seconds - (now - FIND["t_click"]), 0.0)


def click_then(step, *args, **kw):
    """Press a button (:func:`press`) and go on to ``step`` once the click is out (the step fails if it was not)."""
    press(*args, **kw)
    S["step"], S["need_click"] = step, True
    return 0.1


def file_browser_open():
    return any(a.type == "FILE_BROWSER" for w in bpy.context.window_manager.windows for a in w.screen.areas)


def press(idname, hover=False, x=0.5, points=None):
    """Click the button of operator ``idname`` (e.g. KIRIN_OT_auto_rig; a property's field: ``prop:<identifier>``,
    e.g. prop:prompt, whose click starts editing it) as the artist would: found by right-click probes (where it was
    last, then down the sidebar's column at ``x`` of its width, scrolling it down up to three times; or over
    ``points()``, e.g. the file browser's bars), then a real left click. step() waits while FIND["busy"];
    FIND["t_click"] is when the click went out (None: the button was not found). ``hover``: only rest the pointer
    on it (its tooltip shows)."""
    where = points or (lambda: _sidebar_points(x))
    pts = where()
    if idname in POS:
        pts.insert(0, POS[idname])
    FIND.update(busy=True, want=idname, phase="probe", pts=pts, points=where, probes=0, scrolls=0,
                max_scrolls=0 if points else 3, t_click=None, hover=hover)
    bpy.app.timers.register(_finder, first_interval=0.05)


def sampler():
    """What the panel would draw, every 0.05 s (the panels read operators.JOB)."""
    job = ops_mod.JOB
    if job and ops_mod.busy() is not None:
        SAMPLES.append((time.perf_counter(), job["kind"], float(job["fraction"]), job["message"]))
    return 0.05


def gaps(kind):
    """Longest time the panel's fraction did not change, and how many distinct values it showed."""
    pts = [(t, f) for t, k, f, _ in SAMPLES if k == kind]
    if len(pts) < 2:
        return None, len(pts)
    longest, last_t, last_f = 0.0, pts[0][0], pts[0][1]
    for t, f in pts[1:]:
        if f != last_f:
            longest, last_t, last_f = max(longest, t - last_t), t, f
    longest = max(longest, pts[-1][0] - last_t)
    return round(longest, 2), len({f for _, f in pts})


def trace_stats():
    """From the worker's own trace: per stage (message before ' ('), the longest gap between reports."""
    tr = list(ops_mod.LAST_TRACE)
    per, total = {}, {}
    for (t0, _, m0), (t1, _, _) in zip(tr, tr[1:]):
        stage = m0.split(" (")[0].rstrip("0123456789/ ")
        per[stage] = max(per.get(stage, 0.0), t1 - t0)
        total[stage] = total.get(stage, 0.0) + (t1 - t0)
    R.setdefault("stage_seconds", []).append({k: round(v, 2) for k, v in total.items()})
    return {k: round(v, 3) for k, v in per.items()}, round(tr[-1][0], 2) if tr else None


def wait_gone(name, t_key, field):
    """Poll every 0.01 s until the modal operator is gone; Esc latency from the key press (appended to R[field])."""
    def poll():
        if name not in modal_names():
            R.setdefault(field, []).append(round(time.perf_counter() - t_key, 3))
            return None
        if time.perf_counter() - t_key > 10:
            R.setdefault(field, []).append(99.0)              # not cancelled after 10 s
            return None
        return 0.01
    bpy.app.timers.register(poll, first_interval=0.0)


ESC_AFTER = (0.3, 0.6, 0.9)          # seconds after the start at which the artist presses Esc (three tries each;
#                                       at 2.0 s an idle machine had sometimes finished rigging the 4k-vertex deer)
PROMPT = "a deer trots forward, then stops and looks around, its tail swishing"
GEN_ESC_AFTER = (0.3, 0.5, 0.7)      # … for Generate (its Esc tries ask for a longer take, see "rigged")


def frame_animal():
    """Frame the (moving) animal in the viewport, keeping the rig the selected, active object."""
    arm = next((o for o in bpy.data.objects if o.type == "ARMATURE"), None)
    meshes = [o for o in bpy.data.objects if o.type == "MESH"]
    win, area, region, ui = view3d()
    for o in meshes:
        o.select_set(True)
    with bpy.context.temp_override(window=win, area=area, region=region):
        bpy.ops.view3d.view_selected()
    for o in meshes:
        o.select_set(False)
    if arm is not None:
        arm.select_set(True)
        bpy.context.view_layer.objects.active = arm


def info_log():
    """The Info editor's lines (what the artist sees in Window → Info): an area briefly turned into the Info editor,
    every report selected and copied to the clipboard."""
    win = bpy.context.window_manager.windows[0]
    area = min((a for a in win.screen.areas if a.type in ("PROPERTIES", "OUTLINER")), key=lambda a: a.width * a.height)
    old = area.type
    area.type = "INFO"
    try:
        region = next(r for r in area.regions if r.type == "WINDOW")
        with bpy.context.temp_override(window=win, area=area, region=region):
            bpy.ops.info.select_all(action="SELECT")
            bpy.ops.info.report_copy()
        lines = bpy.context.window_manager.clipboard.splitlines()
    finally:
        area.type = old
    return {"lines": len(lines), "bpy_ops_lines": [ln for ln in lines if "bpy.ops." in ln][:20],
            "attribute_convert": sum("attribute_convert" in ln for ln in lines),
            "rigged": [ln for ln in lines if "Rigged " in ln][:3]}


def panel_state():
    return list(panels_mod.asset_state(bpy.context))


def step():
    s = S
    try:
        now = time.time()
        if FIND["busy"]:                               # a button is being found and clicked
            return 0.1
        if s.get("need_click") and FIND["t_click"] is None:
            raise RuntimeError(f"the {FIND['want']} button was not found in the sidebar")
        s["need_click"] = False
        if s["step"] == "start":
            s["_online"] = bpy.context.preferences.system.use_online_access
            bpy.context.preferences.system.use_online_access = False
            win, area, region, ui = view3d()
            space = area.spaces.active
            space.show_region_ui = True
            space.shading.type = "SOLID"
            space.shading.color_type = "MATERIAL"
            space.overlay.show_floor = True
            for o in bpy.context.view_layer.objects:
                o.select_set(False)                       # the startup Cube stays active, unselected
            s["step"] = "tab"
            return 1.0
        if s["step"] == "tab":
            win, area, region, ui = view3d()
            if ui.active_panel_category != "Kirin" and s.setdefault("tries", 0) < 60:
                s["tries"] += 1
                x = ui.x + ui.width - 10
                y = win.height - (ui.y + ui.height) + 20 + 12 * s["tries"]
                subprocess.run(["xdotool", "mousemove", str(x), str(y), "click", "1"], check=False)
                return 0.25
            R["ui_category"] = ui.active_panel_category
            R["asset_nothing"] = panel_state()
            R["polls_nothing"] = {n: getattr(bpy.ops.kirin, n).poll() for n in ("auto_rig", "generate", "export")}
            R["poll_why"] = dict(ops_mod.POLL_WHY)
            shot("session_1_nothing_selected.png", crop_ui=True)
            # the greyed button, found on screen; its tooltip
            return click_then("tooltip", "KIRIN_OT_auto_rig", hover=True)
        if s["step"] == "tooltip":
            if not s.get("nudged"):                           # the pointer moves a pixel on the button, then rests
                subprocess.run(["xdotool", "mousemove_relative", "--", "1", "0"], check=False)
                s["nudged"] = True
                return 2.5
            shot("session_0_greyed_tooltip.png", crop_ui=True, left=300, right=300, height=300)
            subprocess.run(["xdotool", "mousemove", "700", "500"], check=False)
            # Import… (the left of its row)
            return click_then("import_dir", "KIRIN_OT_import_mesh", x=0.25)
        if s["step"] == "import_dir":                        # the file browser: its folder typed into the path bar
            if left(now, 1.5):
                return left(now, 1.5)
            R["import_browser"] = file_browser_open()
            return click_then("import_dir_typed", "prop:directory", points=_file_browser_points)
        if s["step"] == "import_dir_typed":
            subprocess.run(["xdotool", "key", "ctrl+a"], check=False)
            subprocess.run(["xdotool", "type", "--delay", "8", os.path.dirname(MESH) + "/"], check=False)
            subprocess.run(["xdotool", "key", "Return"], check=False)
            s["step"] = "import_name"
            return 0.8
        if s["step"] == "import_name":                       # … and the file's name into the name bar, Return
            return click_then("import_name_typed", "prop:filename", points=_file_browser_points)
        if s["step"] == "import_name_typed":
            subprocess.run(["xdotool", "key", "ctrl+a"], check=False)
            subprocess.run(["xdotool", "type", "--delay", "8", os.path.basename(MESH)], check=False)
            subprocess.run(["xdotool", "key", "Return"], check=False)
            s["step"] = "import_button"
            return 0.5
        if s["step"] == "import_button":
            R["import_name_field"] = [w.screen.areas[0].spaces.active.params.filename
                                      for w in bpy.context.window_manager.windows
                                      if w.screen.areas[0].type == "FILE_BROWSER"]
            shot("session_import_browser.png")               # the folder and the name typed in
            # Return over the file list runs the browser (Import Mesh) on the file the name bar selected
            x, y = _file_browser_points(fractions=(0.5,), regions=("WINDOW",))[0]
            subprocess.run(["xdotool", "mousemove", str(x), str(y), "sleep", "0.2", "key", "Return"], check=False)
            R.setdefault("keys", []).append(["Return over the file list", x, y])
            s["step"], s["t"] = "import_wait", now
            return 1.0
        if s["step"] == "import_wait":
            meshes = [o for o in bpy.data.objects if o.type == "MESH" and o.name != "Cube"]
            if not meshes and now - s["t"] < 60:
                return 0.25
            R["import"] = ["FINISHED"] if meshes else ["NOT IMPORTED"]
            obj = bpy.context.view_layer.objects.active
            R["mesh"] = [obj.name, len(obj.data.vertices)]
            for o in list(bpy.data.objects):               # the startup Cube, Camera, Light go (a clean view)
                if o is not obj:
                    bpy.data.objects.remove(o)
            win, area, region, ui = view3d()
            with bpy.context.temp_override(window=win, area=area, region=region):
                bpy.ops.view3d.view_axis(type="FRONT")
                bpy.ops.view3d.view_orbit(angle=0.7, type="ORBITLEFT")
                bpy.ops.view3d.view_orbit(angle=0.3, type="ORBITUP")
                bpy.ops.view3d.view_selected()
            s["step"] = "imported"
            return 1.0
        if s["step"] == "imported":
            R["asset_mesh"] = panel_state()
            shot("session_2_mesh.png", crop_ui=True)
            R["objects_before_esc"] = sorted(o.name for o in bpy.data.objects)
            s["step"], s["try"] = "rig_try", 0
            return 0.2
        if s["step"] == "rig_try":
            if s["try"] == len(ESC_AFTER):
                s["step"] = "rig"
                return 0.2
            return click_then("rig_cancel", "KIRIN_OT_auto_rig")
        if s["step"] == "rig_cancel":
            if left(now, ESC_AFTER[s["try"]]):
                return left(now, ESC_AFTER[s["try"]])
            R.setdefault("rig_modal_before_esc", []).append("KIRIN_OT_auto_rig" in modal_names())
            t_key = key("Escape", 0.0)
            wait_gone("KIRIN_OT_auto_rig", t_key, "esc_latency_auto_rig_s")
            s["step"], s["try"] = "rig_try", s["try"] + 1
            return 1.5
        if s["step"] == "rig":
            R["objects_after_esc"] = sorted(o.name for o in bpy.data.objects)
            SAMPLES.clear()
            press("KIRIN_OT_auto_rig")
            s["step"], s["shot"], s["need_click"] = "rig_wait", False, True
            return 0.1
        if s["step"] == "rig_wait":
            s["t"] = FIND["t_click"]
            started = "KIRIN_OT_auto_rig" in modal_names() or any(o.type == "ARMATURE" for o in bpy.data.objects)
            if (not started and now - s["t"] < 5) or ("KIRIN_OT_auto_rig" in modal_names() and now - s["t"] < 600):
                if not s["shot"] and now - s["t"] > 1.0:
                    shot("session_3_auto_rig_progress.png", crop_ui=True)
                    s["shot"] = True
                return 0.25
            R["rig_s"] = round(now - s["t"], 1)
            R["rig_panel_gap_s"], R["rig_panel_values"] = gaps("Auto-Rig")
            R["rig_trace_gaps"], R["rig_trace_s"] = trace_stats()
            arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
            R["bones"] = len(arms[0].data.bones) if arms else 0
            p = bpy.context.scene.kirin
            R["rig_summary"] = [p.last_kind, p.last_level, p.last_summary]
            R["info_log_ops"] = [o.bl_idname for o in bpy.context.window_manager.operators][-40:]
            R["asset_rig"] = panel_state()
            s["step"] = "rigged"
            return 1.0
        if s["step"] == "rigged":
            shot("session_4_rigged.png", crop_ui=True)
            # the artist clicks into the prompt field and types
            return click_then("typing", "prop:prompt")
        if s["step"] == "typing":
            subprocess.run(["xdotool", "key", "ctrl+a"], check=False)
            subprocess.run(["xdotool", "type", "--delay", "8", PROMPT], check=False)
            subprocess.run(["xdotool", "key", "Return"], check=False)
            s["step"] = "typed"
            return 0.5
        if s["step"] == "typed":
            p = bpy.context.scene.kirin
            R["typed_prompt"] = p.prompt
            # the tries Esc cancels ask for more (4 variations of 10 s): an idle machine generated the session's own
            # 2 × 4 s in 0.8 s, before the last Esc
            p.variations, p.seconds, p.seed = 4, 10.0, 0
            s["step"], s["try"] = "gen_try", 0
            return 0.2
        if s["step"] == "gen_try":
            if s["try"] == len(GEN_ESC_AFTER):
                p = bpy.context.scene.kirin
                p.variations, p.seconds = 2, 4.0
                s["step"] = "gen"
                return 0.2
            return click_then("gen_cancel", "KIRIN_OT_generate")
        if s["step"] == "gen_cancel":
            if left(now, GEN_ESC_AFTER[s["try"]]):             # generation is faster: Esc while it samples
                return left(now, GEN_ESC_AFTER[s["try"]])
            R.setdefault("gen_modal_before_esc", []).append("KIRIN_OT_generate" in modal_names())
            t_key = key("Escape", 0.0)
            wait_gone("KIRIN_OT_generate", t_key, "esc_latency_generate_s")
            s["step"], s["try"] = "gen_try", s["try"] + 1
            return 1.5
        if s["step"] == "gen":
            R["takes_after_cancel"] = sum(1 for a in bpy.data.actions if a.get("kirin_take"))
            SAMPLES.clear()
            press("KIRIN_OT_generate")
            s["step"], s["shot"], s["need_click"] = "gen_wait", False, True
            return 0.1
        if s["step"] == "gen_wait":
            s["t"] = FIND["t_click"]
            started = "KIRIN_OT_generate" in modal_names() or any(a.get("kirin_take") for a in bpy.data.actions)
            if (not started and now - s["t"] < 5) or ("KIRIN_OT_generate" in modal_names() and now - s["t"] < 300):
                if not s["shot"] and any(k == "Generate" and f > 0.2 for _, k, f, _ in SAMPLES):
                    shot("session_5_generate_progress.png", crop_ui=True)
                    s["shot"] = True
                return 0.1
            R["gen_s"] = round(now - s["t"], 1)
            R["gen_panel_gap_s"], R["gen_panel_values"] = gaps("Generate")
            R["gen_trace_gaps"], R["gen_trace_s"] = trace_stats()
            R["takes"] = [a.name for a in bpy.data.actions if a.get("kirin_take")]
            p = bpy.context.scene.kirin
            R["gen_summary"] = [p.last_kind, p.last_level, p.last_summary]
            R["recent"] = [r.text for r in p.recent_prompts]
            sc = bpy.context.scene
            sc.frame_set(sc.frame_start + (sc.frame_end - sc.frame_start) // 3)
            frame_animal()
            s["step"] = "generated"
            return 1.0
        if s["step"] == "generated":
            scroll_sidebar(8)
            s["step"] = "generated_shot"
            return 0.8
        if s["step"] == "generated_shot":
            shot("session_6_generated.png", crop_ui=True)
            scroll_sidebar(-30)
            subprocess.run(["xdotool", "mousemove", "700", "500"], check=False)
            shot("session_posed.png")
            sc = bpy.context.scene
            sc.frame_set(sc.frame_start + 2 * (sc.frame_end - sc.frame_start) // 3)
            frame_animal()
            s["step"] = "animated"
            return 0.8
        if s["step"] == "animated":
            shot("session_animated.png")
            # Export from an unsaved .blend with no file chosen: a file browser, never a silent '//'
            R["blend_saved"] = bool(bpy.data.filepath)
            scroll_sidebar(30)                               # the Export panel is below the others
            s["step"] = "export_browser"
            return 0.8
        if s["step"] == "export_browser":
            return click_then("browser", "KIRIN_OT_export")
        if s["step"] == "browser":
            if left(now, 1.5):
                return left(now, 1.5)
            R["file_browser_open"] = file_browser_open()
            shot("session_7_export_browser.png")
            key("Escape", 0.0)                           # the artist closes it: nothing written
            s["step"] = "export"
            return 1.5
        if s["step"] == "export":
            R["file_browser_closed"] = not file_browser_open()
            p = bpy.context.scene.kirin
            p.export_format = "FBX"
            p.export_path = f"{OUT}/new_folder/deer.glb"     # a missing folder, the other format's extension
            p.export_engine = "unity"                        # an FBX preset: the format and extension follow
            R["export_settings"] = [p.export_format, p.export_engine, p.export_path]
            return click_then("exported", "KIRIN_OT_export")
        if s["step"] == "exported":
            if left(now, 1.5):
                return left(now, 1.5)
            p = bpy.context.scene.kirin
            R["export_summary"] = p.last_summary
            R["export_file"] = os.path.exists(f"{OUT}/new_folder/deer.fbx")
            s["mtime"] = os.stat(f"{OUT}/new_folder/deer.fbx").st_mtime_ns if R["export_file"] else 0
            s["step"] = "export_panel"
            return 1.0
        if s["step"] == "export_panel":
            shot("session_8_exported.png", crop_ui=True)
            # the file exists: Blender asks
            return click_then("confirm", "KIRIN_OT_export")
        if s["step"] == "confirm":
            if left(now, 1.0):
                return left(now, 1.0)
            shot("session_9_overwrite_confirm.png")
            key("Return", 0.0)
            s["step"] = "confirmed"
            return 2.0
        if s["step"] == "confirmed":
            st = os.stat(f"{OUT}/new_folder/deer.fbx").st_mtime_ns
            R["overwritten_after_confirm"] = st != s["mtime"]
            R["info_log"] = info_log()
            s["step"] = "done"
    except Exception:  # noqa: BLE001
        import traceback
        R["error"] = traceback.format_exc()
    if "_online" in s:
        bpy.context.preferences.system.use_online_access = s.pop("_online")
    print("KIRIN_RESULT " + json.dumps(R), flush=True)
    bpy.ops.wm.quit_blender()
    return None


bpy.app.timers.register(sampler, first_interval=1.0, persistent=True)
bpy.app.timers.register(step, first_interval=2.0)
