"""Kirin's operators. Each one reports bad input in one sentence through ``self.report`` and supports undo."""
from __future__ import annotations

import bpy


class KIRIN_OT_add_template(bpy.types.Operator):
    """Add the Kirin quadruped template as a rigged mesh (35-bone armature, vertex groups, Armature modifier)"""

    bl_idname = "kirin.add_template"
    bl_label = "Add Template"
    bl_options = {"REGISTER", "UNDO"}

    preset: bpy.props.StringProperty(name="Preset", default="", description="Shape preset; empty = the scene's")

    def execute(self, context):
        from ._core import core
        from . import blender_io

        KirinError = core("errors").KirinError
        props = getattr(context.scene, "kirin", None)
        preset = (self.preset or (props.preset if props else "")).strip()
        try:
            model = core("body.model").load_default_model()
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


class _Cancelled(Exception):
    pass


class KIRIN_OT_auto_rig(bpy.types.Operator):
    """Fit the quadruped template to the selected mesh (or to an imported file) and rig it: a 35-bone armature at the
    fitted joints, vertex groups from transferred skin weights and an Armature modifier. Esc cancels"""

    bl_idname = "kirin.auto_rig"
    bl_label = "Auto-Rig"
    bl_options = {"REGISTER", "UNDO"}

    filepath: bpy.props.StringProperty(name="File", subtype="FILE_PATH", default="",
                                       description="Import this mesh file first (GLB/glTF/OBJ/FBX/PLY/STL); "
                                                   "empty = rig the active object")
    strip_rig: bpy.props.BoolProperty(name="Replace File's Rig", default=False,
                                      description="When the imported file has its own rig, drop it from the copy")
    mode: bpy.props.EnumProperty(name="Weights", default="clean", items=[
        ("clean", "Clean", "The paper's kNN transfer plus the region constraint against bleeding between legs"),
        ("paper", "Paper", "Exactly the paper's kNN transfer (k = 10, inverse squared distance)")])

    # -- shared steps ---------------------------------------------------------------------------------------------
    def _target(self, context):
        from .import_mesh import import_mesh_file
        self._imported = None
        if self.filepath:
            self._imported = import_mesh_file(bpy.path.abspath(self.filepath), strip_rig=self.strip_rig)
            return self._imported
        return context.active_object

    def _discard_import(self):
        if getattr(self, "_imported", None) is not None and self._imported.name in bpy.data.objects:
            bpy.data.objects.remove(self._imported)
        self._imported = None

    def _finish(self, context, obj, rig):
        from . import autorig
        arm = autorig.apply_rig(obj, rig)
        for w in rig.warnings:
            self.report({"WARNING"}, w)
        for o in context.view_layer.objects:
            o.select_set(False)
        arm.select_set(True)
        context.view_layer.objects.active = arm
        self.report({"INFO"}, f"Rigged {obj.name!r}: fit residual {100 * rig.fit.residual:.1f} % of body length, "
                              f"confidence {rig.fit.confidence:.2f}.")
        return {"FINISHED"}

    # -- synchronous path (background mode, scripts) ----------------------------------------------------------------
    def execute(self, context):
        from . import autorig
        from ._core import core
        KirinError = core("errors").KirinError
        wm = context.window_manager
        try:
            obj = self._target(context)
            mesh = autorig.rig_input(obj)
            wm.progress_begin(0, 100)
            try:
                rig = autorig.compute_rig_from_mesh(mesh, mode=self.mode,
                                                    progress=lambda f, m: wm.progress_update(int(100 * f)))
            finally:
                wm.progress_end()
            return self._finish(context, obj, rig)
        except KirinError as exc:
            self._discard_import()
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}

    # -- interactive path: the fit runs in a worker thread, the UI stays live, Esc cancels ---------------------------
    def invoke(self, context, event):
        if bpy.app.background:
            return self.execute(context)
        import threading

        from . import autorig
        from ._core import core
        KirinError = core("errors").KirinError
        try:
            self._obj = self._target(context)
            mesh = autorig.rig_input(self._obj)
        except KirinError as exc:
            self._discard_import()
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self._state = {"fraction": 0.0, "message": "starting", "cancel": False, "rig": None, "error": None}
        state = self._state
        mode = self.mode

        def progress(fraction, message):
            state["fraction"], state["message"] = fraction, message
            if state["cancel"]:
                raise _Cancelled()

        def work():
            try:
                state["rig"] = autorig.compute_rig_from_mesh(mesh, mode=mode, progress=progress)
            except _Cancelled:
                pass
            except Exception as exc:  # reported in the main thread
                state["error"] = exc

        self._thread = threading.Thread(target=work, daemon=True)
        self._thread.start()
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _stop(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)

    def modal(self, context, event):
        from ._core import core
        KirinError = core("errors").KirinError
        if event.type == "ESC":
            self._state["cancel"] = True
            self._thread.join()
            self._stop(context)
            self._discard_import()
            self.report({"INFO"}, "Auto-Rig cancelled; nothing was changed.")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        st = self._state
        context.window_manager.progress_update(int(100 * st["fraction"]))
        context.workspace.status_text_set(f"Kirin Auto-Rig: {100 * st['fraction']:.0f} % — {st['message']} "
                                          "(Esc to cancel)")
        if self._thread.is_alive():
            return {"RUNNING_MODAL"}
        self._stop(context)
        if st["error"] is not None or st["rig"] is None:
            self._discard_import()
            err = st["error"]
            msg = str(err) if isinstance(err, KirinError) else f"Auto-Rig failed: {type(err).__name__}: {err}"
            self.report({"ERROR"}, msg)
            return {"CANCELLED"}
        try:
            return self._finish(context, self._obj, st["rig"])
        except KirinError as exc:
            self._discard_import()
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}


CLASSES = [KIRIN_OT_add_template, KIRIN_OT_auto_rig]
