"""The Motion panel's operators: Generate (prompt + image, or a path / marks through :mod:`.directing`), the
prompt editor, recent prompts and the reference-image render.
"""
from __future__ import annotations

import time

import bpy

from kirin_core.errors import KirinError, Note

from .common import (_ModalProgress, _NeedsScene, _poll_fail, _Progress, armature_of, busy, kirin_armature,
                     kirin_target, NEED_RIG, NO_SCENE, remember_prompt, scene_props, set_summary, skinned_meshes,
                     take_names)
from .directing import _rig_skeleton, directed_clip, directed_spec, scene_marks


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
        """The Kirin rig and the run's settings: ``request`` (the :class:`~kirin_core.request.GenerationRequest`,
        checked as it is made), the model, and for a path or marks the direct spec."""
        from kirin_core.request import GenerationRequest
        p = context.scene.kirin
        arm = kirin_armature(context)
        if arm is None:
            raise KirinError(NEED_RIG)
        image = bpy.path.abspath(p.image_path) if p.use_image and p.image_path.strip() else None
        if p.use_image and not image:           # no picture given: render one of the animal
            image = render_reference(context, arm)
            p.image_path = image
        request = GenerationRequest(prompt=self.prompt or p.prompt, image=image, seconds=self.seconds or p.seconds,
                                    seed=p.seed, guidance=p.guidance, variations=p.variations,
                                    flight_guidance=p.jump_guidance, candidates=p.candidates)
        from ..takes import model_settings
        s = dict(request=request, prompt=request.prompt, image=request.image, seconds=request.seconds,
                 seed=request.seed, guidance=request.guidance, variations=request.variations,
                 model=bpy.path.abspath(self.model) if self.model else model_settings()[0])
        spec, notes = directed_spec(context, arm, request.prompt, request.seconds, request.seed, request.guidance,
                                    request.image)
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
        from kirin_core.pipeline import generate
        from .. import takes
        prog.span(0, 1).report(0.0, "loading the motion model")
        gen = takes.generator(s["model"])
        if s.get("spec") is not None:
            prog.report(cls.LOAD, "directing the motion")
            clip = directed_clip(gen, s["spec"], s["skeleton"], say=say,
                                 progress=prog.span(cls.LOAD, cls.CORE).report)
            return [clip]
        prog.report(cls.LOAD, "encoding the prompt")
        clips, _ = generate(s["request"], gen, say=say, progress=prog.span(cls.LOAD, cls.CORE).report,
                            lock=False)                  # the take is foot-locked once, on the rig (bake_take)
        return clips

    def _bake_one(self, context, arm, clip, name, s) -> object:
        from .. import takes
        p = context.scene.kirin
        if s.get("spec") is not None:     # (a path or marks in the scene: travel kept, not looped)
            return takes.bake_take(arm, clip, name, prompt=s["prompt"], foot_lock=p.foot_lock,
                                   frame_start=s["frame_start"], source=clip.source)
        return takes.bake_take(arm, clip, name, in_place=p.root_motion == "IN_PLACE", loop=p.loop,
                               prompt=s["prompt"], foot_lock=p.foot_lock)

    def _done(self, context, arm, clips, actions, s, msgs, elapsed) -> set:
        from .. import takes
        takes.use_take(arm, actions[0])
        names = ", ".join(a.name for a in actions)
        line = f"Generated {len(clips)} take(s) of {clips[0].duration:.1f} s on {arm.name!r} in {elapsed:.1f} s."
        self.report({"INFO"}, line)
        notes = [*s.get("notes", []), *(m.removeprefix("kirin: ") for m in msgs)]
        warned = bool(s.get("notes")) or any(not isinstance(m, Note) for m in msgs)   # a Note only tells the reading
        set_summary(context, "Generate", [line, f"Takes: {names}", s.get("said", ""), *notes],
                    "WARNING" if warned else "INFO")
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
                self.report({"INFO"} if isinstance(m, Note) else {"WARNING"}, m)
            return self._done(context, arm, clips, actions, s, msgs, prog.elapsed)
        except KirinError as exc:
            self.report({"ERROR"}, str(exc))
            set_summary(context, "Generate", [f"Generate failed after {prog.elapsed:.1f} s:", str(exc)], "ERROR")
            return {"CANCELLED"}

    def invoke(self, context, event):
        if bpy.app.background:
            return self.execute(context)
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

        self._baked, self._names = [], None
        return self._start_worker(context, result, "clips", lambda: clips_of(s, result["msgs"].append, prog))

    def _drop_baked(self):
        for act in self._baked:
            if act.name in bpy.data.actions:
                bpy.data.actions.remove(act)
        self._baked = []

    def modal(self, context, event):
        running = self._tick(context, event, "Generate", self._drop_baked)
        if running is not None:
            return running
        prog = self._prog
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
                self.report({"INFO"} if isinstance(m, Note) else {"WARNING"}, m)
            return self._done(context, self._arm, clips, self._baked, self._s, st["msgs"], prog.elapsed)
        except KirinError as exc:
            self._stop(context)
            self._drop_baked()
            self.report({"ERROR"}, str(exc))
            set_summary(context, "Generate", [f"Generate failed after {prog.elapsed:.1f} s:", str(exc)], "ERROR")
            return {"CANCELLED"}


class KIRIN_OT_prompt_edit(_NeedsScene, bpy.types.Operator):
    """Edit the whole prompt in a wide box (the sidebar's field cuts long prompts short)"""

    bl_idname = "kirin.prompt_edit"
    bl_label = "Prompt"
    bl_options = {"REGISTER", "UNDO"}

    prompt: bpy.props.StringProperty(name="Prompt", default="", options={"SKIP_SAVE"},
                                     description="What the animal should do, in plain words")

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

    from .. import blender_io, render_utils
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


CLASSES = [KIRIN_OT_generate, KIRIN_OT_prompt_edit, KIRIN_OT_prompt_recent, KIRIN_OT_render_reference]
