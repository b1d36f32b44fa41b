"""Directing the animal: a Path curve or marks from the timeline turned into a direct spec, prompt sequences, and
the Takes panel's Join and Re-do (each one take through :func:`kirin_core.diffusion.direct.direct`).
"""
from __future__ import annotations

import bpy

from kirin_core.errors import KirinError, Note

from .common import (_NeedsScene, _poll_fail, _Progress, _sync_progress, busy, kirin_armature, NEED_RIG, NO_SCENE,
                     remember_prompt, scene_props, set_summary, take_base, unique_name)


# ---- directing the animal (issue 23): a path, marks, a long sequence, joining and re-doing takes -----------------
# The scene's points (a curve, the marks' Empties) are world positions; the generated motion is decoded on its own
# skeleton and scaled onto the rig's by the leg-length ratio when it is baked (kirin_core.motion.retarget), so a path
# or marks are given to the core in the rig's frame divided by that ratio (:func:`directed_clip`).
PATH_STEP = 0.05            # metres between two of a curve's sampled points
PATH_POINTS = 400           # at most this many (a path is at most 10 s)
MARK_PROP = "kirin_mark"
NEED_TAKE = "Make one of the rig's takes active first (the round button beside it in the Takes list)."


def _rig_skeleton(arm):
    from .. import takes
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
        if p.path_own_pace:                 # kirin_core.diffusion.direct.prompt_pace_seconds times it
            base.pop("seconds")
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
        clip = direct(gen, spec, say=say, clips=clips, lock=False)
        report(1.0, "generated")
        return clip
    from kirin_core.motion.retarget import leg_length_ratio as ratio
    joints = np.arange(len(skeleton))
    report(0.0, "sizing the motion to the rig")
    clip = direct(gen, spec, say=say, clips=clips, lock=False)
    s1 = ratio(skeleton, clip.rest_joints, joints)
    if abs(s1 - 1.0) > 0.02:
        report(0.5, "directing the motion")
        clip = direct(gen, _scaled_spec(spec, 1.0 / s1), say=say, clips=clips, lock=False)
    else:
        s1 = 1.0
    s2 = ratio(skeleton, clip.rest_joints, joints)
    clip.rest_joints = clip.rest_joints * (s2 / s1)          # the bake then scales its root by exactly s1
    clip.paw_targets = None               # (positions on the skeleton before that; the contacts still hold)
    report(1.0, "directed")
    return clip


def active_take(context):
    """The selected rig's active action when it is one of its Kirin takes, else None."""
    from .. import takes
    arm = kirin_armature(context)
    act = arm.animation_data.action if arm is not None and arm.animation_data else None
    return act if act is not None and act in takes.takes_of(arm) else None


def _no_clip(act) -> str:
    from ..takes import no_clip_reason
    return no_clip_reason(act)


class KIRIN_OT_mark_add(_NeedsScene, bpy.types.Operator):
    """Add a mark: an Empty at the 3D cursor and a timeline marker of the same name at the current frame. With Use
    Marks, Generate has the animal there at that frame, facing the Empty's −Y (rotate it about Z to turn it)"""
    bl_idname = "kirin.mark_add"
    bl_label = "Add Mark"
    bl_options = {"REGISTER", "UNDO"}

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


class KIRIN_OT_segment_add(_NeedsScene, bpy.types.Operator):
    """Add a part to the sequence (a prompt and its seconds; Generate Sequence joins the parts into one take)"""
    bl_idname = "kirin.segment_add"
    bl_label = "Add Part"
    bl_options = {"REGISTER", "UNDO"}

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
        from .. import takes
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
        from .. import takes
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
        warned = any(not isinstance(m, Note) for m in msgs)        # a Note only tells how the request was read
        set_summary(context, self._kind, [line, *notes], "WARNING" if warned else "INFO")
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
        from .. import takes
        act, ok = cls._poll_take(context)
        if not ok:
            return False
        if not any(t != act for t in takes.takes_of(kirin_armature(context))):
            return _poll_fail(cls, "The rig has only one take; generate or load a second one to join with.")
        return True

    def _spec(self, context, arm):
        from .. import takes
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


CLASSES = [KIRIN_OT_mark_add, KIRIN_OT_segment_add, KIRIN_OT_segment_remove, KIRIN_OT_generate_sequence,
                  KIRIN_OT_take_join, KIRIN_OT_take_redo]
