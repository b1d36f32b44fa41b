"""Kirin's operators. Each one reports bad input in one sentence through ``self.report`` and supports undo.

What they act on (:func:`kirin_target`): the active object when it is selected, else the one selected object — never
an active object the artist cannot see selected. Every operator that can be greyed out says why in its tooltip
(``poll_message_set``; the panels repeat the sentence where it helps). The long ones (Auto-Rig, Generate, Rodin) run
their work in a worker thread with real progress (:class:`_ModalProgress`): a fraction of the work done, shown as the
panel's progress bar, Blender's window progress and the status text, updated every 0.1 s; Esc cancels at once. The
last run's summary (time, confidence, warnings) stays on the scene for the panels (``scene.kirin.last_*``).

One module per panel, on :mod:`.common` (what Kirin acts on, polls, the one job at a time, take names):
:mod:`.assets` (Add Template, Import…, Rodin, Auto-Rig), :mod:`.motion` (Generate, prompts, reference image),
:mod:`.directing` (path, marks, sequences, Join, Re-do), :mod:`.take_actions` (Load Motion and the take list),
:mod:`.exporting` (Export) and :mod:`.user_rig` (Map Bones, Reset to Automatic, Bake Take onto Rig: Kirin motion on
the user's own armature). :data:`CLASSES` is their operators in registration order (``kirin_addon.register``
registers it between the properties and the panels, and unregisters in reverse); the names below are what the
panels, the properties and scripts use.
"""
from __future__ import annotations

from . import assets, directing, exporting, motion, take_actions, user_rig
from .assets import (KIRIN_OT_add_template, KIRIN_OT_auto_rig, KIRIN_OT_import_mesh, KIRIN_OT_rodin_mesh)
from .common import (_Progress, _selected, armature_of, busy, JOB, kirin_armature, kirin_target, LAST_ESC, LAST_TRACE,
                     NEED_MESH, NEED_RIG, NO_SCENE, POLL_WHY, progress_bar_text, RECENT_PROMPTS, remember_prompt,
                     rig_object, rig_target_problem, scene_props, scripted, set_summary, skinned_meshes, take_base,
                     take_names, unique_name)
from .directing import (active_take, curve_points, directed_clip, directed_spec, KIRIN_OT_generate_sequence,
                        KIRIN_OT_mark_add, KIRIN_OT_segment_add, KIRIN_OT_segment_remove, KIRIN_OT_take_join,
                        KIRIN_OT_take_redo, NEED_TAKE, redo_frames, scene_marks)
from .exporting import (engine_format, engines_for, export_armature, export_target, format_of_path, FORMAT_SUFFIX,
                        KIRIN_OT_export, with_format_suffix)
from .motion import (KIRIN_OT_generate, KIRIN_OT_prompt_edit, KIRIN_OT_prompt_recent, KIRIN_OT_render_reference,
                     render_reference)
from .take_actions import (KIRIN_OT_load_motion, KIRIN_OT_take_delete, KIRIN_OT_take_push_nla, KIRIN_OT_take_use)
from .user_rig import (KIRIN_OT_bake_onto_rig, KIRIN_OT_bone_map_reset, KIRIN_OT_map_bones, NEED_USER_RIG,
                       user_armature, user_rig_problem)

CLASSES = [*assets.CLASSES, *motion.CLASSES, *take_actions.CLASSES, *exporting.CLASSES, *directing.CLASSES,
           *user_rig.CLASSES]

__all__ = ["CLASSES", "FORMAT_SUFFIX", "JOB", "KIRIN_OT_add_template", "KIRIN_OT_auto_rig", "KIRIN_OT_bake_onto_rig",
           "KIRIN_OT_bone_map_reset", "KIRIN_OT_export", "KIRIN_OT_map_bones", "NEED_USER_RIG",
           "KIRIN_OT_generate", "KIRIN_OT_generate_sequence", "KIRIN_OT_import_mesh", "KIRIN_OT_load_motion",
           "KIRIN_OT_mark_add", "KIRIN_OT_prompt_edit", "KIRIN_OT_prompt_recent", "KIRIN_OT_render_reference",
           "KIRIN_OT_rodin_mesh", "KIRIN_OT_segment_add", "KIRIN_OT_segment_remove", "KIRIN_OT_take_delete",
           "KIRIN_OT_take_join", "KIRIN_OT_take_push_nla", "KIRIN_OT_take_redo", "KIRIN_OT_take_use", "LAST_ESC",
           "LAST_TRACE", "NEED_MESH", "NEED_RIG", "NEED_TAKE", "NO_SCENE", "POLL_WHY", "RECENT_PROMPTS", "_Progress",
           "_selected", "active_take", "armature_of", "busy", "curve_points", "directed_clip", "directed_spec",
           "engine_format", "engines_for", "export_armature", "export_target", "format_of_path", "kirin_armature",
           "kirin_target",
           "progress_bar_text", "redo_frames", "remember_prompt", "render_reference", "rig_object", "rig_target_problem",
           "scene_marks", "scene_props", "scripted", "set_summary", "skinned_meshes", "take_base", "take_names",
           "unique_name", "user_armature", "user_rig_problem", "with_format_suffix"]
