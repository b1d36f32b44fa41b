"""Kirin's operators. Each one reports bad input in one sentence through ``self.report`` and supports undo.

What they act on (:func:`kirin_target`): the active object when it is selected, else the one selected object — never
an active object the artist cannot see selected. Every operator that can be greyed out says why in its tooltip
(``poll_message_set``; the panels repeat the sentence where it helps). The long ones (Auto-Rig, Generate, Rodin) run
their work in a worker thread with real progress (:class:`_ModalProgress`): a fraction of the work done, shown as the
panel's progress bar, Blender's window progress and the status text, updated every 0.1 s; Esc cancels at once. The
last run's summary (time, confidence, warnings) stays on the scene for the panels (``scene.kirin.last_*``).
"""
from __future__ import annotations

import re
import time

import bpy

from kirin_core.errors import KirinError


# ---- what Kirin acts on ------------------------------------------------------------------------------------------
def _selected(context) -> list:
    sel = getattr(context, "selected_objects", None)
    if sel is None:
        view_layer = getattr(context, "view_layer", None)
        sel = [o for o in view_layer.objects if o.select_get()] if view_layer is not None else []
    return list(sel)


def scripted() -> bool:
    """Background mode (``blender -b``, the PyPI bpy module): nobody sees a selection, and scripts set only the active
    object or pass a file to Auto-Rig. (A function, so tests can ask for the interactive rules.)"""
    return bool(bpy.app.background)


def kirin_target(context):
    """The object Kirin acts on: the active object when it is selected, else the only selected object, else None.
    In background mode (:func:`scripted`) the active object counts as it is."""
    obj = getattr(context, "active_object", None)
    if obj is not None and (obj.select_get() or scripted()):
        return obj
    sel = _selected(context)
    return sel[0] if len(sel) == 1 else None


def armature_of(obj):
    """The Kirin armature ``obj`` is or is skinned to (35 bones named as the joints), else None."""
    from .blender_io import JOINT_NAMES
    if obj is not None and obj.type == "MESH":
        mod = next((m for m in obj.modifiers if m.type == "ARMATURE" and m.object is not None), None)
        obj = mod.object if mod is not None else obj.parent
    if obj is None or obj.type != "ARMATURE" or not all(n in obj.data.bones for n in JOINT_NAMES):
        return None
    return obj


def kirin_armature(context):
    """The Kirin armature the user means: the target armature, or the armature of the target skinned mesh."""
    return armature_of(kirin_target(context))


def skinned_meshes(arm):
    return [o for o in arm.children if o.type == "MESH"] + [
        o for o in bpy.data.objects if o.type == "MESH" and o.parent != arm
        and any(m.type == "ARMATURE" and m.object == arm for m in o.modifiers)]


NEED_RIG = "Select a Kirin rig or its mesh (Auto-Rig a mesh or Add Template first)."
NEED_MESH = "Select the animal's mesh (or Import… one) to auto-rig it."


def rig_target_problem(context) -> str | None:
    """Why Auto-Rig cannot run on the current target (one sentence), or None."""
    obj = kirin_target(context)
    if obj is None:
        return NEED_MESH
    if armature_of(obj) is not None:
        return f"{obj.name!r} is already rigged by Kirin; select an unrigged mesh."
    from . import autorig
    try:
        autorig.check_rig_target(obj)
    except KirinError as exc:
        return str(exc)
    return None


# ---- the one job at a time: progress, summary --------------------------------------------------------------------
# The running long operator's progress, read by the panels (the modal operator refreshes it every timer tick);
# ``tick`` is when it was last refreshed, so a job whose operator Blender dropped (a file load) does not stay busy.
JOB: dict = {}
# The last run's progress trace [(seconds since start, fraction, message)], kept for tests and measurements; and
# when the last Esc reached a Kirin modal operator (time.perf_counter()), for the Esc-latency measurement.
LAST_TRACE: list = []
LAST_ESC: list = []


def busy(context=None) -> str | None:
    """The sentence that greys the long operators while another Kirin job runs, or None."""
    if JOB and time.monotonic() - JOB.get("tick", 0.0) < 2.0:
        return f"Kirin is busy with {JOB['kind']} ({100 * JOB['fraction']:.0f} %); wait, or press Esc to cancel it."
    return None


# The last poll sentence of each operator (the panels repeat it under a greyed button).
POLL_WHY: dict[str, str] = {}


NO_SCENE = "There is no scene with Kirin settings."


def scene_props(context):
    """The scene's Kirin settings, or None (no scene, or the add-on's properties not registered)."""
    return getattr(context.scene, "kirin", None) if context.scene is not None else None


def _poll_fail(cls, message: str) -> bool:
    """A failed poll with its reason: the tooltip of the greyed button (Blender 3.0+) and :data:`POLL_WHY`."""
    POLL_WHY[cls.bl_idname] = message
    if hasattr(cls, "poll_message_set"):
        cls.poll_message_set(message)
    return False


def set_summary(context, kind: str, lines: list[str], level: str = "INFO") -> None:
    """The last run's summary for the panels: stays until the next run (saved with the file; undone with it)."""
    p = getattr(context.scene, "kirin", None)
    if p is None:
        return
    p.last_kind, p.last_level, p.last_summary = kind, level, "\n".join(line for line in lines if line)


def progress_bar_text(fraction: float, width: int = 20) -> str:
    """A text progress bar for Blender versions without ``UILayout.progress`` (before 4.0)."""
    n = int(round(max(0.0, min(1.0, fraction)) * width))
    return "[" + "#" * n + "-" * (width - n) + f"] {100 * fraction:.0f} %"


def _redraw_panels() -> None:
    wm = bpy.context.window_manager
    for win in getattr(wm, "windows", []):
        for area in win.screen.areas:
            if area.type == "VIEW_3D":
                for region in area.regions:
                    if region.type == "UI":
                        region.tag_redraw()


# Least seconds between two progress redraws (panel, status bar, window progress). Each redraw costs the main thread
# (and, with software OpenGL, the CPU the worker needs); Esc is still handled on every 0.1 s tick.
REDRAW_INTERVAL = 0.1


class _Cancelled(Exception):
    pass


class _Progress:
    """Thread-safe progress of one job: ``report(fraction, message)`` from the worker (raises :class:`_Cancelled`
    once Esc was pressed), read by the timer tick. Fractions never go back; every change is traced."""

    def __init__(self, lo: float = 0.0, hi: float = 1.0):
        self.fraction, self.message, self.cancel = 0.0, "starting", False
        self.t0 = time.perf_counter()
        self.lo, self.hi = lo, hi
        self.trace = LAST_TRACE
        self.trace.clear()

    def span(self, lo: float, hi: float) -> "_Progress":
        """Map the following reports' 0…1 onto lo…hi of the whole job."""
        self.lo, self.hi = lo, hi
        return self

    def report(self, fraction: float, message: str) -> None:
        if self.cancel:
            raise _Cancelled()
        f = self.lo + (self.hi - self.lo) * max(0.0, min(1.0, float(fraction)))
        self.fraction = max(self.fraction, f)
        self.message = message
        self.trace.append((time.perf_counter() - self.t0, self.fraction, message))

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.t0


class _ModalProgress:
    """The modal half shared by the long operators (Auto-Rig, Generate, Rodin): a 0.1 s timer drives the panel's
    progress bar, Blender's window progress and the status line while the work runs in a worker thread; Esc
    (handled first, before anything else in the tick) cancels; ``_stop`` takes all of it down again."""

    _kind = "Kirin"

    def _begin_modal(self, context) -> set:
        wm = context.window_manager
        wm.progress_begin(0, 1000)
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        JOB.clear()
        JOB.update(kind=self._kind, fraction=0.0, message="starting", tick=time.monotonic())
        return {"RUNNING_MODAL"}

    def _stop(self, context) -> None:
        wm = context.window_manager
        if getattr(self, "_timer", None) is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        JOB.clear()
        _redraw_panels()

    def _show(self, context, fraction: float, message: str) -> None:
        """One timer tick's feedback: the panel's bar, the window progress and the status line."""
        fraction = max(0.0, min(1.0, float(fraction)))
        shown = (int(1000 * fraction), message)
        JOB.update(kind=self._kind, fraction=fraction, message=message, tick=time.monotonic())
        now = time.monotonic()
        if shown == getattr(self, "_shown", None) or now - getattr(self, "_shown_at", 0.0) < REDRAW_INTERVAL:
            return                                        # nothing new, or shown just now: no redraw
        self._shown, self._shown_at = shown, now
        context.window_manager.progress_update(shown[0])
        if context.workspace is not None:
            context.workspace.status_text_set(f"Kirin {self._kind}: {100 * fraction:.0f} % — {message} "
                                              "(Esc to cancel)")
        _redraw_panels()

    def _report_failure(self, context, err, what: str, elapsed: float) -> set:
        """The worker's error as one sentence (a KirinError says it itself); the operator is cancelled."""
        if isinstance(err, KirinError):
            msg = str(err)
        else:
            msg = f"{what} failed: {type(err).__name__}: {err}"
        self.report({"ERROR"}, msg)
        set_summary(context, what, [f"{what} failed after {elapsed:.1f} s:", msg], "ERROR")
        return {"CANCELLED"}


def _sync_progress(context, prog: _Progress):
    """A progress function for the synchronous paths (background mode, scripts): window progress + trace."""
    wm = context.window_manager

    def report(fraction, message):
        prog.report(fraction, message)
        wm.progress_update(int(1000 * prog.fraction))
    return report


class KIRIN_OT_add_template(bpy.types.Operator):
    """Add the Kirin quadruped template as a rigged mesh (35-bone armature, vertex groups, Armature modifier)"""

    bl_idname = "kirin.add_template"
    bl_label = "Add Template"
    bl_options = {"REGISTER", "UNDO"}

    preset: bpy.props.StringProperty(name="Preset", default="", description="Shape preset; empty = the scene's")

    @classmethod
    def poll(cls, context):
        if context.scene is None:
            return _poll_fail(cls, "There is no scene to add the template to.")
        return True

    def execute(self, context):
        from kirin_core.body.model import load_default_model
        from . import blender_io

        props = getattr(context.scene, "kirin", None)
        preset = (self.preset or (props.preset if props else "")).strip()
        try:
            model = load_default_model()
            beta = model.preset(preset) if preset else None
            verts = model.shaped_vertices(beta)
            joints = model.rest_joints(vertices=verts)
            if context.object is not None and context.object.mode != "OBJECT":
                bpy.ops.object.mode_set(mode="OBJECT")
            name = f"Kirin_{preset or 'template'}"
            arm, mesh = blender_io.rigged_mesh(name, verts, model.faces, model.weights, joints,
                                               collection=context.collection)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        cursor = context.scene.cursor.location
        arm.location = cursor
        for o in context.view_layer.objects:
            o.select_set(False)
        arm.select_set(True)
        context.view_layer.objects.active = arm
        self.report({"INFO"}, f"Added {name}: {len(model.v_template)} vertices, 35 bones.")
        return {"FINISHED"}


class KIRIN_OT_auto_rig(_ModalProgress, bpy.types.Operator):
    """Fit the quadruped template to the selected mesh (or to an imported file) and rig it: a 35-bone armature at the
    fitted joints, vertex groups from transferred skin weights and an Armature modifier. Esc cancels"""

    # When the fit says the rig is unusable (kirin_core.rig.verdict), the mesh is left untouched — no armature,
    # groups or modifier — and the one-sentence reason is stored on it (``Object.kirin_rig_refusal``) for the Asset
    # panel, which offers "Rig Anyway" (this operator with ``force``). A mesh imported by this operator for the rig
    # stays in the scene, unrigged, with the reason, so that Rig Anyway can rig it. A successful rig clears the reason.
    # Progress: the core's fit reports after every fit iteration (kirin_core.rig.fit._Work) and maps onto 0–95 %;
    # building the armature and writing the groups (main thread) is the last 5 %.

    bl_idname = "kirin.auto_rig"
    bl_label = "Auto-Rig"
    bl_options = {"REGISTER", "UNDO"}
    _kind = "Auto-Rig"
    CORE_SHARE = 0.95

    filepath: bpy.props.StringProperty(name="File", subtype="FILE_PATH", default="",
                                       description="Import this mesh file first (GLB/glTF/OBJ/FBX/PLY/STL); "
                                                   "empty = rig the selected mesh")
    strip_rig: bpy.props.BoolProperty(name="Replace File's Rig", default=False,
                                      description="When the imported file has its own rig, drop it from the copy")
    mode: bpy.props.EnumProperty(name="Weights", default="clean", items=[
        ("clean", "Clean", "The paper's kNN transfer plus the region constraint against bleeding between legs"),
        ("paper", "Paper", "Exactly the paper's kNN transfer (k = 10, inverse squared distance)")])
    force: bpy.props.BoolProperty(name="Rig Anyway", default=False, options={"SKIP_SAVE"},
                                  description="Rig the mesh even when the fit says the rig is unusable")

    @classmethod
    def poll(cls, context):
        why = busy(context)
        if why is None and not scripted():   # scripts may pass a file to import instead of a selection
            why = rig_target_problem(context)
        return True if why is None else _poll_fail(cls, why)

    # -- shared steps ---------------------------------------------------------------------------------------------
    def _target(self, context):
        from .import_mesh import import_mesh_file
        self._imported = None
        if self.filepath:
            self._imported = import_mesh_file(bpy.path.abspath(self.filepath), strip_rig=self.strip_rig,
                                              rig_hint="tick \u201cReplace File's Rig\u201d")
            return self._imported
        return kirin_target(context)

    def _discard_import(self):
        if getattr(self, "_imported", None) is not None and self._imported.name in bpy.data.objects:
            bpy.data.objects.remove(self._imported)
        self._imported = None

    def _finish(self, context, obj, rig, elapsed: float):
        from . import autorig
        try:
            # With a window, every operator Kirin calls lands in the Info log (one line per call, nested or not):
            # the vertex groups go in through the data API there (35 attribute_convert lines before). Background
            # mode has no Info log and keeps the faster attribute path.
            arm = autorig.apply_rig(obj, rig, force=self.force,
                                    vertex_groups="auto" if bpy.app.background else "batched")
        except autorig.RigRefused as exc:
            return self._refused(context, obj, str(exc), elapsed)
        if hasattr(obj, "kirin_rig_refusal"):
            obj.kirin_rig_refusal = ""
        warnings = []
        forced = arm.get("kirin_forced")
        if forced:
            warnings.append(f"Rigged anyway: {forced}")
        warnings += list(autorig.rig_warnings(rig, context.scene))
        for w in warnings:
            self.report({"WARNING"}, w)
        for o in context.view_layer.objects:
            o.select_set(False)
        arm.select_set(True)
        context.view_layer.objects.active = arm
        line = (f"Rigged {obj.name!r} in {elapsed:.1f} s: confidence {rig.fit.confidence:.2f}, fit residual "
                f"{100 * rig.fit.residual:.1f} % of body length.")
        self.report({"INFO"}, line)
        set_summary(context, "Auto-Rig", [line, *warnings], "WARNING" if warnings else "INFO")
        return {"FINISHED"}

    def _refused(self, context, obj, reason: str, elapsed: float) -> set:
        """An unusable rig: nothing created; the reason goes on the mesh for the Asset panel (and its Rig Anyway)."""
        if hasattr(obj, "kirin_rig_refusal"):
            obj.kirin_rig_refusal = reason
        imported = getattr(self, "_imported", None) is not None
        if imported:                      # keep the imported mesh, selected, so that Rig Anyway can rig it
            for o in context.view_layer.objects:
                o.select_set(False)
            obj.select_set(True)
            context.view_layer.objects.active = obj
            self._imported = None
        self.report({"ERROR"}, f"Not rigged: {reason}")
        set_summary(context, "Auto-Rig", [f"Not rigged ({elapsed:.1f} s): {reason}"], "ERROR")
        return {"FINISHED"} if imported else {"CANCELLED"}

    def _failed(self, context, msg: str, elapsed: float) -> set:
        self._discard_import()
        self.report({"ERROR"}, msg)
        set_summary(context, "Auto-Rig", [f"Auto-Rig failed after {elapsed:.1f} s:", msg], "ERROR")
        return {"CANCELLED"}

    # -- synchronous path (background mode, scripts) ----------------------------------------------------------------
    def execute(self, context):
        from . import autorig
        wm = context.window_manager
        prog = _Progress()
        try:
            obj = self._target(context)
            mesh = autorig.rig_input(obj)
            wm.progress_begin(0, 1000)
            try:
                rig = autorig.compute_rig_from_mesh(mesh, mode=self.mode,
                                                    progress=_sync_progress(context, prog.span(0, self.CORE_SHARE)))
                prog.span(0, 1).report(self.CORE_SHARE, "building the armature")
                out = self._finish(context, obj, rig, prog.elapsed)
                prog.report(1.0, "done")
                return out
            finally:
                wm.progress_end()
        except KirinError as exc:
            return self._failed(context, str(exc), prog.elapsed)

    # -- interactive path: the fit runs in a worker thread, the UI stays live, Esc cancels ---------------------------
    def invoke(self, context, event):
        from kirin_core.body.model import load_default_model
        if bpy.app.background:
            return self.execute(context)
        import threading

        from . import autorig
        self._prog = prog = _Progress()
        try:
            self._obj = self._target(context)
            mesh = autorig.rig_input(self._obj)
        except KirinError as exc:
            return self._failed(context, str(exc), prog.elapsed)
        try:
            # The template and the fit's modules (scipy, the core) load here, in the main thread: their first import
            # holds Python's lock for a moment, and in the worker that delayed the first Esc (0.4–0.75 s measured).
            model = load_default_model()
            import kirin_core.rig.autorig  # noqa: F401
        except KirinError as exc:
            return self._failed(context, str(exc), prog.elapsed)
        self._result = {"rig": None, "error": None}
        result, mode, core_share = self._result, self.mode, self.CORE_SHARE
        set_summary(context, "Auto-Rig", [], "INFO")          # the last summary goes when the next run starts

        def work():
            try:
                result["rig"] = autorig.compute_rig_from_mesh(mesh, model=model, mode=mode,
                                                              progress=prog.span(0, core_share).report)
            except _Cancelled:
                pass
            except Exception as exc:  # reported in the main thread
                result["error"] = exc

        self._thread = threading.Thread(target=work, daemon=True)
        self._thread.start()
        self._applying = False
        return self._begin_modal(context)

    def modal(self, context, event):
        prog = self._prog
        if event.type == "ESC" and event.value == "PRESS" and not self._applying:
            LAST_ESC[:] = [time.perf_counter()]
            prog.cancel = True           # the worker stops at its next fit iteration; nothing waits for it here
            self._stop(context)
            self._discard_import()
            self.report({"INFO"}, "Auto-Rig cancelled; nothing was changed.")
            set_summary(context, "Auto-Rig", [f"Auto-Rig cancelled after {prog.elapsed:.1f} s; nothing was changed."],
                        "INFO")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if self._thread.is_alive():
            self._show(context, prog.fraction, prog.message)
            return {"RUNNING_MODAL"}
        st = self._result
        if st["error"] is not None or st["rig"] is None:
            self._stop(context)
            self._discard_import()
            return self._report_failure(context, st["error"], "Auto-Rig", prog.elapsed)
        if not self._applying:           # one tick showing the last step before the main thread is busy with it
            self._applying = True
            prog.span(0, 1).report(self.CORE_SHARE, "building the armature and the vertex groups")
            self._show(context, prog.fraction, prog.message)
            return {"RUNNING_MODAL"}
        self._stop(context)
        try:
            out = self._finish(context, self._obj, st["rig"], prog.elapsed)
            prog.report(1.0, "done")
            return out
        except KirinError as exc:
            return self._failed(context, str(exc), prog.elapsed)


# ---- motion: Generate, takes, export -----------------------------------------------------------------------------
_NAME_SKIP = {"a", "an", "the"}
TAKE_WORDS = 5


def take_base(prompt: str) -> str:
    """The readable part of a take's name: the prompt's first words, letters and digits only (any script),
    lower case, articles left out, joined by underscores ("The stag trots forward, then…" → stag_trots_forward_then…)."""
    words = [w.lower() for w in re.findall(r"[^\W_]+", prompt or "")]
    words = [w for w in words if w not in _NAME_SKIP] or words
    return "_".join(words[:TAKE_WORDS]) or "image"


def take_names(prompt: str, seed: int, count: int, taken=None) -> list[str]:
    """``count`` unique take names for one Generate: ``<words>_s<seed>`` (``_v1``, ``_v2``… for variations), then
    ``_2``, ``_3``… where a name is already used (``taken``: default every action's name) — never Blender's ``.001``."""
    taken = set(a.name for a in bpy.data.actions) if taken is None else set(taken)
    base = f"{take_base(prompt)}_s{int(seed)}"
    out = []
    for k in range(count):
        out.append(unique_name(base + (f"_v{k + 1}" if count > 1 else ""), taken))
        taken.add(out[-1])
    return out


def unique_name(name: str, taken) -> str:
    """``name``, or ``name_2``, ``name_3``… — the first not in ``taken``."""
    unique, n = name, 2
    while unique in taken:
        unique, n = f"{name}_{n}", n + 1
    return unique


RECENT_PROMPTS = 10


def remember_prompt(props, prompt: str) -> None:
    """Put ``prompt`` at the top of the scene's recent prompts (no duplicates, at most :data:`RECENT_PROMPTS`)."""
    prompt = " ".join((prompt or "").split())
    if not prompt:
        return
    rec = props.recent_prompts
    for i in reversed(range(len(rec))):
        if rec[i].text == prompt:
            rec.remove(i)
    item = rec.add()
    item.text = prompt
    rec.move(len(rec) - 1, 0)
    while len(rec) > RECENT_PROMPTS:
        rec.remove(len(rec) - 1)


class KIRIN_OT_generate(_ModalProgress, bpy.types.Operator):
    """Generate motion from the prompt (and the reference image) and bake each variation as a new take on the
    selected Kirin rig. Esc cancels"""

    # Progress: loading the model (first run) 0–5 %, the core's encode / sampling steps / decoding
    # (kirin_core.pipeline.GENERATE_STAGES) 5–90 %, baking the takes (main thread, one per timer tick) 90–100 %.

    bl_idname = "kirin.generate"
    bl_label = "Generate"
    bl_options = {"REGISTER", "UNDO"}
    _kind = "Generate"
    LOAD, CORE = 0.05, 0.90

    prompt: bpy.props.StringProperty(name="Prompt", default="", description="Empty = the panel's prompt")
    seconds: bpy.props.FloatProperty(name="Seconds", default=0.0, description="0 = the panel's length")
    model: bpy.props.StringProperty(name="Denoiser", default="", subtype="FILE_PATH", options={"HIDDEN", "SKIP_SAVE"},
                                    description="Denoiser .onnx (scripts); empty = the preferences' or the shipped one")

    @classmethod
    def poll(cls, context):
        if scene_props(context) is None:
            return _poll_fail(cls, NO_SCENE)
        why = busy(context) or (NEED_RIG if kirin_armature(context) is None else None)
        return True if why is None else _poll_fail(cls, why)

    def _settings(self, context):
        from kirin_core.fileio import check_input_file
        from kirin_core.pipeline import check_generation_inputs
        p = context.scene.kirin
        arm = kirin_armature(context)
        if arm is None:
            raise KirinError(NEED_RIG)
        prompt = " ".join((self.prompt or p.prompt).split())
        image = bpy.path.abspath(p.image_path) if p.use_image and p.image_path.strip() else None
        if p.use_image and not image:           # no picture given: render one of the animal
            image = render_reference(context, arm)
            p.image_path = image
        if image:
            image = str(check_input_file(image, "image"))
        if not prompt and not image:
            raise KirinError("The prompt is empty; type what the animal should do.")
        from .takes import model_settings
        s = dict(prompt=prompt, image=image, seconds=self.seconds or p.seconds, seed=p.seed,
                 guidance=p.guidance, flight_guidance=p.jump_guidance, variations=p.variations,
                 model=bpy.path.abspath(self.model) if self.model else model_settings()[0])
        check_generation_inputs(prompt, image, s["guidance"], s["variations"], s["flight_guidance"])
        spec, notes = directed_spec(context, arm, prompt, s["seconds"], s["seed"], s["guidance"], image)
        if spec is not None:              # a path or marks: one take, decoded to land on the scene's points
            what = "path" if "path" in spec else "marks"
            if p.root_motion == "IN_PLACE":
                notes.append(f"In Place does not apply to a take with {what}: it travels through the scene.")
            if p.loop:
                notes.append(f"Loopable does not apply to a take with {what}.")
            if p.variations > 1:
                notes.append(f"One take is made with {what} (Variations is for free takes).")
            said = (f"Follows {p.path_curve.name!r}." if what == "path" else
                    f"Hits {len(spec['marks'])} mark(s): " + ", ".join(o.name for o, _ in scene_marks(context)) + ".")
            s.update(spec=spec, notes=notes, said=said, skeleton=_rig_skeleton(arm), variations=1,
                     frame_start=context.scene.frame_start)
        return arm, s

    @classmethod
    def _clips(cls, s: dict, say, prog: _Progress) -> list:
        """The worker's half: the model (cached after the first run), then the core's generation with progress."""
        from kirin_core.pipeline import generate_clips
        from . import takes
        prog.span(0, 1).report(0.0, "loading the motion model")
        gen = takes.generator(s["model"])
        if s.get("spec") is not None:
            prog.report(cls.LOAD, "directing the motion")
            clip = directed_clip(gen, s["spec"], s["skeleton"], say=say,
                                 progress=prog.span(cls.LOAD, cls.CORE).report)
            return [clip]
        prog.report(cls.LOAD, "encoding the prompt")
        clips, _ = generate_clips(
            gen, s["prompt"], s["image"] or None, s["seconds"], seed=int(s["seed"]), guidance=s["guidance"],
            variations=int(s["variations"]), say=say, flight_guidance=s["flight_guidance"],
            progress=prog.span(cls.LOAD, cls.CORE).report)
        return clips

    def _bake_one(self, context, arm, clip, name, s) -> object:
        from . import takes
        p = context.scene.kirin
        if s.get("spec") is not None:     # (a path or marks in the scene: travel kept, not looped)
            return takes.bake_take(arm, clip, name, prompt=s["prompt"], foot_lock=p.foot_lock,
                                   frame_start=s["frame_start"], source=clip.source)
        return takes.bake_take(arm, clip, name, in_place=p.root_motion == "IN_PLACE", loop=p.loop,
                               prompt=s["prompt"], foot_lock=p.foot_lock)

    def _done(self, context, arm, clips, actions, s, msgs, elapsed) -> set:
        from . import takes
        takes.use_take(arm, actions[0])
        names = ", ".join(a.name for a in actions)
        line = f"Generated {len(clips)} take(s) of {clips[0].duration:.1f} s on {arm.name!r} in {elapsed:.1f} s."
        self.report({"INFO"}, line)
        notes = [*s.get("notes", []), *(m.removeprefix("kirin: ") for m in msgs)]
        set_summary(context, "Generate", [line, f"Takes: {names}", s.get("said", ""), *notes],
                    "WARNING" if notes else "INFO")
        return {"FINISHED"}

    def execute(self, context):
        wm = context.window_manager
        prog = _Progress()
        msgs = []
        try:
            arm, s = self._settings(context)
            remember_prompt(context.scene.kirin, s["prompt"])
            wm.progress_begin(0, 1000)
            try:
                clips = self._clips(s, msgs.append, prog)
                names = take_names(s["prompt"], s["seed"], len(clips))
                actions = []
                for k, clip in enumerate(clips):
                    prog.span(self.CORE, 1.0).report(k / len(clips), f"baking take {k + 1}/{len(clips)}")
                    wm.progress_update(int(1000 * prog.fraction))
                    actions.append(self._bake_one(context, arm, clip, names[k], s))
                prog.report(1.0, "done")
            finally:
                wm.progress_end()
            for m in msgs:
                self.report({"INFO"}, m)
            return self._done(context, arm, clips, actions, s, msgs, prog.elapsed)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            set_summary(context, "Generate", [f"Generate failed after {prog.elapsed:.1f} s:", str(exc)], "ERROR")
            return {"CANCELLED"}

    def invoke(self, context, event):
        if bpy.app.background:
            return self.execute(context)
        import threading

        self._prog = prog = _Progress()
        try:
            self._arm, self._s = self._settings(context)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            set_summary(context, "Generate", [str(exc)], "ERROR")
            return {"CANCELLED"}
        remember_prompt(context.scene.kirin, self._s["prompt"])
        set_summary(context, "Generate", [], "INFO")
        try:                              # the generation modules import here, not in the worker (see Auto-Rig)
            import kirin_core.diffusion.generate  # noqa: F401
        except ImportError:
            pass                          # the worker reports it in one sentence (takes.generator)
        result = self._result = {"clips": None, "error": None, "msgs": []}
        s, clips_of = self._s, self._clips

        def work():
            try:
                result["clips"] = clips_of(s, result["msgs"].append, prog)
            except _Cancelled:
                pass
            except Exception as exc:  # reported in the main thread
                result["error"] = exc

        self._thread = threading.Thread(target=work, daemon=True)
        self._thread.start()
        self._baked, self._names = [], None
        return self._begin_modal(context)

    def _drop_baked(self):
        for act in self._baked:
            if act.name in bpy.data.actions:
                bpy.data.actions.remove(act)
        self._baked = []

    def modal(self, context, event):
        prog = self._prog
        if event.type == "ESC" and event.value == "PRESS":
            LAST_ESC[:] = [time.perf_counter()]
            prog.cancel = True           # the worker stops at its next sampling step; its result is dropped
            self._stop(context)
            self._drop_baked()
            self.report({"INFO"}, "Generate cancelled; nothing was changed.")
            set_summary(context, "Generate", [f"Generate cancelled after {prog.elapsed:.1f} s; nothing was changed."],
                        "INFO")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if self._thread.is_alive():
            self._show(context, prog.fraction, prog.message)
            return {"RUNNING_MODAL"}
        st = self._result
        if st["error"] is not None or not st["clips"]:
            self._stop(context)
            return self._report_failure(context, st["error"], "Generate", prog.elapsed)
        clips = st["clips"]
        try:
            if self._names is None:      # first tick after sampling: name the takes, show the baking step
                self._names = take_names(self._s["prompt"], self._s["seed"], len(clips))
            elif len(self._baked) < len(clips):     # one take per tick, so the bar moves between them
                k = len(self._baked)
                self._baked.append(self._bake_one(context, self._arm, clips[k], self._names[k], self._s))
            if len(self._baked) < len(clips):
                k = len(self._baked)
                prog.span(self.CORE, 1.0).report(k / len(clips), f"baking take {k + 1}/{len(clips)}")
                self._show(context, prog.fraction, prog.message)
                return {"RUNNING_MODAL"}
            prog.report(1.0, "done")
            self._stop(context)
            for m in st["msgs"]:
                self.report({"INFO"}, m)
            return self._done(context, self._arm, clips, self._baked, self._s, st["msgs"], prog.elapsed)
        except KirinError as exc:
            self._stop(context)
            self._drop_baked()
            self.report({"ERROR"}, str(exc))
            set_summary(context, "Generate", [f"Generate failed after {prog.elapsed:.1f} s:", str(exc)], "ERROR")
            return {"CANCELLED"}


# ---- directing the animal (issue 23): a path, marks, a long sequence, joining and re-doing takes -----------------
# The scene's points (a curve, the marks' Empties) are world positions; the generated motion is decoded on its own
# skeleton and scaled onto the rig's by the leg-length ratio when it is baked (kirin_core.motion.retarget), so a path
# or marks are given to the core in the rig's frame divided by that ratio (:func:`directed_clip`).
PATH_STEP = 0.05            # metres between two of a curve's sampled points
PATH_POINTS = 400           # at most this many (a path is at most 10 s)
MARK_PROP = "kirin_mark"
NEED_TAKE = "Make one of the rig's takes active first (the round button beside it in the Takes list)."


def _rig_skeleton(arm):
    from . import takes
    return takes.armature_skeleton(arm)


def _world_to_rig(arm):
    import numpy as np
    return np.array(arm.matrix_world.inverted(), dtype=np.float64)


def curve_points(obj, depsgraph=None) -> "np.ndarray":
    """(N, 3) world points along the curve's first spline as evaluated (modifiers, Bezier resolution), evenly spaced
    (every :data:`PATH_STEP` m, at least 2)."""
    import numpy as np
    from mathutils.geometry import interpolate_bezier
    depsgraph = depsgraph or bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(depsgraph)
    data = ev.data if getattr(ev, "data", None) is not None else obj.data
    if not len(data.splines):
        raise KirinError(f"The curve {obj.name!r} has no points; draw the path first.")
    sp = data.splines[0]
    pts = []
    if sp.type == "BEZIER":
        bp = list(sp.bezier_points)
        res = max(int(sp.resolution_u), 1) + 1
        pairs = list(zip(bp[:-1], bp[1:])) + ([(bp[-1], bp[0])] if sp.use_cyclic_u and len(bp) > 1 else [])
        for a, b in pairs:
            seg = interpolate_bezier(a.co, a.handle_right, b.handle_left, b.co, res)
            pts.extend(seg if not pts else seg[1:])
        if not pairs:
            pts = [bp[0].co] if bp else []
    else:
        pts = [p.co.xyz for p in sp.points]
        if sp.use_cyclic_u and pts:
            pts.append(pts[0])
    mw = np.array(ev.matrix_world, dtype=np.float64)
    local = np.array([[v[0], v[1], v[2], 1.0] for v in pts], dtype=np.float64).reshape(-1, 4)
    world = (local @ mw.T)[:, :3]
    if len(world) < 2:
        raise KirinError(f"The curve {obj.name!r} needs at least two points to be a path.")
    seg = np.linalg.norm(np.diff(world[:, :2], axis=0), axis=1)
    length = float(seg.sum())
    if length < 1e-4:
        raise KirinError(f"The curve {obj.name!r} has no length on the ground; draw a path that goes somewhere.")
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = int(min(max(round(length / PATH_STEP) + 1, 2), PATH_POINTS))
    u = np.linspace(0.0, length, n)
    return np.stack([np.interp(u, s, world[:, k]) for k in range(3)], 1)


def scene_marks(context) -> list:
    """The scene's marks: (Empty, its timeline marker) for each ``kirin_mark`` Empty whose marker exists, in time."""
    markers = {m.name: m for m in context.scene.timeline_markers}
    marks = [(o, markers[o.name]) for o in context.scene.objects
             if o.type == "EMPTY" and o.get(MARK_PROP) and o.name in markers]
    return sorted(marks, key=lambda om: om[1].frame)


def directed_spec(context, arm, prompt: str, seconds: float, seed: int, guidance, image) -> tuple:
    """The direct spec Generate runs for the Motion panel's path or marks (in the rig's frame), or None; and notes."""
    import math

    import numpy as np
    p = context.scene.kirin
    curve = p.path_curve
    use_marks = p.use_marks
    if curve is None and not use_marks:
        return None, []
    if curve is not None and use_marks:
        raise KirinError("Generate follows a path or hits marks, not both: clear the Path or turn off Use Marks.")
    base = {"prompt": prompt, "seconds": float(seconds), "seed": int(seed)}
    if guidance is not None:
        base["guidance"] = float(guidance)
    if image:
        base["image"] = image
    inv = _world_to_rig(arm)
    notes = []
    if curve is not None:
        pts = curve_points(curve, context.evaluated_depsgraph_get())
        if np.ptp(pts[:, 2]) > 0.05:
            notes.append(f"The path {curve.name!r} is not flat ({np.ptp(pts[:, 2]):.2f} m up and down); Kirin follows "
                         "its projection on the ground.")
        local = np.c_[pts, np.ones(len(pts))] @ inv.T
        return {**base, "path": local[:, :2].round(5).tolist()}, notes
    marks = scene_marks(context)
    if not marks:
        raise KirinError("Use Marks is on but there is no mark with its timeline marker; Add Mark puts one at the 3D "
                         "cursor and the current frame.")
    scene = context.scene
    fps = scene.render.fps / scene.render.fps_base
    from kirin_core.motion.generated import FPS
    frames = max(int(round(float(seconds) * FPS)), 2)
    last = (frames - 1) / FPS
    out = []
    for obj, marker in marks:
        t = (marker.frame - scene.frame_start) / fps
        if t < 0 or t > last + 1e-6:
            raise KirinError(f"The mark {obj.name!r} (frame {marker.frame}, {t:.2f} s) is outside the {seconds:g} s "
                             f"take (frames {scene.frame_start}–{scene.frame_start + int(last * fps)}); move its "
                             "marker or change Seconds.")
        mw = np.array(obj.matrix_world, dtype=np.float64)
        at = inv @ np.r_[mw[:3, 3], 1.0]
        # the Empty's Z rotation (its arrow, laid along −Y by Add Mark, turns with it), less the rig's own turn
        facing = math.degrees(obj.matrix_world.to_euler("XYZ").z - arm.matrix_world.to_euler("XYZ").z)
        facing = (facing + 180.0) % 360.0 - 180.0
        out.append({"time": round(float(t), 5), "at": at[:2].round(5).tolist(), "facing": round(facing, 3)})
    return {**base, "marks": out}, notes


def _scaled_spec(spec: dict, k: float) -> dict:
    """The spec with its ground positions (path points, marks' places, the start) multiplied by ``k``."""
    out = dict(spec)
    if "path" in spec:
        out["path"] = [[x * k, y * k, *rest] for x, y, *rest in spec["path"]]
    if "marks" in spec:
        out["marks"] = [{**m, "at": [m["at"][0] * k, m["at"][1] * k]} if m.get("at") is not None else dict(m)
                        for m in spec["marks"]]
        if "start" in spec:
            out["start"] = [spec["start"][0] * k, spec["start"][1] * k, spec["start"][2]]
    return out


def directed_clip(gen, spec: dict, skeleton=None, clips=None, say=print, progress=None):
    """Run a direct spec (:func:`kirin_core.diffusion.direct.direct`). With the rig's ``skeleton`` a path's or marks'
    ground positions are the rig's: the motion is generated once to learn its body's size, then again with the
    positions divided by the leg-length ratio the bake will scale it by (the same seed; skipped within 2 %), and its
    skeleton's size evened out so the baked root lands on them."""
    import numpy as np
    from kirin_core.diffusion.direct import direct
    report = progress or (lambda f, m: None)
    if skeleton is None or not ("path" in spec or "marks" in spec):
        report(0.0, "generating")
        clip = direct(gen, spec, say=say, clips=clips)
        report(1.0, "generated")
        return clip
    from kirin_core.motion.retarget import leg_length_ratio as ratio
    joints = np.arange(len(skeleton))
    report(0.0, "sizing the motion to the rig")
    clip = direct(gen, spec, say=say, clips=clips)
    s1 = ratio(skeleton, clip.rest_joints, joints)
    if abs(s1 - 1.0) > 0.02:
        report(0.5, "directing the motion")
        clip = direct(gen, _scaled_spec(spec, 1.0 / s1), say=say, clips=clips)
    else:
        s1 = 1.0
    s2 = ratio(skeleton, clip.rest_joints, joints)
    clip.rest_joints = clip.rest_joints * (s2 / s1)          # the bake then scales its root by exactly s1
    report(1.0, "directed")
    return clip


def active_take(context):
    """The selected rig's active action when it is one of its Kirin takes, else None."""
    from . import takes
    arm = kirin_armature(context)
    act = arm.animation_data.action if arm is not None and arm.animation_data else None
    return act if act is not None and act in takes.takes_of(arm) else None


def _no_clip(act) -> str:
    from .takes import no_clip_reason
    return no_clip_reason(act)


class KIRIN_OT_mark_add(bpy.types.Operator):
    """Add a mark: an Empty at the 3D cursor and a timeline marker of the same name at the current frame. With Use
    Marks, Generate has the animal there at that frame, facing the Empty's −Y (rotate it about Z to turn it)"""
    bl_idname = "kirin.mark_add"
    bl_label = "Add Mark"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if scene_props(context) is None:
            return _poll_fail(cls, NO_SCENE)
        return True

    def execute(self, context):
        scene = context.scene
        taken = {o.name for o in bpy.data.objects} | {m.name for m in scene.timeline_markers}
        name = unique_name(f"Mark_{len(scene_marks(context)) + 1}", taken)
        obj = bpy.data.objects.new(name, None)
        obj.empty_display_type = "SINGLE_ARROW"
        obj.empty_display_size = 0.5
        obj.location = scene.cursor.location
        obj.rotation_euler = (1.5707963267948966, 0.0, 0.0)      # the arrow (+Z) lies along −Y: the way it faces
        obj[MARK_PROP] = True
        (context.collection or scene.collection).objects.link(obj)
        marker = scene.timeline_markers.new(name, frame=scene.frame_current)
        scene.kirin.use_marks = True
        self.report({"INFO"}, f"Added {name!r} at frame {marker.frame}; rotate it about Z to set the way it faces.")
        return {"FINISHED"}


class KIRIN_OT_segment_add(bpy.types.Operator):
    """Add a part to the sequence (a prompt and its seconds; Generate Sequence joins the parts into one take)"""
    bl_idname = "kirin.segment_add"
    bl_label = "Add Part"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if scene_props(context) is None:
            return _poll_fail(cls, NO_SCENE)
        return True

    def execute(self, context):
        p = context.scene.kirin
        seg = p.segments.add()
        seg.prompt = p.prompt if len(p.segments) == 1 else ""
        seg.seconds = 3.0
        p.segment_index = len(p.segments) - 1
        return {"FINISHED"}


class KIRIN_OT_segment_remove(bpy.types.Operator):
    """Remove a part of the sequence"""
    bl_idname = "kirin.segment_remove"
    bl_label = "Remove Part"
    bl_options = {"REGISTER", "UNDO"}

    index: bpy.props.IntProperty(name="Part", default=-1, description="-1 = the last part")

    @classmethod
    def poll(cls, context):
        p = scene_props(context)
        if p is None:
            return _poll_fail(cls, NO_SCENE)
        return True if len(p.segments) else _poll_fail(cls, "The sequence has no parts to remove.")

    def execute(self, context):
        p = context.scene.kirin
        i = self.index if 0 <= self.index < len(p.segments) else len(p.segments) - 1
        p.segments.remove(i)
        p.segment_index = min(p.segment_index, max(len(p.segments) - 1, 0))
        return {"FINISHED"}


class _DirectOperator:
    """A directed take made at once (1–3 s): window progress, the new take named readably and made active, the
    summary; errors in one sentence."""
    bl_options = {"REGISTER", "UNDO"}
    _kind = "Direct"
    _verb = "Made"

    model: bpy.props.StringProperty(name="Denoiser", default="", subtype="FILE_PATH", options={"HIDDEN", "SKIP_SAVE"},
                                    description="Denoiser .onnx (scripts); empty = the preferences' or the shipped one")

    @classmethod
    def _poll_rig(cls, context):
        if scene_props(context) is None:
            return None, _poll_fail(cls, NO_SCENE)
        why = busy(context) or (NEED_RIG if kirin_armature(context) is None else None)
        return (None, _poll_fail(cls, why)) if why else (kirin_armature(context), True)

    @classmethod
    def _poll_take(cls, context):
        from . import takes
        arm, ok = cls._poll_rig(context)
        if not ok:
            return None, False
        act = active_take(context)
        if act is None:
            return None, _poll_fail(cls, NEED_TAKE)
        if takes.take_clip(act) is None:
            return None, _poll_fail(cls, _no_clip(act))
        return act, True

    def execute(self, context):
        from kirin_core.diffusion.direct import check_spec
        from . import takes
        wm = context.window_manager
        prog = _Progress()
        msgs = []
        try:
            arm = kirin_armature(context)
            if arm is None:
                raise KirinError(NEED_RIG)
            spec, name, used, frame_start = self._spec(context, arm)
            clips = {}
            for key, act in used.items():
                clips[key] = takes.take_clip(act)
                if clips[key] is None:
                    raise KirinError(_no_clip(act))
            check_spec(spec)
            model = bpy.path.abspath(self.model) if self.model else takes.model_settings()[0]
            wm.progress_begin(0, 1000)
            try:
                report = _sync_progress(context, prog)
                report(0.0, "loading the motion model")
                gen = takes.generator(model)
                report(0.05, "generating")
                clip = directed_clip(gen, spec, None, clips=clips, say=msgs.append,
                                     progress=lambda f, m: report(0.05 + 0.85 * f, m))
                report(0.9, "baking the take")
                prompt = spec.get("prompt") or (clip.captions[0] if clip.captions else "")
                act = takes.bake_take(arm, clip, name, prompt=prompt, source=clip.source,
                                      foot_lock=context.scene.kirin.foot_lock, frame_start=frame_start)
                report(1.0, "done")
            finally:
                wm.progress_end()
            takes.use_take(arm, act)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            set_summary(context, self._kind, [f"{self._kind} failed after {prog.elapsed:.1f} s:", str(exc)], "ERROR")
            return {"CANCELLED"}
        for m in msgs:
            self.report({"INFO"}, m)
        line = f"{self._verb} {act.name!r} ({clip.duration:.1f} s) on {arm.name!r} in {prog.elapsed:.1f} s."
        self.report({"INFO"}, line)
        notes = [m.removeprefix("kirin: ") for m in msgs]
        set_summary(context, self._kind, [line, *notes], "WARNING" if notes else "INFO")
        return {"FINISHED"}


class KIRIN_OT_generate_sequence(_DirectOperator, bpy.types.Operator):
    """Generate the sequence's parts one after another as one take, joined without a seam"""
    bl_idname = "kirin.generate_sequence"
    bl_label = "Generate Sequence"
    _kind, _verb = "Sequence", "Generated the sequence"

    @classmethod
    def poll(cls, context):
        arm, ok = cls._poll_rig(context)
        if not ok:
            return False
        if not len(context.scene.kirin.segments):
            return _poll_fail(cls, "The sequence has no parts yet; add one (+) with its prompt and seconds.")
        return True

    def _spec(self, context, arm):
        p = context.scene.kirin
        segs = []
        for i, seg in enumerate(p.segments):
            text = " ".join(seg.prompt.split())
            if not text:
                raise KirinError(f"Part {i + 1} of the sequence has no prompt; type what the animal does in it.")
            segs.append({"prompt": text, "seconds": float(seg.seconds)})
        spec = {"segments": segs, "seed": int(p.seed), "guidance": float(p.guidance)}
        name = unique_name(f"{take_base(segs[0]['prompt'])}_seq_s{int(p.seed)}", {a.name for a in bpy.data.actions})
        for s in segs:
            remember_prompt(p, s["prompt"])
        return spec, name, {}, context.scene.frame_start


class KIRIN_OT_take_join(_DirectOperator, bpy.types.Operator):
    """Join the active take with another by a generated transition, as a new take (both takes stay)"""
    bl_idname = "kirin.take_join"
    bl_label = "Join With…"
    _kind, _verb = "Join", "Joined"

    then: bpy.props.StringProperty(name="Then", default="", options={"SKIP_SAVE"},
                                   description="The take that follows (empty: the panel's choice)")

    @classmethod
    def poll(cls, context):
        from . import takes
        act, ok = cls._poll_take(context)
        if not ok:
            return False
        if not any(t != act for t in takes.takes_of(kirin_armature(context))):
            return _poll_fail(cls, "The rig has only one take; generate or load a second one to join with.")
        return True

    def _spec(self, context, arm):
        from . import takes
        p = context.scene.kirin
        first = active_take(context)
        if first is None:
            raise KirinError(NEED_TAKE)
        then_name = self.then or p.join_take
        then = bpy.data.actions.get(then_name) if then_name and then_name != "NONE" else None
        if then is None or then not in takes.takes_of(arm):
            raise KirinError("Choose the take to join with (Then) — one of this rig's takes.")
        if then == first:
            raise KirinError(f"{first.name!r} cannot be joined with itself; choose another take as Then.")
        prompt = " ".join(p.join_prompt.split()) or str(then.get("kirin_prompt", ""))
        spec = {"prompt": prompt, "seconds": float(p.join_seconds), "seed": int(p.seed),
                "join": {"first": "a", "then": "b"}}
        name = unique_name(f"{first.name}_then_{then.name}", {a.name for a in bpy.data.actions})
        return spec, name, {"a": first, "b": then}, int(first.frame_range[0])


class KIRIN_OT_take_redo(_DirectOperator, bpy.types.Operator):
    """Re-do a range of the active take (the preview range, or From–To) with a new seed or prompt, keeping the rest,
    as a new take"""
    bl_idname = "kirin.take_redo"
    bl_label = "Re-do Range"
    _kind, _verb = "Re-do", "Re-did a range as"

    @classmethod
    def poll(cls, context):
        act, ok = cls._poll_take(context)
        return bool(ok)

    def _spec(self, context, arm):
        p = context.scene.kirin
        act = active_take(context)
        if act is None:
            raise KirinError(NEED_TAKE)
        a, b = redo_frames(context)
        if b <= a:
            raise KirinError(f"The range to re-do (frames {a}–{b}) is empty; set To after From.")
        scene = context.scene
        fps = scene.render.fps / scene.render.fps_base
        lo, hi = act.frame_range
        if a < lo or b > hi + 1e-6:
            raise KirinError(f"Frames {a}–{b} are not all inside the take {act.name!r} (frames {int(lo)}–{int(hi)}); "
                             "set the range inside it.")
        t0, t1 = (a - lo) / fps, (b - lo) / fps
        prompt = " ".join(p.redo_prompt.split()) or str(act.get("kirin_prompt", ""))
        spec = {"prompt": prompt, "seed": int(p.redo_seed), "redo": {"clip": "take", "from": round(t0, 5),
                                                                     "to": round(t1, 5)}}
        name = unique_name(f"{act.name}_redo_s{int(p.redo_seed)}", {x.name for x in bpy.data.actions})
        return spec, name, {"take": act}, int(lo)


def redo_frames(context) -> tuple[int, int]:
    """The frames Re-do Range re-does: the scene's preview range when it is on, else the panel's From and To."""
    scene = context.scene
    if scene.use_preview_range:
        return int(scene.frame_preview_start), int(scene.frame_preview_end)
    return int(scene.kirin.redo_start), int(scene.kirin.redo_end)


DIRECT_CLASSES = [KIRIN_OT_mark_add, KIRIN_OT_segment_add, KIRIN_OT_segment_remove, KIRIN_OT_generate_sequence,
                  KIRIN_OT_take_join, KIRIN_OT_take_redo]


class KIRIN_OT_prompt_edit(bpy.types.Operator):
    """Edit the whole prompt in a wide box (the sidebar's field cuts long prompts short)"""

    bl_idname = "kirin.prompt_edit"
    bl_label = "Prompt"
    bl_options = {"REGISTER", "UNDO"}

    prompt: bpy.props.StringProperty(name="Prompt", default="", options={"SKIP_SAVE"},
                                     description="What the animal should do, in plain words")

    @classmethod
    def poll(cls, context):
        if scene_props(context) is None:
            return _poll_fail(cls, NO_SCENE)
        return True

    def invoke(self, context, event):
        self.prompt = context.scene.kirin.prompt
        return context.window_manager.invoke_props_dialog(self, width=720)

    def draw(self, context):
        col = self.layout.column()
        col.prop(self, "prompt", text="")
        col.label(text="The text encoder reads about 30 words; say what, how fast, which way.", icon="INFO")

    def execute(self, context):
        context.scene.kirin.prompt = " ".join(self.prompt.split())
        return {"FINISHED"}


class KIRIN_OT_prompt_recent(bpy.types.Operator):
    """Use this recent prompt"""

    bl_idname = "kirin.prompt_recent"
    bl_label = "Use Recent Prompt"
    bl_options = {"REGISTER", "UNDO"}

    index: bpy.props.IntProperty(name="Index", default=0, min=0)

    @classmethod
    def poll(cls, context):
        p = getattr(context.scene, "kirin", None)
        if p is None or not len(p.recent_prompts):
            return _poll_fail(cls, "No recent prompts yet: each Generate adds its prompt here.")
        return True

    @classmethod
    def description(cls, context, properties):
        p = getattr(context.scene, "kirin", None)
        if p is not None and properties.index < len(p.recent_prompts):
            return p.recent_prompts[properties.index].text
        return "Use this recent prompt"

    def execute(self, context):
        p = context.scene.kirin
        if self.index >= len(p.recent_prompts):
            self.report({"ERROR"}, f"There is no recent prompt number {self.index + 1}.")
            return {"CANCELLED"}
        p.prompt = p.recent_prompts[self.index].text
        return {"FINISHED"}


def render_reference(context, obj, size: int = 384) -> str:
    """Render ``obj`` (a mesh, or an armature's skinned meshes) with Workbench from a three-quarter view into the
    add-on's user folder; the scene's camera and render settings are restored afterwards. Returns the PNG path."""
    import os
    import tempfile
    import time

    import numpy as np

    from . import blender_io, render_utils
    meshes = [obj] if obj is not None and obj.type == "MESH" else (skinned_meshes(obj) if obj is not None else [])
    if not meshes:
        raise KirinError(NEED_ANIMAL)
    pts = np.concatenate([blender_io.evaluated_vertices(m) for m in meshes], 0)
    try:
        folder = bpy.utils.extension_path_user(__package__, path="references", create=True)
    except (ValueError, RuntimeError, TypeError):     # not installed as an extension (PyPI bpy, dev checkout)
        folder = os.path.join(tempfile.gettempdir(), "kirin_references")
        os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, f"{meshes[0].name}_{int(time.time() * 1000)}.png")
    scene = context.scene
    r = scene.render
    saved = (scene.camera, r.engine, r.resolution_x, r.resolution_y, r.resolution_percentage, r.filepath,
             r.film_transparent)
    hidden = [o for o in scene.objects if o.type == "MESH" and o not in meshes and not o.hide_render]
    cam = None
    try:
        for o in hidden:
            o.hide_render = True
        r.engine = "BLENDER_WORKBENCH"
        r.resolution_x = r.resolution_y = size
        r.resolution_percentage = 100
        r.film_transparent = False
        cam = render_utils.frame_camera(pts, view_dir=(1.0, -0.8, 0.35), name="KirinReferenceCamera")
        render_utils.render_to(path, overwrite=True)
    finally:
        if cam is not None:
            data = cam.data
            bpy.data.objects.remove(cam)
            bpy.data.cameras.remove(data)
        (scene.camera, r.engine, r.resolution_x, r.resolution_y, r.resolution_percentage, r.filepath,
         r.film_transparent) = saved
        for o in hidden:
            o.hide_render = False
    return path


NEED_ANIMAL = "Select the animal's mesh or its Kirin rig to render a reference image of it."


def _animal(context):
    obj = kirin_target(context)
    if obj is None or obj.type not in ("MESH", "ARMATURE"):
        return None
    if obj.type == "ARMATURE" and (armature_of(obj) is None or not skinned_meshes(obj)):
        return None
    return obj


class KIRIN_OT_render_reference(bpy.types.Operator):
    """Render a reference image of the selected animal (Workbench, three-quarter view) and use it as the
    Motion panel's image"""

    bl_idname = "kirin.render_reference"
    bl_label = "Render Reference"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        if scene_props(context) is None:
            return _poll_fail(cls, NO_SCENE)
        return True if _animal(context) is not None else _poll_fail(cls, NEED_ANIMAL)

    def execute(self, context):
        try:
            path = render_reference(context, _animal(context))
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        context.scene.kirin.image_path = path
        self.report({"INFO"}, f"Reference image: {path}")
        return {"FINISHED"}


def _need_rig(cls, context) -> bool:
    if scene_props(context) is None:
        return _poll_fail(cls, NO_SCENE)
    return True if kirin_armature(context) is not None else _poll_fail(cls, NEED_RIG)


class KIRIN_OT_load_motion(bpy.types.Operator):
    """Load a motion file (Kirin clip .npz or BVH) as a new take on the selected Kirin rig"""

    bl_idname = "kirin.load_motion"
    bl_label = "Load Motion File"
    bl_options = {"REGISTER", "UNDO"}

    filepath: bpy.props.StringProperty(name="File", subtype="FILE_PATH", default="")
    filter_glob: bpy.props.StringProperty(default="*.npz;*.bvh", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        return _need_rig(cls, context)

    def execute(self, context):
        from pathlib import Path

        from . import takes
        p = context.scene.kirin
        try:
            arm = kirin_armature(context)
            if arm is None:
                raise KirinError(NEED_RIG)
            clip = takes.load_motion(bpy.path.abspath(self.filepath))
            name = unique_name(take_base(Path(self.filepath).stem), {a.name for a in bpy.data.actions})
            act = takes.bake_take(arm, clip, name, in_place=p.root_motion == "IN_PLACE",
                                  loop=p.loop, source=self.filepath)
            takes.use_take(arm, act)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Loaded {act.name!r} ({clip.duration:.1f} s).")
        return {"FINISHED"}

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}


class _TakeOperator:
    bl_options = {"REGISTER", "UNDO"}
    action: bpy.props.StringProperty(name="Take", default="")

    @classmethod
    def poll(cls, context):
        return _need_rig(cls, context)

    def _take(self, context):
        arm = kirin_armature(context)
        act = bpy.data.actions.get(self.action)
        if arm is None:
            raise KirinError(NEED_RIG)
        if act is None:
            raise KirinError(f"There is no take named {self.action!r}.")
        return arm, act

    def execute(self, context):
        try:
            arm, act = self._take(context)
            return self.run(context, arm, act)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}


class KIRIN_OT_take_use(_TakeOperator, bpy.types.Operator):
    """Make this take the rig's active action (preview it with the timeline)"""
    bl_idname = "kirin.take_use"
    bl_label = "Use Take"

    def run(self, context, arm, act):
        from . import takes
        takes.use_take(arm, act)
        return {"FINISHED"}


class KIRIN_OT_take_delete(_TakeOperator, bpy.types.Operator):
    """Delete this take"""
    bl_idname = "kirin.take_delete"
    bl_label = "Delete Take"

    def run(self, context, arm, act):
        from . import takes
        takes.delete_take(arm, act)
        return {"FINISHED"}


class KIRIN_OT_take_push_nla(_TakeOperator, bpy.types.Operator):
    """Push this take onto a new NLA track of the rig"""
    bl_idname = "kirin.take_push_nla"
    bl_label = "Push to NLA"

    def run(self, context, arm, act):
        from . import takes
        takes.push_to_nla(arm, act)
        self.report({"INFO"}, f"{act.name!r} is on NLA track {act.name!r}.")
        return {"FINISHED"}


# ---- export ------------------------------------------------------------------------------------------------------
# The format and the engine preset always agree: the Export panel offers only the presets of the chosen format, a
# preset set from a script switches the format to its own (properties._engine_changed), and the file's extension
# follows the format (typing a .fbx/.glb path picks that format). An unsaved .blend has no folder for "//", so Export
# then opens a file browser instead of writing into Blender's working directory.
FORMAT_SUFFIX = {"GLB": ".glb", "FBX": ".fbx"}
_MESH_SUFFIXES = (".glb", ".gltf", ".fbx")


def engine_format(engine: str) -> str | None:
    """The format ("GLB"/"FBX") an engine preset writes (kirin_addon.export.ENGINE_PRESETS); None for Plain."""
    from .export import ENGINE_PRESETS
    preset = ENGINE_PRESETS.get(engine or "none")
    return str(preset["format"]).upper() if preset else None


def engines_for(fmt: str) -> list[str]:
    """The engine choices that make sense for ``fmt``: Plain, then the presets of that format."""
    from .export import ENGINE_PRESETS
    return ["none"] + [k for k, v in ENGINE_PRESETS.items() if str(v["format"]).upper() == fmt.upper()]


def with_format_suffix(path: str, fmt: str) -> str:
    """``path`` with the extension of ``fmt`` (a .glb/.gltf/.fbx one replaced, none added); folders and "" kept."""
    import os
    if not path.strip() or path.endswith(("/", "\\")):
        return path
    root, ext = os.path.splitext(path)
    suffix = FORMAT_SUFFIX[fmt.upper()]
    if ext.lower() in _MESH_SUFFIXES:
        return root + suffix
    return path + suffix


def format_of_path(path: str) -> str | None:
    import os
    ext = os.path.splitext(path)[1].lower()
    return {".glb": "GLB", ".gltf": "GLB", ".fbx": "FBX"}.get(ext)


def export_target(context, filepath: str = "", arm=None) -> tuple[str | None, str | None]:
    """(absolute output file, None), or (None, why not) when no folder the artist chose is known: nothing given, a
    "//" path in an unsaved .blend, or a path relative to Blender's working directory."""
    import os
    p = context.scene.kirin
    raw = (filepath or p.export_path).strip()
    if not raw:
        return None, "No export file chosen yet; Export asks where to save."
    if raw.startswith("//") and not bpy.data.filepath:
        return None, "The .blend is not saved, so '//' has no folder; Export asks where to save."
    path = bpy.path.abspath(raw)
    if not os.path.isabs(path):
        return None, f"{raw!r} is not a full path; Export asks where to save."
    if os.path.isdir(path) or raw.endswith(("/", "\\")):
        path = os.path.join(path, take_base(arm.name if arm is not None else "kirin"))
    return os.path.normpath(with_format_suffix(path, p.export_format)), None


def _blocking_file(path: str) -> str | None:
    """The first ancestor of ``path`` that exists and is not a folder, else None."""
    import os
    probe = os.path.dirname(path)
    while probe and not os.path.exists(probe):
        parent = os.path.dirname(probe)
        if parent == probe:
            return None
        probe = parent
    return probe if probe and not os.path.isdir(probe) else None


class KIRIN_OT_export(bpy.types.Operator):
    """Export the selected Kirin rig and its skinned meshes (glTF or FBX, with the chosen engine preset); asks where
    when no folder was chosen, and before replacing a file"""

    bl_idname = "kirin.export"
    bl_label = "Export"
    bl_options = {"REGISTER"}

    filepath: bpy.props.StringProperty(name="File", subtype="FILE_PATH", default="", options={"SKIP_SAVE"},
                                       description="Empty = the panel's file")
    filter_glob: bpy.props.StringProperty(default="*.glb;*.fbx", options={"HIDDEN"})
    check_existing: bpy.props.BoolProperty(default=True, options={"HIDDEN"})   # the browser marks an existing file
    overwrite: bpy.props.BoolProperty(name="Overwrite", default=False, options={"SKIP_SAVE"},
                                      description="Replace an existing file (from the panel, Export asks first)")
    from_browser: bpy.props.BoolProperty(default=False, options={"HIDDEN", "SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        if scene_props(context) is None:
            return _poll_fail(cls, NO_SCENE)
        return True if kirin_armature(context) is not None else _poll_fail(
            cls, "Select a Kirin rig or its mesh to export it.")

    def invoke(self, context, event):
        import os
        arm = kirin_armature(context)
        path, _ = export_target(context, self.filepath, arm)
        if path is None:                       # no folder the artist chose: ask, next to the .blend or at home
            folder = os.path.dirname(bpy.data.filepath) if bpy.data.filepath else os.path.expanduser("~")
            name = take_base(arm.name if arm is not None else "kirin") + FORMAT_SUFFIX[context.scene.kirin.export_format]
            self.filepath = os.path.join(folder, name)
            self.from_browser = True
            context.window_manager.fileselect_add(self)
            return {"RUNNING_MODAL"}
        self.filepath = path
        if os.path.exists(path) and not self.overwrite:
            self.overwrite = True
            try:
                return context.window_manager.invoke_confirm(
                    self, event, title="Replace the file?", message=f"{path} exists. Replace it?",
                    confirm_text="Replace", icon="WARNING")
            except TypeError:                  # Blender before 4.1: the plain confirmation
                return context.window_manager.invoke_confirm(self, event)
        return self.execute(context)

    def execute(self, context):
        import os

        from . import export
        p = context.scene.kirin
        made = []
        try:
            arm = kirin_armature(context)
            if arm is None:
                raise KirinError("Select a Kirin rig or its mesh to export it.")
            if self.from_browser and format_of_path(self.filepath) and format_of_path(self.filepath) != p.export_format:
                p.export_format = format_of_path(self.filepath)      # a .fbx chosen in the browser means FBX
            path, why = export_target(context, self.filepath, arm)
            if path is None:
                raise KirinError(why.replace("Export asks where to save", "choose an export file"))
            ef = engine_format(p.export_engine)
            if ef is not None and ef != p.export_format:
                label = export.ENGINE_PRESETS[p.export_engine]["label"]
                raise KirinError(f"The {label} preset writes {ef}; choose Format {ef} or another engine.")
            blocker = _blocking_file(path)
            if blocker is not None:
                raise KirinError(f"Cannot write {path}: {blocker} is not a folder.")
            overwrite = self.overwrite or self.from_browser      # the browser showed the existing file in red
            if os.path.exists(path) and not overwrite:
                raise KirinError(f"{path} already exists; Export from the panel asks before replacing it "
                                 "(scripts: overwrite=True).")
            folder = os.path.dirname(path)
            probe = folder
            while probe and not os.path.exists(probe):
                made.append(probe)
                probe = os.path.dirname(probe)
            if made:
                try:
                    os.makedirs(folder, exist_ok=True)
                except OSError as exc:
                    made = []
                    raise KirinError(f"Cannot create the folder {folder}: {exc.strerror or exc}.") from None
            out = export.export_asset(path, fmt=p.export_format.lower(), engine=p.export_engine,
                                      overwrite=overwrite, objects=[arm, *skinned_meshes(arm)],
                                      bone_names=p.export_bone_names,
                                      ground=None if p.export_ground == "none" else p.export_ground)
        except KirinError as exc:
            for d in made:                      # a folder made for a file that was not written goes again
                try:
                    os.rmdir(d)
                except OSError:
                    break
            self.report({"ERROR"}, str(exc))
            set_summary(context, "Export", [str(exc)], "ERROR")
            return {"CANCELLED"}
        raw = (self.filepath or p.export_path).strip()
        p.export_path = bpy.path.relpath(str(out)) if raw.startswith("//") and bpy.data.filepath else str(out)
        lines = [f"Wrote {out}."]
        if p.export_bone_names != "smal":
            lines.append(f"Bone map: {out.with_suffix('.bonemap.json').name}.")
        if made:
            lines.append(f"Created the folder {folder}.")
        for line in lines:
            self.report({"INFO"}, line)
        set_summary(context, "Export", lines, "INFO")
        return {"FINISHED"}


class KIRIN_OT_import_mesh(bpy.types.Operator):
    """Import a mesh file (GLB/glTF/OBJ/FBX/PLY/STL) as one mesh object, ready for Auto-Rig"""

    bl_idname = "kirin.import_mesh"
    bl_label = "Import Mesh"
    bl_options = {"REGISTER", "UNDO"}

    filepath: bpy.props.StringProperty(name="File", subtype="FILE_PATH", default="")
    filter_glob: bpy.props.StringProperty(default="*.glb;*.gltf;*.obj;*.fbx;*.ply;*.stl", options={"HIDDEN"})
    strip_rig: bpy.props.BoolProperty(name="Replace File's Rig", default=True)

    def execute(self, context):
        from .import_mesh import import_mesh_file
        try:
            obj = import_mesh_file(bpy.path.abspath(self.filepath), strip_rig=self.strip_rig,
                                   rig_hint="tick \u201cReplace File's Rig\u201d")
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        for o in context.view_layer.objects:
            o.select_set(False)
        obj.select_set(True)
        context.view_layer.objects.active = obj
        self.report({"INFO"}, f"Imported {obj.name!r}: {len(obj.data.vertices):,} vertices.")
        return {"FINISHED"}

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}


class KIRIN_OT_rodin_mesh(_ModalProgress, bpy.types.Operator):
    """Send the reference image to Hyper3D Rodin (online; needs an API key in the add-on preferences) and import the
    mesh it generates, ready for Auto-Rig. Esc cancels"""

    bl_idname = "kirin.rodin_mesh"
    bl_label = "Generate Mesh with Rodin"
    bl_options = {"REGISTER", "UNDO"}
    _kind = "Rodin"

    filepath: bpy.props.StringProperty(name="Image", subtype="FILE_PATH", default="",
                                       description="Picture of the animal (PNG/JPEG/WebP); empty = the Asset "
                                                   "panel's reference image")
    api_url: bpy.props.StringProperty(name="Rodin API", default="", options={"HIDDEN", "SKIP_SAVE"},
                                      description="Base URL of the Rodin API (scripts, tests); empty = Hyper3D's")
    poll_interval: bpy.props.FloatProperty(name="Poll Interval", default=5.0, min=0.01, max=120.0,
                                           options={"HIDDEN", "SKIP_SAVE"},
                                           description="Seconds between status requests")
    timeout: bpy.props.FloatProperty(name="Timeout", default=600.0, min=0.1, max=7200.0,
                                     options={"HIDDEN", "SKIP_SAVE"},
                                     description="Give up when Rodin has not finished after this many seconds")

    @classmethod
    def poll(cls, context):
        from . import rodin
        why = rodin.unavailable()
        if why is not None:
            return _poll_fail(cls, why[0])
        if busy(context):
            return _poll_fail(cls, busy(context))
        if context.scene is None:
            return _poll_fail(cls, "There is no scene to import the mesh into.")
        return True

    def _settings(self, context):
        from . import rodin
        props = getattr(context.scene, "kirin", None)
        image = self.filepath or (props.image_path if props is not None else "")
        return rodin.settings(image, self.api_url, self.poll_interval, self.timeout)

    def _finish(self, context, path, image):
        from . import rodin
        obj = rodin.import_result(path, image)
        for o in context.view_layer.objects:
            o.select_set(False)
        obj.select_set(True)
        context.view_layer.objects.active = obj
        self.report({"INFO"}, f"Imported the Rodin mesh {obj.name!r} ({len(obj.data.vertices):,} vertices); "
                              "Auto-Rig it next.")
        return {"FINISHED"}

    # -- synchronous path (background mode, scripts) ----------------------------------------------------------------
    def execute(self, context):
        from . import rodin
        wm = context.window_manager
        try:
            s = self._settings(context)
            wm.progress_begin(0, 100)
            try:
                path = rodin.download(**s, progress=lambda f, m: wm.progress_update(int(100 * f)))
            finally:
                wm.progress_end()
            return self._finish(context, path, s["image"])
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}

    # -- interactive path: the requests run in a worker thread, the UI stays live, Esc cancels -----------------------
    def invoke(self, context, event):
        if bpy.app.background:
            return self.execute(context)
        from . import rodin
        try:
            s = self._settings(context)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self._image = s["image"]
        self._t0 = time.perf_counter()
        self._job = rodin.RodinJob(s).start()
        return self._begin_modal(context)

    def modal(self, context, event):
        job = self._job
        if event.type == "ESC" and event.value == "PRESS":
            job.cancel()                 # the worker stops at its next check; a request in flight is dropped
            self._stop(context)
            self.report({"INFO"}, "Rodin cancelled; nothing was imported.")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        self._show(context, job.fraction, job.message)
        if job.running:
            return {"RUNNING_MODAL"}
        self._stop(context)
        if job.error is not None or job.path is None:
            return self._report_failure(context, job.error, "Rodin", time.perf_counter() - self._t0)
        try:
            return self._finish(context, job.path, self._image)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}


CLASSES = [KIRIN_OT_add_template, KIRIN_OT_import_mesh, KIRIN_OT_rodin_mesh, KIRIN_OT_auto_rig, KIRIN_OT_generate,
           KIRIN_OT_prompt_edit, KIRIN_OT_prompt_recent, KIRIN_OT_render_reference, KIRIN_OT_load_motion,
           KIRIN_OT_take_use, KIRIN_OT_take_delete, KIRIN_OT_take_push_nla, KIRIN_OT_export, *DIRECT_CLASSES]
