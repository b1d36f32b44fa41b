"""The "Kirin" tab of the 3D viewport's sidebar (N panel): Asset, Motion, Takes, Export (DESIGN.md §8), and Your
Rig with its Bone Map (Kirin motion on the user's own armature, issue 19 §2).

Each panel says what Kirin will act on (:func:`kirin_addon.operators.kirin_target`), why a greyed button is greyed
(the operator's poll sentence, repeated as a line), a running job's progress bar, and the last run's summary until
the next run."""
from __future__ import annotations

import bpy


def _arm(context):
    from .operators import kirin_armature
    return kirin_armature(context)


def _wrap_width(context) -> int:
    """Characters that fit on one line of the sidebar."""
    region = getattr(context, "region", None)
    width = region.width if region is not None and region.width > 1 else 300
    prefs = getattr(context, "preferences", None)
    scale = (prefs.system.ui_scale if prefs is not None else 1.0) or 1.0
    return max(20, int(width / (7.6 * scale)) - 3)        # (paths and names are wider than prose)


def _field_chars(context) -> int:
    """Characters a one-line text field beside two icon buttons shows before Blender cuts it in the middle."""
    region = getattr(context, "region", None)
    width = region.width if region is not None and region.width > 1 else 300
    prefs = getattr(context, "preferences", None)
    scale = (prefs.system.ui_scale if prefs is not None else 1.0) or 1.0
    return max(10, int((width - 80 * scale) / (6.2 * scale)))


def _wrapped(layout, context, text: str, icon: str = "NONE") -> None:
    import textwrap
    col = layout.column(align=True)
    for k, line in enumerate(textwrap.wrap(text, _wrap_width(context), break_on_hyphens=False) or [""]):
        col.label(text=line, icon=icon if k == 0 else "BLANK1" if icon != "NONE" else "NONE")


def draw_progress(layout, kind: str) -> bool:
    """The running job's bar (when it is ``kind``); True when drawn. ``UILayout.progress`` is Blender 4.0+; before,
    a text bar."""
    from .operators import JOB, busy
    if not JOB or JOB.get("kind") != kind or busy() is None:
        return False
    box = layout.box()
    f = float(JOB["fraction"])
    text = f"{100 * f:.0f} % — {JOB['message']}"
    if hasattr(box, "progress"):
        box.progress(factor=f, type="BAR", text=text)
    else:
        from .operators import progress_bar_text
        box.label(text=progress_bar_text(f))
        box.label(text=JOB["message"])
    box.label(text="Esc cancels", icon="CANCEL")
    return True


_LEVEL_ICON = {"INFO": "CHECKMARK", "WARNING": "ERROR", "ERROR": "CANCEL"}


def draw_summary(layout, context, kinds: tuple) -> None:
    """The last run's summary (time, confidence, warnings) while it is one of ``kinds``."""
    p = context.scene.kirin
    if p.last_kind not in kinds or not p.last_summary.strip():
        return
    box = layout.box()
    box.alert = p.last_level == "ERROR"
    lines = p.last_summary.split("\n")
    _wrapped(box, context, lines[0], _LEVEL_ICON.get(p.last_level, "INFO"))
    for line in lines[1:]:
        _wrapped(box, context, line, "DOT")


def poll_reason(op_cls, context) -> str | None:
    """``op_cls.poll``'s sentence when it would grey the button (drawn under it), else None."""
    from .operators import POLL_WHY
    try:
        ok = op_cls.poll(context)
    except Exception:  # noqa: BLE001 — drawing must not fail on a poll
        return None
    return None if ok else POLL_WHY.get(op_cls.bl_idname, "Not available here.")


def _main_button(layout, context, op_cls, text: str, icon: str) -> None:
    """A panel's main action: a tall button and, when it is greyed, the reason under it."""
    row = layout.row()
    row.scale_y = 1.2
    row.operator(op_cls.bl_idname, text=text, icon=icon)
    why = poll_reason(op_cls, context)
    if why:
        _wrapped(layout, context, why, "INFO")


class _KirinPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Kirin"


class KIRIN_PT_asset(_KirinPanel, bpy.types.Panel):
    bl_idname = "KIRIN_PT_asset"
    bl_label = "Asset"

    def draw(self, context):
        from . import operators
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        props = context.scene.kirin
        draw_asset_box(layout, context)
        obj = operators.kirin_target(context)
        refusal = getattr(obj, "kirin_rig_refusal", "") if obj is not None and obj.type == "MESH" else ""
        if refusal:
            _draw_refusal(layout, context, refusal)
        row = layout.row(align=True)
        row.operator("kirin.import_mesh", text="Import…", icon="IMPORT")
        row.operator("kirin.auto_rig", text="Auto-Rig", icon="ARMATURE_DATA")
        if not draw_progress(layout, "Auto-Rig"):
            draw_summary(layout, context, ("Auto-Rig", "Rodin"))
        layout.separator()
        col = layout.column(align=True)
        col.prop(props, "preset")
        col.operator("kirin.add_template", text="Add Template", icon="ADD")
        row = layout.row(align=True)
        row.prop(props, "image_path", text="Reference")
        row.operator("kirin.render_reference", text="", icon="RENDER_STILL")
        # Optional online mesh source: greyed out (its tooltip says why) while offline or without a key.
        from . import rodin
        col = layout.column(align=True)
        col.operator("kirin.rodin_mesh", text="Generate Mesh with Rodin", icon="URL")
        why = rodin.unavailable()
        if why is not None:
            col.label(text=why[1], icon="INFO")
        draw_progress(layout, "Rodin")


def asset_state(context) -> tuple[str, str, str | None]:
    """(what the Asset box says, its icon, the hint under it or None): what Kirin will act on."""
    from . import operators
    obj = operators.kirin_target(context)
    if obj is None:
        n = len(operators._selected(context))
        what = "Nothing selected" if n == 0 else f"{n} objects selected"
        return what, "INFO", "Select the animal's mesh or a Kirin rig"
    arm = operators.armature_of(obj)
    if arm is not None:
        meshes = operators.skinned_meshes(arm)
        conf = arm.get("kirin_rig_confidence")
        text = f"Rig: {arm.name}" + (f" ({meshes[0].name})" if len(meshes) == 1 else "")
        hint = f"Rig confidence {float(conf):.2f}" if conf is not None else None
        return text, "ARMATURE_DATA", hint
    if obj.type == "MESH":
        text = f"Mesh: {obj.name} ({len(obj.data.vertices):,} vertices)"
        problem = operators.rig_target_problem(context)
        return text, "MESH_DATA", problem
    return f"{obj.name} ({obj.type.lower()})", "QUESTION", "Select the animal's mesh or a Kirin rig"


def draw_asset_box(layout, context) -> None:
    text, icon, hint = asset_state(context)
    box = layout.box()
    box.label(text=text, icon=icon)
    if hint:
        _wrapped(box, context, hint)


def _draw_refusal(layout, context, reason: str) -> None:
    """Why Auto-Rig did not rig the active mesh, wrapped to the sidebar's width, and the Rig Anyway button."""
    box = layout.box()
    box.alert = True
    col = box.column(align=True)
    col.label(text="Not rigged", icon="ERROR")
    _wrapped(col, context, reason)
    op = box.operator("kirin.auto_rig", text="Rig Anyway", icon="ARMATURE_DATA")
    op.force = True


class KIRIN_MT_recent_prompts(bpy.types.Menu):
    bl_idname = "KIRIN_MT_recent_prompts"
    bl_label = "Recent Prompts"

    def draw(self, context):
        layout = self.layout
        rec = context.scene.kirin.recent_prompts
        if not len(rec):
            layout.label(text="No recent prompts yet", icon="INFO")
        for i, item in enumerate(rec):
            text = item.text if len(item.text) <= 90 else item.text[:87] + "…"
            layout.operator("kirin.prompt_recent", text=text).index = i


class KIRIN_PT_motion(_KirinPanel, bpy.types.Panel):
    bl_idname = "KIRIN_PT_motion"
    bl_label = "Motion"

    def draw(self, context):
        from . import operators
        layout = self.layout
        props = context.scene.kirin
        # the whole prompt, wrapped, when the field would cut it; the field, a wide editor and the recent prompts
        if len(props.prompt) > _field_chars(context):
            box = layout.box()
            _wrapped(box, context, props.prompt)
        row = layout.row(align=True)
        row.prop(props, "prompt", text="")
        row.operator("kirin.prompt_edit", text="", icon="GREASEPENCIL")
        row.menu("KIRIN_MT_recent_prompts", text="", icon="RECOVER_LAST")
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.prop(props, "use_image")
        col = layout.column(align=True)
        col.prop(props, "seconds")
        col.prop(props, "guidance")
        col.prop(props, "jump_guidance")
        col.prop(props, "seed")
        col.prop(props, "variations")
        col.prop(props, "candidates")
        row = layout.row(align=True)
        row.use_property_split = False
        row.prop(props, "root_motion", expand=True)
        layout.prop(props, "loop")
        layout.prop(props, "foot_lock")
        draw_direct(layout, context)
        scene = context.scene
        layout.label(text=f"Scene: {scene.render.fps / scene.render.fps_base:g} fps", icon="TIME")
        row = layout.row(align=True)
        row.scale_y = 1.4
        row.operator("kirin.generate", text="Generate", icon="PLAY")       # greyed by its poll, which says why
        why = poll_reason(operators.KIRIN_OT_generate, context)
        if why and not operators.busy():
            _wrapped(layout, context, why, "INFO")
        if not draw_progress(layout, "Generate"):
            draw_summary(layout, context, ("Generate",))
        layout.operator("kirin.load_motion", text="Load Motion File…", icon="FILE_MOVIE")
        draw_sequence(layout, context)


def draw_direct(layout, context) -> None:
    """Where Generate takes the animal: along a curve, or onto the marks (the Empties with timeline markers)."""
    from . import operators
    props = context.scene.kirin
    box = layout.box()
    box.prop(props, "path_curve")
    row = box.row()
    row.enabled = props.path_curve is not None           # (greyed without a path: its tooltip says what it does)
    row.prop(props, "path_own_pace")
    if props.path_curve is not None:
        pace = "at the prompt's pace" if props.path_own_pace else f"over {props.seconds:g} s"
        box.label(text=f"Follows {props.path_curve.name} {pace}", icon="CURVE_PATH")
    row = box.row(align=True)
    row.prop(props, "use_marks")
    row.operator("kirin.mark_add", text="Add Mark", icon="MARKER_HLT")
    marks = operators.scene_marks(context)
    if props.use_marks:
        scene = context.scene
        fps = scene.render.fps / scene.render.fps_base
        if marks:
            for obj, marker in marks:
                box.label(text=f"{obj.name}: frame {marker.frame} "
                               f"({(marker.frame - scene.frame_start) / fps:.2f} s)", icon="DOT")
        else:
            _wrapped(box, context, "No marks yet: Add Mark puts one at the 3D cursor and the current frame", "INFO")
        if props.path_curve is not None:
            _wrapped(box, context, "Clear the Path or turn off Use Marks: Generate does one of them", "ERROR")


def draw_sequence(layout, context) -> None:
    """The long sequence: parts (prompt, seconds) joined into one take by Generate Sequence."""
    from . import operators
    props = context.scene.kirin
    box = layout.box()
    row = box.row(align=True)
    total = sum(seg.seconds for seg in props.segments)
    row.label(text=f"Sequence ({len(props.segments)} parts, {total:g} s)" if len(props.segments) else "Sequence",
              icon="SEQUENCE")
    row.operator("kirin.segment_add", text="", icon="ADD")
    for i, seg in enumerate(props.segments):
        row = box.row(align=True)
        row.prop(seg, "prompt", text="")
        sub = row.row(align=True)
        sub.ui_units_x = 3.5
        sub.prop(seg, "seconds", text="")
        row.operator("kirin.segment_remove", text="", icon="X").index = i
    box.operator("kirin.generate_sequence", text="Generate Sequence", icon="PLAY")
    why = poll_reason(operators.KIRIN_OT_generate_sequence, context)
    if why and not operators.busy():
        _wrapped(box, context, why, "INFO")
    draw_summary(box, context, ("Sequence",))


class KIRIN_PT_takes(_KirinPanel, bpy.types.Panel):
    bl_idname = "KIRIN_PT_takes"
    bl_label = "Takes"

    def draw(self, context):
        from . import takes
        layout = self.layout
        arm = _arm(context)
        if arm is None:
            layout.label(text="Select a Kirin rig or its mesh", icon="INFO")
            return
        items = takes.takes_of(arm)
        if not items:
            layout.label(text="No takes yet: Generate or load one", icon="INFO")
            return
        active = arm.animation_data.action if arm.animation_data else None
        col = layout.column(align=True)
        for act in items:
            row = col.row(align=True)
            op = row.operator("kirin.take_use", text="", icon="RADIOBUT_ON" if act == active else "RADIOBUT_OFF",
                              emboss=False)
            op.action = act.name
            row.prop(act, "name", text="")
            row.operator("kirin.take_push_nla", text="", icon="NLA_PUSHDOWN").action = act.name
            row.operator("kirin.take_delete", text="", icon="TRASH").action = act.name
        row = layout.row(align=True)
        row.operator("screen.animation_play", text="Preview", icon="PLAY")
        row.operator("screen.frame_jump", text="", icon="REW").end = False
        draw_take_edits(layout, context)


def draw_take_edits(layout, context) -> None:
    """Join the active take with another; re-do a range of it (each a new take)."""
    from . import operators
    props = context.scene.kirin
    layout.use_property_split = True
    layout.use_property_decorate = False
    box = layout.box()
    box.label(text="Join With…", icon="AUTOMERGE_ON")
    box.prop(props, "join_take")
    box.prop(props, "join_seconds")
    box.prop(props, "join_prompt", text="Prompt")
    box.operator("kirin.take_join", text="Join With…", icon="AUTOMERGE_ON")
    why = poll_reason(operators.KIRIN_OT_take_join, context)
    if why:
        _wrapped(box, context, why, "INFO")
    box = layout.box()
    box.label(text="Re-do Range", icon="FILE_REFRESH")
    scene = context.scene
    if scene.use_preview_range:
        box.label(text=f"Preview range: frames {scene.frame_preview_start}–{scene.frame_preview_end}", icon="PREVIEW_RANGE")
    else:
        col = box.column(align=True)
        col.prop(props, "redo_start")
        col.prop(props, "redo_end")
    box.prop(props, "redo_prompt", text="Prompt")
    box.prop(props, "redo_seed", text="Seed")
    box.operator("kirin.take_redo", text="Re-do Range", icon="FILE_REFRESH")
    why = poll_reason(operators.KIRIN_OT_take_redo, context)
    if why:
        _wrapped(box, context, why, "INFO")
    draw_summary(layout, context, ("Join", "Re-do"))


class KIRIN_PT_export(_KirinPanel, bpy.types.Panel):
    bl_idname = "KIRIN_PT_export"
    bl_label = "Export"

    def draw(self, context):
        import os

        from . import operators
        from .export import ENGINE_PRESETS
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        props = context.scene.kirin
        layout.prop(props, "export_format", expand=True)
        # only the presets of the chosen format (the format and the preset always agree)
        split = layout.split(factor=0.4, align=True)
        split.alignment = "RIGHT"
        split.label(text="Engine")
        row = split.row(align=True)
        row.use_property_split = False
        for key in operators.engines_for(props.export_format):
            label = "Plain" if key == "none" else ENGINE_PRESETS[key]["label"]
            row.prop_enum(props, "export_engine", key, text=label)
        arm, own = operators.export_armature(context)
        if arm is not None and not own:
            _wrapped(layout, context, f"{arm.name} is your own rig: its bone names are kept, with no ground bone "
                     "(the two settings below are for Kirin rigs)", "INFO")
        layout.prop(props, "export_bone_names")
        target, _ = operators.export_target(context, "", arm)
        bonemap = os.path.splitext(os.path.basename(target))[0] + ".bonemap.json" if target else "<file>.bonemap.json"
        _wrapped(layout, context, "Keeps the joints' SMAL names (LLeg1…)" if props.export_bone_names == "smal" else
                 f"Writes {bonemap} beside it (SMAL joint → bone name)", "BLANK1")
        layout.prop(props, "export_ground")
        _wrapped(layout, context, {"none": "Top bone: root, at the pelvis",
                                   "root_motion": "A 'ground' bone on the floor under the pelvis carries the travel",
                                   "in_place": "A 'ground' bone on the floor under the pelvis; travel removed"}
                 [props.export_ground], "BLANK1")
        layout.prop(props, "export_path")
        path, why = operators.export_target(context, "", arm)
        if path is not None:
            _wrapped(layout, context, f"→ {path}" + (" (exists: Export asks before replacing it)"
                                                     if os.path.exists(path) else ""), "FILE")
        else:
            _wrapped(layout, context, why, "INFO")
        _main_button(layout, context, operators.KIRIN_OT_export, "Export", "EXPORT")
        draw_summary(layout, context, ("Export",))


class KIRIN_PT_user_rig(_KirinPanel, bpy.types.Panel):
    """Kirin motion on the user's own armature: Map Bones, then bake a Kirin take or a motion file onto its bones."""
    bl_idname = "KIRIN_PT_user_rig"
    bl_label = "Your Rig"

    def draw(self, context):
        from . import operators, user_rig
        layout = self.layout
        arm = operators.user_armature(context)
        if arm is None:
            _wrapped(layout, context, operators.user_rig_problem(context) or operators.NEED_USER_RIG, "INFO")
            return
        box = layout.box()
        box.label(text=f"Armature: {arm.name} ({len(arm.data.bones)} bones)", icon="ARMATURE_DATA")
        if user_rig.has_bone_map(arm):
            mapped = sum(1 for b in user_rig.stored_joints(arm).values() if b)
            edited = len(user_rig.edited_joints(arm))
            box.label(text=f"{mapped}/{len(arm.data.kirin_bone_map.joints)} joints mapped" +
                      (f", {edited} corrected" if edited else ""), icon="CHECKMARK")
        layout.operator("kirin.map_bones", text="Map Bones" if not user_rig.has_bone_map(arm) else "Map Bones Again",
                        icon="BONE_DATA")
        if user_rig.has_bone_map(arm):
            settings = arm.data.kirin_bone_map
            row = layout.row(align=True)
            row.prop(settings, "bake_source", expand=True)
            if settings.bake_source == "TAKE":
                layout.prop_search(settings, "bake_take", bpy.data, "actions", text="Take")
            else:
                layout.prop(settings, "bake_file", text="File")
            _main_button(layout, context, operators.KIRIN_OT_bake_onto_rig, "Bake onto Rig", "ACTION")
        draw_summary(layout, context, ("Map Bones", "Bake"))


def bone_map_groups() -> list[tuple[str, tuple[str, ...]]]:
    """The 35 joints of the bone map in the order a rigger reads a quadruped: spine, front legs, hind legs, neck and
    head (every joint not in another group), tail."""
    from kirin_core.body.skeleton import JOINT_NAMES
    from kirin_core.motion.bone_map import LEG_JOINTS, SPINE_JOINTS, TAIL_JOINTS
    front, hind = LEG_JOINTS["LF"] + LEG_JOINTS["RF"], LEG_JOINTS["LB"] + LEG_JOINTS["RB"]
    grouped = set(SPINE_JOINTS) | set(front) | set(hind) | set(TAIL_JOINTS)
    return [("Spine", SPINE_JOINTS), ("Front Legs", front), ("Hind Legs", hind),
            ("Neck and Head", tuple(j for j in JOINT_NAMES if j not in grouped)), ("Tail", TAIL_JOINTS)]


class KIRIN_PT_bone_map(_KirinPanel, bpy.types.Panel):
    """The user rig's bone map: each Kirin joint with the rig's bone that plays it, editable (a bone search field)."""
    bl_idname = "KIRIN_PT_bone_map"
    bl_label = "Bone Map"
    bl_parent_id = "KIRIN_PT_user_rig"

    def draw(self, context):
        from . import operators, user_rig
        layout = self.layout
        arm = operators.user_armature(context)
        if arm is None or not user_rig.has_bone_map(arm):
            layout.label(text="Map Bones first" if arm is not None else "Select your own armature", icon="INFO")
            return
        rows = {row.joint: row for row in arm.data.kirin_bone_map.joints}
        layout.operator("kirin.bone_map_reset", text="Reset to Automatic", icon="FILE_REFRESH")
        for title, joints in bone_map_groups():
            col = layout.column(align=True)
            col.label(text=title)
            for joint in joints:
                row = rows.get(joint)
                if row is None:
                    continue
                split = col.split(factor=0.4, align=True)
                edited = row.bone != row.auto
                split.label(text=joint if row.bone else f"{joint} (unmapped)",
                            icon="GREASEPENCIL" if edited else "BONE_DATA" if row.bone else "X")
                split.prop_search(row, "bone", arm.data, "bones", text="")


CLASSES = [KIRIN_MT_recent_prompts, KIRIN_PT_asset, KIRIN_PT_motion, KIRIN_PT_takes, KIRIN_PT_export,
           KIRIN_PT_user_rig, KIRIN_PT_bone_map]
