"""The Asset panel's operators: Add Template, Import…, Hyper3D Rodin and Auto-Rig."""
from __future__ import annotations

import time

import bpy

from kirin_core.errors import KirinError

from .. import blender_io
from . import common
from .common import (_ModalProgress, _poll_fail, _Progress, _sync_progress, busy, kirin_target,
                     rig_target_problem, set_summary)


class KIRIN_OT_add_template(bpy.types.Operator):
    """Add the Kirin quadruped template as a rigged mesh (35-bone armature, vertex groups, Armature modifier),
    standing on the floor at the 3D cursor"""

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
        from kirin_core.pipeline import template_asset

        props = getattr(context.scene, "kirin", None)
        preset = (self.preset or (props.preset if props else "")).strip()
        try:
            asset = template_asset(preset)
            if context.object is not None and context.object.mode != "OBJECT":
                bpy.ops.object.mode_set(mode="OBJECT")
            arm, mesh = blender_io.template_objects(asset, collection=context.collection)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        cursor = context.scene.cursor.location
        arm.location = cursor
        blender_io.make_active(arm, context.view_layer)
        self.report({"INFO"}, f"Added {asset.name}: {len(asset.vertices)} vertices, 35 bones.")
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
        if why is None and not common.scripted():   # scripts may pass a file to import instead of a selection
            why = rig_target_problem(context)
        return True if why is None else _poll_fail(cls, why)

    # -- shared steps ---------------------------------------------------------------------------------------------
    def _target(self, context):
        from ..import_mesh import import_mesh_file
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
        from .. import autorig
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
        blender_io.make_active(arm, context.view_layer)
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
            blender_io.make_active(obj, context.view_layer)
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
        from .. import autorig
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
        from .. import autorig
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

        self._applying = False
        return self._start_worker(context, result, "rig", lambda: autorig.compute_rig_from_mesh(
            mesh, model=model, mode=mode, progress=prog.span(0, core_share).report))

    def modal(self, context, event):
        running = self._tick(context, event, "Auto-Rig", self._discard_import, esc=not self._applying)
        if running is not None:
            return running
        prog = self._prog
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


class KIRIN_OT_import_mesh(bpy.types.Operator):
    """Import a mesh file (GLB/glTF/OBJ/FBX/PLY/STL) as one mesh object, ready for Auto-Rig"""

    bl_idname = "kirin.import_mesh"
    bl_label = "Import Mesh"
    bl_options = {"REGISTER", "UNDO"}

    filepath: bpy.props.StringProperty(name="File", subtype="FILE_PATH", default="")
    filter_glob: bpy.props.StringProperty(default="*.glb;*.gltf;*.obj;*.fbx;*.ply;*.stl", options={"HIDDEN"})
    strip_rig: bpy.props.BoolProperty(name="Replace File's Rig", default=True)

    def execute(self, context):
        from ..import_mesh import import_mesh_file
        try:
            obj = import_mesh_file(bpy.path.abspath(self.filepath), strip_rig=self.strip_rig,
                                   rig_hint="tick \u201cReplace File's Rig\u201d")
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        blender_io.make_active(obj, context.view_layer)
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
        from .. import rodin
        why = rodin.unavailable()
        if why is not None:
            return _poll_fail(cls, why[0])
        if busy(context):
            return _poll_fail(cls, busy(context))
        if context.scene is None:
            return _poll_fail(cls, "There is no scene to import the mesh into.")
        return True

    def _settings(self, context):
        from .. import rodin
        props = getattr(context.scene, "kirin", None)
        image = self.filepath or (props.image_path if props is not None else "")
        return rodin.settings(image, self.api_url, self.poll_interval, self.timeout)

    def _finish(self, context, path, image):
        from .. import rodin
        obj = rodin.import_result(path, image)
        blender_io.make_active(obj, context.view_layer)
        self.report({"INFO"}, f"Imported the Rodin mesh {obj.name!r} ({len(obj.data.vertices):,} vertices); "
                              "Auto-Rig it next.")
        return {"FINISHED"}

    # -- synchronous path (background mode, scripts) ----------------------------------------------------------------
    def execute(self, context):
        from .. import rodin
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
        from .. import rodin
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


CLASSES = [KIRIN_OT_add_template, KIRIN_OT_import_mesh, KIRIN_OT_rodin_mesh, KIRIN_OT_auto_rig]
