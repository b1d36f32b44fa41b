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


class _ModalProgress:
    """The modal half shared by the long operators (Auto-Rig, Generate, Rodin): a 0.1 s timer drives the progress bar
    and the status line while the work runs in a worker thread; ``_stop`` takes all of it down again."""

    def _begin_modal(self, context) -> set:
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _stop(self, context) -> None:
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)

    @staticmethod
    def _show(context, percent: int, text: str) -> None:
        """One timer tick's feedback: the progress bar and the status line."""
        context.window_manager.progress_update(int(percent))
        context.workspace.status_text_set(f"Kirin {text} (Esc to cancel)")

    def _report_failure(self, err, what: str) -> set:
        """The worker's error as one sentence (a KirinError says it itself); the operator is cancelled."""
        from ._core import core
        if isinstance(err, core("errors").KirinError):
            msg = str(err)
        else:
            msg = f"{what} failed: {type(err).__name__}: {err}"
        self.report({"ERROR"}, msg)
        return {"CANCELLED"}


class KIRIN_OT_auto_rig(_ModalProgress, bpy.types.Operator):
    """Fit the quadruped template to the selected mesh (or to an imported file) and rig it: a 35-bone armature at the
    fitted joints, vertex groups from transferred skin weights and an Armature modifier. Esc cancels"""

    # When the fit says the rig is unusable (kirin_core.rig.verdict), the mesh is left untouched — no armature,
    # groups or modifier — and the one-sentence reason is stored on it (``Object.kirin_rig_refusal``) for the Asset
    # panel, which offers "Rig Anyway" (this operator with ``force``). A mesh imported by this operator for the rig
    # stays in the scene, unrigged, with the reason, so that Rig Anyway can rig it. A successful rig clears the reason.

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
    force: bpy.props.BoolProperty(name="Rig Anyway", default=False, options={"SKIP_SAVE"},
                                  description="Rig the mesh even when the fit says the rig is unusable")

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
        try:
            arm = autorig.apply_rig(obj, rig, force=self.force)
        except autorig.RigRefused as exc:
            return self._refused(context, obj, str(exc))
        if hasattr(obj, "kirin_rig_refusal"):
            obj.kirin_rig_refusal = ""
        forced = arm.get("kirin_forced")
        if forced:
            self.report({"WARNING"}, f"Rigged anyway: {forced}")
        for w in autorig.rig_warnings(rig, context.scene):
            self.report({"WARNING"}, w)
        for o in context.view_layer.objects:
            o.select_set(False)
        arm.select_set(True)
        context.view_layer.objects.active = arm
        self.report({"INFO"}, f"Rigged {obj.name!r}: fit residual {100 * rig.fit.residual:.1f} % of body length, "
                              f"confidence {rig.fit.confidence:.2f}.")
        return {"FINISHED"}

    def _refused(self, context, obj, reason: str) -> set:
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
        return {"FINISHED"} if imported else {"CANCELLED"}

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
        return self._begin_modal(context)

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
        self._show(context, 100 * st["fraction"], f"Auto-Rig: {100 * st['fraction']:.0f} % — {st['message']}")
        if self._thread.is_alive():
            return {"RUNNING_MODAL"}
        self._stop(context)
        if st["error"] is not None or st["rig"] is None:
            self._discard_import()
            return self._report_failure(st["error"], "Auto-Rig")
        try:
            return self._finish(context, self._obj, st["rig"])
        except KirinError as exc:
            self._discard_import()
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}


# ---- motion: Generate, takes, export -----------------------------------------------------------------------------
def kirin_armature(context):
    """The Kirin armature the user means: the active armature, or the armature of the active skinned mesh."""
    from .blender_io import JOINT_NAMES
    obj = context.active_object
    if obj is not None and obj.type == "MESH":
        mod = next((m for m in obj.modifiers if m.type == "ARMATURE" and m.object is not None), None)
        obj = mod.object if mod is not None else obj.parent
    if obj is None or obj.type != "ARMATURE" or not all(n in obj.data.bones for n in JOINT_NAMES):
        return None
    return obj


def skinned_meshes(arm):
    return [o for o in arm.children if o.type == "MESH"] + [
        o for o in bpy.data.objects if o.type == "MESH" and o.parent != arm
        and any(m.type == "ARMATURE" and m.object == arm for m in o.modifiers)]


class KIRIN_OT_generate(_ModalProgress, bpy.types.Operator):
    """Generate motion from the prompt (and the reference image) and bake each variation as a new take on the
    selected Kirin rig. Esc cancels"""

    bl_idname = "kirin.generate"
    bl_label = "Generate"
    bl_options = {"REGISTER", "UNDO"}

    prompt: bpy.props.StringProperty(name="Prompt", default="", description="Empty = the panel's prompt")
    seconds: bpy.props.FloatProperty(name="Seconds", default=0.0, description="0 = the panel's length")
    model: bpy.props.StringProperty(name="Denoiser", default="", subtype="FILE_PATH", options={"HIDDEN", "SKIP_SAVE"},
                                    description="Denoiser .onnx (scripts); empty = the preferences' or the shipped one")

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def _settings(self, context):
        from ._core import core
        KirinError = core("errors").KirinError
        p = context.scene.kirin
        arm = kirin_armature(context)
        if arm is None:
            raise KirinError("Select a Kirin rig (Auto-Rig a mesh or Add Template first).")
        prompt = " ".join((self.prompt or p.prompt).split())
        image = bpy.path.abspath(p.image_path) if p.use_image and p.image_path.strip() else None
        if p.use_image and not image:           # no picture given: render one of the animal
            image = render_reference(context, arm)
            p.image_path = image
        if image:
            import os
            if not os.path.isfile(image):
                raise KirinError(f"The image {image} does not exist.")
        if not prompt and not image:
            raise KirinError("The prompt is empty; type what the animal should do.")
        from .takes import model_settings
        return arm, dict(prompt=prompt, image=image, seconds=self.seconds or p.seconds, seed=p.seed,
                         guidance=p.guidance, flight_guidance=p.jump_guidance, variations=p.variations,
                         model=bpy.path.abspath(self.model) if self.model else model_settings()[0])

    def _bake(self, context, arm, clips, s):
        from . import takes
        p = context.scene.kirin
        base = "_".join(s["prompt"].split()[:4]) or "image"
        first = None
        for k, clip in enumerate(clips):
            name = f"{base}_s{s['seed']}" + (f"_v{k}" if len(clips) > 1 else "")
            act = takes.bake_take(arm, clip, name, in_place=p.root_motion == "IN_PLACE", loop=p.loop,
                                  prompt=s["prompt"], foot_lock=p.foot_lock)
            first = first or act
        takes.use_take(arm, first)
        self.report({"INFO"}, f"Generated {len(clips)} take(s) of {clips[0].duration:.1f} s on {arm.name!r}.")
        return {"FINISHED"}

    def execute(self, context):
        from . import takes
        from ._core import core
        KirinError = core("errors").KirinError
        try:
            arm, s = self._settings(context)
            clips = takes.generate_clips(**s, say=lambda m: self.report({"INFO"}, m))
            return self._bake(context, arm, clips, s)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}

    def invoke(self, context, event):
        if bpy.app.background:
            return self.execute(context)
        import threading
        import time

        from . import takes
        from ._core import core
        KirinError = core("errors").KirinError
        try:
            self._arm, self._s = self._settings(context)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        state = self._state = {"clips": None, "error": None, "t0": time.perf_counter(), "msgs": []}
        s = self._s

        def work():
            try:
                state["clips"] = takes.generate_clips(**s, say=state["msgs"].append)
            except Exception as exc:  # reported in the main thread
                state["error"] = exc

        self._thread = threading.Thread(target=work, daemon=True)
        self._thread.start()
        return self._begin_modal(context)

    def modal(self, context, event):
        import time

        from ._core import core
        KirinError = core("errors").KirinError
        if event.type == "ESC":
            self._stop(context)          # the worker finishes on its own; its result is dropped
            self.report({"INFO"}, "Generate cancelled; nothing was changed.")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        st = self._state
        el = time.perf_counter() - st["t0"]
        self._show(context, min(99, 100 * el / (el + 3.0)), f"Generate: {el:.1f} s — sampling motion")
        if self._thread.is_alive():
            return {"RUNNING_MODAL"}
        self._stop(context)
        for m in st["msgs"]:
            self.report({"INFO"}, m)
        err = st["error"]
        if err is not None or not st["clips"]:
            return self._report_failure(err, "Generate")
        try:
            return self._bake(context, self._arm, st["clips"], self._s)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}


def render_reference(context, obj, size: int = 384) -> str:
    """Render ``obj`` (a mesh, or an armature's skinned meshes) with Workbench from a three-quarter view into the
    add-on's user folder; the scene's camera and render settings are restored afterwards. Returns the PNG path."""
    import os
    import tempfile
    import time

    import numpy as np

    from . import blender_io, render_utils
    from ._core import core
    KirinError = core("errors").KirinError
    meshes = [obj] if obj is not None and obj.type == "MESH" else (skinned_meshes(obj) if obj is not None else [])
    if not meshes:
        raise KirinError("Select the animal's mesh (or its Kirin rig) to render a reference image of it.")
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


class KIRIN_OT_render_reference(bpy.types.Operator):
    """Render a reference image of the selected animal (Workbench, three-quarter view) and use it as the
    Motion panel's image"""

    bl_idname = "kirin.render_reference"
    bl_label = "Render Reference"
    bl_options = {"REGISTER"}

    def execute(self, context):
        from ._core import core
        try:
            path = render_reference(context, context.active_object)
        except core("errors").KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        context.scene.kirin.image_path = path
        self.report({"INFO"}, f"Reference image: {path}")
        return {"FINISHED"}


class KIRIN_OT_load_motion(bpy.types.Operator):
    """Load a motion file (Kirin clip .npz or BVH) as a new take on the selected Kirin rig"""

    bl_idname = "kirin.load_motion"
    bl_label = "Load Motion File"
    bl_options = {"REGISTER", "UNDO"}

    filepath: bpy.props.StringProperty(name="File", subtype="FILE_PATH", default="")
    filter_glob: bpy.props.StringProperty(default="*.npz;*.bvh", options={"HIDDEN"})

    def execute(self, context):
        from pathlib import Path

        from . import takes
        from ._core import core
        KirinError = core("errors").KirinError
        p = context.scene.kirin
        try:
            arm = kirin_armature(context)
            if arm is None:
                raise KirinError("Select a Kirin rig (Auto-Rig a mesh or Add Template first).")
            clip = takes.load_motion(bpy.path.abspath(self.filepath))
            act = takes.bake_take(arm, clip, Path(self.filepath).stem, in_place=p.root_motion == "IN_PLACE",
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

    def _take(self, context):
        from ._core import core
        KirinError = core("errors").KirinError
        arm = kirin_armature(context)
        act = bpy.data.actions.get(self.action)
        if arm is None:
            raise KirinError("Select a Kirin rig first.")
        if act is None:
            raise KirinError(f"There is no take named {self.action!r}.")
        return arm, act

    def execute(self, context):
        from ._core import core
        try:
            arm, act = self._take(context)
            return self.run(context, arm, act)
        except core("errors").KirinError as exc:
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


class KIRIN_OT_export(bpy.types.Operator):
    """Export the selected Kirin rig and its skinned meshes (glTF or FBX, with the chosen engine preset)"""

    bl_idname = "kirin.export"
    bl_label = "Export"
    bl_options = {"REGISTER"}

    filepath: bpy.props.StringProperty(name="File", subtype="FILE_PATH", default="",
                                       description="Empty = the panel's file")
    overwrite: bpy.props.BoolProperty(name="Overwrite", default=True)

    def execute(self, context):
        from . import export
        from ._core import core
        KirinError = core("errors").KirinError
        p = context.scene.kirin
        try:
            arm = kirin_armature(context)
            if arm is None:
                raise KirinError("Select a Kirin rig to export.")
            path = bpy.path.abspath(self.filepath or p.export_path)
            if not path.strip() or path.startswith("//"):
                raise KirinError("Choose an export file (save the .blend first to use a relative path).")
            out = export.export_asset(path, fmt=p.export_format.lower(), engine=p.export_engine,
                                      overwrite=self.overwrite, objects=[arm, *skinned_meshes(arm)])
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Wrote {out}.")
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
        from ._core import core
        from .import_mesh import import_mesh_file
        try:
            obj = import_mesh_file(bpy.path.abspath(self.filepath), strip_rig=self.strip_rig)
        except core("errors").KirinError as exc:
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
            cls.poll_message_set(why[0])
            return False
        return context.scene is not None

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
        from ._core import core
        KirinError = core("errors").KirinError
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
        from ._core import core
        KirinError = core("errors").KirinError
        try:
            s = self._settings(context)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self._image = s["image"]
        self._job = rodin.RodinJob(s).start()
        return self._begin_modal(context)

    def modal(self, context, event):
        from ._core import core
        KirinError = core("errors").KirinError
        job = self._job
        if event.type == "ESC":
            job.cancel()                 # the worker stops at its next check; a request in flight is dropped
            self._stop(context)
            self.report({"INFO"}, "Rodin cancelled; nothing was imported.")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        self._show(context, 100 * job.fraction, f"Rodin: {100 * job.fraction:.0f} % — {job.message}")
        if job.running:
            return {"RUNNING_MODAL"}
        self._stop(context)
        if job.error is not None or job.path is None:
            return self._report_failure(job.error, "Rodin")
        try:
            return self._finish(context, job.path, self._image)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}


CLASSES = [KIRIN_OT_add_template, KIRIN_OT_import_mesh, KIRIN_OT_rodin_mesh, KIRIN_OT_auto_rig, KIRIN_OT_generate,
           KIRIN_OT_render_reference, KIRIN_OT_load_motion, KIRIN_OT_take_use, KIRIN_OT_take_delete, KIRIN_OT_take_push_nla, KIRIN_OT_export]
