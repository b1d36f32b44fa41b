"""Writing rigged, animated assets out of Blender — glTF (GLB) and FBX, plain or with an engine preset — atomically.

Engine presets (:data:`ENGINE_PRESETS`; the README's "Studios" section explains each):

=========  =======  ====================================================================================================
engine     format   what the preset sets
=========  =======  ====================================================================================================
unity      FBX      metres (FBX unit scale "all", so Unity's import scale is 1 and no 100× root), −Z forward / Y up,
                    the axis change baked into the mesh and the bones (no −90° X rotation on any node: the exporter's
                    Apply Transform alone leaves it on the armature), no leaf bones, Y primary / X secondary bone axis,
                    one take per Kirin take; glTF (glTFast / UnityGLTF) through ``--format glb``
unreal     FBX      centimetres (global scale 1, FBX unit scale "units": Unreal reads centimetres and scales by 100),
                    Blender's own axes (Y forward / Z up: Unreal is Z-up, so no axis change and no rotation on the root
                    nodes; the animal faces +Y in Unreal, as its skeletal meshes do), no leaf bones, armature object named
                    ``Armature`` so Unreal does not add it as an extra root bone above ``root``
godot      GLB      glTF Y-up, 4 influences, sampled actions; a loopable take gets Godot's ``-loop`` name suffix so the
                    importer loops it
threejs    GLB      glTF Y-up, 4 influences (three.js skins use 4), every frame sampled, actions as named clips,
                    no cameras/lights; loads with ``GLTFLoader`` and plays with ``AnimationMixer``
=========  =======  ====================================================================================================

Also the read-back checks every exporter's test uses: :func:`inspect_glb` / :func:`inspect_fbx` import the file into
an empty scene with Blender's own importer and count bones, frames, skinned meshes and vertex groups.
"""
from __future__ import annotations

from contextlib import ExitStack, contextmanager
from pathlib import Path

import bpy
import numpy as np

from kirin_core import fileio as _fileio
from kirin_core.body import skeleton as _skeleton
from kirin_core import gltf_skin as _gltf_skin
from kirin_core.errors import KirinError
from kirin_core.motion import ground_bone as _ground

from . import blender_io, export_skin, rigify_rig


FORMATS = ("glb", "fbx")

ENGINE_PRESETS: dict[str, dict] = {
    "unity": {"label": "Unity", "format": "fbx",
              "fbx": dict(axis_forward="-Z", axis_up="Y", global_scale=1.0, apply_unit_scale=True,
                          apply_scale_options="FBX_SCALE_ALL", bake_space_transform=True),
              "gltf": dict(export_yup=True)},
    "unreal": {"label": "Unreal", "format": "fbx", "armature_name": "Armature",
               "fbx": dict(axis_forward="Y", axis_up="Z", global_scale=1.0, apply_unit_scale=True,
                           apply_scale_options="FBX_SCALE_UNITS", bake_space_transform=False),
               "gltf": dict(export_yup=True)},
    "godot": {"label": "Godot", "format": "glb", "loop_suffix": "-loop",
              "fbx": dict(axis_forward="-Z", axis_up="Y", apply_scale_options="FBX_SCALE_ALL"),
              "gltf": dict(export_yup=True)},
    "threejs": {"label": "three.js", "format": "glb",
                "fbx": dict(axis_forward="-Z", axis_up="Y", apply_scale_options="FBX_SCALE_ALL"),
                "gltf": dict(export_yup=True)},
}


def _preset(engine: str | None) -> dict:
    if not engine or engine == "none":
        return {}
    key = engine.lower().replace(".", "").replace(" ", "")
    if key not in ENGINE_PRESETS:
        raise KirinError(f"Unknown engine preset {engine!r}; choose one of {', '.join(ENGINE_PRESETS)}.")
    return ENGINE_PRESETS[key]


@contextmanager
def _selection(objects):
    """Select exactly ``objects`` (None: leave the selection) for an exporter's use_selection; restore afterwards."""
    if objects is None:
        yield
        return
    before = {o.name: o.select_get() for o in bpy.context.view_layer.objects}
    for o in bpy.context.view_layer.objects:
        o.select_set(o in objects)
    try:
        yield
    finally:
        for o in bpy.context.view_layer.objects:
            if o.name in before:
                o.select_set(before[o.name])


@contextmanager
def _engine_names(preset: dict, objects):
    """Temporary renames a preset asks for (armature object name, loop suffix on actions); undone afterwards."""
    undo = []
    try:
        arms = [o for o in (objects or bpy.context.view_layer.objects) if o.type == "ARMATURE"]
        want = preset.get("armature_name")
        if want and len(arms) == 1 and arms[0].name != want:
            clash = bpy.data.objects.get(want)
            if clash is not None:
                undo.append((clash, clash.name))
                clash.name = f"{want}.kirin_tmp"
            undo.append((arms[0], arms[0].name))
            arms[0].name = want
        suffix = preset.get("loop_suffix")
        if suffix:
            for a in bpy.data.actions:
                if a.get("kirin_loop") and not a.name.endswith(suffix):
                    undo.append((a, a.name))
                    a.name = a.name + suffix
        yield
    finally:
        for thing, name in reversed(undo):
            thing.name = name


def _skinned(objects) -> list:
    """The meshes among ``objects`` (default: the view layer's) that an Armature modifier deforms."""
    pool = objects if objects is not None else list(bpy.context.view_layer.objects)
    return [o for o in pool if o.type == "MESH" and any(m.type == "ARMATURE" and m.object for m in o.modifiers)]


@contextmanager
def _skinned_meshes_at_root(objects):
    """glTF: skinned meshes unparented for the export (world placement kept), so each is a root node — a skinned
    mesh under the armature's node is the validator's NODE_SKINNED_MESH_NON_ROOT (its node transform is ignored by
    skinning); the parent, parent inverse and local transform are put back afterwards."""
    undo = []
    try:
        for m in _skinned(objects):
            if m.parent is None:
                continue
            undo.append((m, m.parent, m.parent_type, m.parent_bone, m.matrix_parent_inverse.copy(),
                         m.matrix_basis.copy()))
            world = m.matrix_world.copy()
            m.parent = None
            m.matrix_world = world
        yield
    finally:
        for m, parent, ptype, pbone, pinv, basis in reversed(undo):
            m.parent, m.parent_type, m.parent_bone = parent, ptype, pbone
            m.matrix_parent_inverse = pinv
            m.matrix_basis = basis


def _takes_by_armature(objects) -> dict:
    return {o: _take_actions(o) for o in (objects or bpy.context.view_layer.objects) if o.type == "ARMATURE"}


def _take_actions(arm) -> list:
    """The takes an armature exports: its Kirin takes (creation order), else its active action. (Read before the
    engine preset renames the armature: takes are tagged with its name.)"""
    takes = [a for a in bpy.data.actions if a.get("kirin_take") and a.get("kirin_armature") == arm.name]
    if not takes and arm.animation_data is not None and arm.animation_data.action is not None:
        takes = [arm.animation_data.action]
    return takes


@contextmanager
def _fbx_axes_into_bones(objects, settings: dict):
    """FBX with an axis change (Unity's Y up): the exporter puts the conversion C on the root nodes, and its "Apply
    Transform" bakes C into meshes but not into armatures, so the armature node kept a −90° X rotation. Here C goes
    into a temporary copy of the armature data (``Armature.transform``) and the object gets C⁻¹ — the same pose in
    Blender, and in the file an armature node with no rotation. Skinned meshes are unparented meanwhile (world
    placement kept) so their node is not given the armature's C⁻¹. All undone afterwards."""
    from bpy_extras.io_utils import axis_conversion
    conv = axis_conversion(to_forward=settings["axis_forward"], to_up=settings["axis_up"]).to_4x4()
    arms = [o for o in (objects or bpy.context.view_layer.objects) if o.type == "ARMATURE"]
    if not settings.get("bake_space_transform") or conv == conv.Identity(4) or not arms:
        yield
        return
    undo = []
    with _skinned_meshes_at_root(objects), ExitStack() as stack:
        try:
            for arm in arms:
                world = arm.matrix_world.copy()
                undo.append((arm, world))
                stack.enter_context(_data_copy(arm)).transform(conv @ world)
                arm.matrix_world = conv.inverted()
            yield
        finally:
            for arm, world in reversed(undo):
                arm.matrix_world = world


@contextmanager
def _data_copy(obj):
    """``obj`` given a copy of its data under the data's own name (what exporters write) for the ``with`` block;
    yields the copy. Afterwards the original is back and the copy is gone: the artist's data is never edited."""
    orig = obj.data
    name = orig.name
    tmp = orig.copy()
    orig.name = f"{name}.kirin_orig"
    tmp.name = name
    obj.data = tmp
    try:
        yield tmp
    finally:
        obj.data = orig
        (bpy.data.armatures if obj.type == "ARMATURE" else bpy.data.meshes).remove(tmp)
        orig.name = name


@contextmanager
def _fbx_takes(takes_by_armature: dict):
    """FBX: one take per action, named as the action. The FBX exporter names a baked take after the *scene*
    ("Scene") unless it bakes NLA strips, whose names it keeps and whose range it slides to 0 — so each take becomes
    a temporary unmuted NLA strip of its own (the armature's own tracks muted meanwhile), all undone afterwards."""
    undo = []       # (armature, its tracks' mute flags, temporary tracks, active action, slot)
    try:
        for arm, takes in takes_by_armature.items():
            if not takes:
                continue
            ad = arm.animation_data or arm.animation_data_create()
            slot = getattr(ad, "action_slot", None)
            entry = (arm, [(t, t.mute) for t in ad.nla_tracks], [], ad.action, slot)
            undo.append(entry)
            for t in ad.nla_tracks:
                t.mute = True
            for action in takes:
                track = ad.nla_tracks.new()
                entry[2].append(track)
                track.name = f"kirin_export_{action.name}"
                strip = track.strips.new(action.name, int(round(action.frame_range[0])), action)
                strip.name = action.name
                if blender_io.SLOTTED_ACTIONS and len(action.slots) and hasattr(strip, "action_slot"):
                    strip.action_slot = action.slots[0]
        yield bool(undo)
    finally:
        for arm, mutes, temps, action, slot in reversed(undo):
            ad = arm.animation_data
            for track in temps:
                ad.nla_tracks.remove(track)
            for track, mute in mutes:
                track.mute = mute
            ad.action = action
            if slot is not None and action is not None:
                ad.action_slot = slot


@contextmanager
def _bone_names(style: str, takes_by_armature: dict):
    """Kirin armatures' bones renamed to ``style`` (``kirin_core.body.skeleton.styled_joint_names``) for the export,
    with their vertex groups and every take's F-curve paths (a bone rename only fixes the *assigned* action's
    paths); all undone afterwards. Yields {SMAL name: exported name} (empty for "smal")."""
    names = _skeleton.styled_joint_names(style)
    rename = {a: b for a, b in zip(_skeleton.JOINT_NAMES, names) if a != b}
    arms = [a for a in takes_by_armature if set(_skeleton.JOINT_NAMES) <= set(a.data.bones.keys())]
    if not rename or not arms:
        yield {}
        return
    done = []
    try:
        for arm in arms:
            done.append(arm)
            _rename_bones(arm, rename, takes_by_armature[arm])
        yield dict(zip(_skeleton.JOINT_NAMES, names))
    finally:
        back = {b: a for a, b in rename.items()}
        for arm in reversed(done):
            _rename_bones(arm, back, takes_by_armature[arm])


def _rename_bones(arm, rename: dict, actions) -> None:
    for bone in arm.data.bones:
        if bone.name in rename:
            bone.name = rename[bone.name]       # (Blender renames the deformed meshes' vertex groups too)
    for action in actions:
        for fc in blender_io.action_fcurves(action):
            path = fc.data_path
            if path.startswith('pose.bones["'):
                bone = path[len('pose.bones["'):path.index('"]')]
                if bone in rename:
                    fc.data_path = f'pose.bones["{rename[bone]}"]' + path[path.index('"]') + 2:]
            if fc.group is not None and fc.group.name in rename:
                fc.group.name = rename[fc.group.name]


def write_bone_map(path: Path, names: dict, overwrite: bool = False) -> Path | None:
    """``<asset>.bonemap.json`` beside an export whose bones were renamed: {SMAL joint: bone name in the file}."""
    if not names:
        return None
    out = Path(path).with_suffix(".bonemap.json")
    import json
    text = json.dumps({"skeleton": "SMAL-35", "bones": names}, indent=1) + "\n"
    return _fileio.save_text(out, text, overwrite=overwrite)


@contextmanager
def _ground_bone(variant: str | None, takes_by_armature: dict):
    """A ``ground`` bone on the floor under the pelvis, parent of ``root``, carrying the travel (``root_motion``) or
    standing still with the travel removed (``in_place``) — :mod:`kirin_core.motion.ground_bone` — added to each
    Kirin armature for the export, every take's root keys re-expressed under it; all undone afterwards (the bone
    removed, the root's keys put back value for value)."""
    arms = [a for a in takes_by_armature if set(_skeleton.JOINT_NAMES) <= set(a.data.bones.keys())
            and "ground" not in a.data.bones]
    if not variant or not arms:
        yield
        return
    _ground.ground_keys(np.eye(4), np.eye(4), np.zeros((1, 3)), np.array([[1.0, 0, 0, 0]]), variant)  # (checks)
    undo_bones, undo_keys = [], []
    try:
        for arm in arms:
            _add_ground_bone(arm)
            undo_bones.append(arm)
            r0 = np.array(arm.data.bones["root"].matrix_local, dtype=np.float64)
            g0 = np.array(arm.data.bones["ground"].matrix_local, dtype=np.float64)
            arm.pose.bones["ground"].rotation_mode = "QUATERNION"
            for action in takes_by_armature[arm]:
                undo_keys.append(_ground_take(action, r0, g0, variant))
        yield
    finally:
        for action, saved, added in reversed(undo_keys):
            fcurves, _ = blender_io.action_channels(action)
            for fc in added:
                fcurves.remove(fc)
            for fc, co in saved:
                fc.keyframe_points.foreach_set("co", co)
                fc.update()
        for arm in reversed(undo_bones):
            _remove_ground_bone(arm)


def _edit_armature(arm):
    """Context for one edit-mode pass on ``arm`` (active and selected meanwhile; selection and mode restored)."""
    @contextmanager
    def cm():
        view_layer = bpy.context.view_layer
        active = view_layer.objects.active
        selected = [o for o in view_layer.objects if o.select_get()]
        if bpy.context.object is not None and bpy.context.object.mode != "OBJECT":
            bpy.ops.object.mode_set(mode="OBJECT")
        for o in selected:
            o.select_set(False)
        view_layer.objects.active = arm
        arm.select_set(True)
        bpy.ops.object.mode_set(mode="EDIT")
        try:
            yield arm.data.edit_bones
        finally:
            bpy.ops.object.mode_set(mode="OBJECT")
            arm.select_set(False)
            for o in selected:
                o.select_set(True)
            view_layer.objects.active = active
    return cm()


def _add_ground_bone(arm) -> None:
    r0 = np.array(arm.data.bones["root"].matrix_local, dtype=np.float64)
    heads = np.array([b.head_local for b in arm.data.bones])
    head, tail = _ground.ground_rest(r0, 0.15 * float(np.ptp(heads, 0).max()))
    with _edit_armature(arm) as bones:
        eb = bones.new("ground")
        eb.head, eb.tail, eb.roll = head.tolist(), tail.tolist(), 0.0
        eb.use_deform = False
        bones["root"].parent = eb
        bones["root"].use_connect = False


def _remove_ground_bone(arm) -> None:
    with _edit_armature(arm) as bones:
        bones["root"].parent = None
        bones.remove(bones["ground"])


def _ground_take(action, r0: np.ndarray, g0: np.ndarray, variant: str):
    """Re-key one take's root under the ground bone; returns what undoes it: (action, [(fcurve, old co)], added)."""
    fcurves, groups = blender_io.action_channels(action)
    by_path = {(fc.data_path, fc.array_index): fc for fc in blender_io.action_fcurves(action)}
    rot = [by_path.get(('pose.bones["root"].rotation_quaternion', i)) for i in range(4)]
    loc = [by_path.get(('pose.bones["root"].location', i)) for i in range(3)]
    base = next((fc for fc in rot + loc if fc is not None), None)
    if base is None:
        return action, [], []
    frames = np.array([k.co[0] for k in base.keyframe_points])
    if any(fc is not None and len(fc.keyframe_points) != len(frames) for fc in rot + loc):
        raise KirinError(f"The take {action.name!r} keys the root's channels on different frames; bake it on every "
                         "frame before exporting with a ground bone.")
    quat = np.stack([np.array([fc.evaluate(f) for f in frames]) if fc else np.full(len(frames), float(i == 0))
                     for i, fc in enumerate(rot)], 1)
    xyz = np.stack([np.array([fc.evaluate(f) for f in frames]) if fc else np.zeros(len(frames)) for fc in loc], 1)
    keys = _ground.ground_keys(r0, g0, xyz, quat, variant)
    saved, added = [], []
    group = groups.get("ground") if hasattr(groups, "get") else None
    group = group or groups.new("ground")

    def put(fc, values):
        co = np.empty((len(frames), 2), dtype=np.float32)
        co[:, 0], co[:, 1] = frames, values
        if len(fc.keyframe_points) != len(frames):
            fc.keyframe_points.clear()
            fc.keyframe_points.add(len(frames))
        fc.keyframe_points.foreach_set("co", co.ravel())
        fc.update()

    for channel, name, size in (("root_quat", "rotation_quaternion", 4), ("root_loc", "location", 3)):
        for i in range(size):
            fc = by_path.get((f'pose.bones["root"].{name}', i))
            if fc is None:
                fc = fcurves.new(f'pose.bones["root"].{name}', index=i)
                added.append(fc)
            else:
                co = np.empty(2 * len(fc.keyframe_points), dtype=np.float32)
                fc.keyframe_points.foreach_get("co", co)
                saved.append((fc, co))
            put(fc, keys[channel][:, i])
    for channel, name, size in (("ground_quat", "rotation_quaternion", 4), ("ground_loc", "location", 3)):
        for i in range(size):
            fc = fcurves.new(f'pose.bones["ground"].{name}', index=i)
            fc.group = group
            added.append(fc)
            put(fc, keys[channel][:, i])
    return action, saved, added


MAX_INFLUENCES = 4


@contextmanager
def _fbx_influences(objects, limit: int = MAX_INFLUENCES):
    """FBX: at most ``limit`` bone weights per vertex, renormalised (the FBX exporter writes every vertex-group
    weight; glTF's limit is 4, Unity's default skin quality 4). The limited weights go into a temporary copy of each
    skinned mesh's data (same name while exporting), so the artist's weights are never touched."""
    with ExitStack() as stack:
        for obj in _skinned(objects):
            arm = next(m.object for m in obj.modifiers if m.type == "ARMATURE" and m.object)
            bones = {b.name for b in arm.data.bones if b.use_deform}
            deform = {vg.index for vg in obj.vertex_groups if vg.name in bones}
            rows = [[(g.group, g.weight) for g in v.groups if g.group in deform and g.weight > 0]
                    for v in obj.data.vertices]
            if max((len(r) for r in rows), default=0) <= limit:
                continue
            stack.enter_context(_data_copy(obj))
            _limit_rows(obj, rows, limit)
        yield


def _limit_rows(obj, rows: list, limit: int) -> None:
    """Keep each vertex's ``limit`` largest weights, renormalised to its old total (vertex-group data API)."""
    groups = {vg.index: vg for vg in obj.vertex_groups}
    drop: dict[int, list[int]] = {}
    set_to: dict[tuple[int, float], list[int]] = {}
    for v, row in enumerate(rows):
        if len(row) <= limit:
            continue
        row = sorted(row, key=lambda gw: -gw[1])
        total = sum(w for _, w in row)
        kept = sum(w for _, w in row[:limit])
        for g, _ in row[limit:]:
            drop.setdefault(g, []).append(v)
        for g, w in row[:limit]:
            set_to.setdefault((g, round(w * total / kept, 7)), []).append(v)
    for g, verts in drop.items():
        groups[g].remove(verts)
    for (g, w), verts in set_to.items():
        groups[g].add(verts, w, "REPLACE")


def _check_dir(path: Path) -> None:
    parent = path.parent if str(path.parent) else Path(".")
    if parent.exists() and not parent.is_dir():
        raise KirinError(f"Cannot write {path}: {parent} is not a folder.")
    import os
    probe = parent
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not os.access(probe, os.W_OK):
        raise KirinError(f"Cannot write {path}: {probe} is not writable.")


def export_glb(path: Path, overwrite: bool = False, objects=None, engine: str | None = None,
               bone_names: str = "smal", ground: str | None = None) -> Path:
    """Export the given objects (default: all) as a binary glTF with skins and animations, atomically: skinned
    meshes as root nodes, 4 weights per vertex, every action a clip starting at t = 0."""
    path = Path(path)
    preset = _preset(engine)
    _check_dir(path)
    takes = _takes_by_armature(objects)
    # a generated Rigify rig: its deform bones only, as the FBX preset does (hundreds of controls and mechanism bones
    # mean nothing to an engine)
    deform_only = any(rigify_rig.is_generated_rigify(o) for o in takes)
    with _fileio.atomic_path(path, overwrite=overwrite) as tmp, _selection(objects), _engine_names(preset, objects), \
            _skinned_meshes_at_root(objects), _ground_bone(ground, takes), _bone_names(bone_names, takes) as renamed, \
            export_skin.skins_written_after(objects, _skinned(objects), deform_only) as skins:
        settings = dict(
            filepath=str(tmp), export_format="GLB", use_selection=objects is not None,
            export_yup=True, export_apply=False, export_skins=True, export_influence_nb=4,
            export_all_influences=False, export_animations=True, export_animation_mode="ACTIONS",
            export_force_sampling=True, export_anim_slide_to_zero=True, export_materials="EXPORT",
            export_cameras=False, export_lights=False, export_attributes=bool(skins), export_def_bones=deform_only)
        settings.update(preset.get("gltf", {}))
        bpy.ops.export_scene.gltf(**settings)
        if not tmp.exists() or tmp.stat().st_size == 0:
            raise KirinError(f"The glTF exporter wrote nothing for {path}.")
        if skins:
            _gltf_skin.add_skins(tmp, skins)
    write_bone_map(path, renamed, overwrite=True)
    return path


def export_fbx(path: Path, overwrite: bool = False, objects=None, engine: str | None = None,
               bone_names: str = "smal", ground: str | None = None) -> Path:
    """Export armature + skinned mesh as FBX, atomically: no leaf bones, ≤ 4 weights per vertex, one take per Kirin
    take (else the active action) named as its action, baked on every frame from t = 0."""
    path = Path(path)
    preset = _preset(engine)
    _check_dir(path)
    takes = _takes_by_armature(objects)
    with _fileio.atomic_path(path, overwrite=overwrite) as tmp, _selection(objects), _engine_names(preset, objects), \
            _ground_bone(ground, takes), _bone_names(bone_names, takes) as renamed, _fbx_takes(takes) as per_take, \
            _fbx_influences(objects):
        settings = _fbx_settings(preset)
        settings.update(filepath=str(tmp), use_selection=objects is not None, bake_anim_use_nla_strips=per_take)
        with _fbx_axes_into_bones(objects, settings):
            bpy.ops.export_scene.fbx(**settings)
        if not tmp.exists() or tmp.stat().st_size == 0:
            raise KirinError(f"The FBX exporter wrote nothing for {path}.")
    write_bone_map(path, renamed, overwrite=True)
    return path


def _fbx_settings(preset: dict) -> dict:
    """The FBX exporter's settings: Kirin's defaults with the engine preset's on top."""
    settings = dict(
        object_types={"ARMATURE", "MESH"},
        axis_forward="-Z", axis_up="Y", global_scale=1.0, apply_unit_scale=True,
        apply_scale_options="FBX_SCALE_NONE", bake_space_transform=False, use_mesh_modifiers=False,
        mesh_smooth_type="FACE", add_leaf_bones=False, primary_bone_axis="Y", secondary_bone_axis="X",
        use_armature_deform_only=True, armature_nodetype="NULL",
        bake_anim=True, bake_anim_use_all_bones=True,
        bake_anim_use_all_actions=False, bake_anim_force_startend_keying=True, bake_anim_step=1.0,
        bake_anim_simplify_factor=0.0, path_mode="COPY", embed_textures=True)
    settings.update(preset.get("fbx", {}))
    return settings


def export_asset(path: Path, fmt: str | None = None, engine: str | None = None, overwrite: bool = False,
                 objects=None, bone_names: str = "smal", ground: str | None = None) -> Path:
    """Export in ``fmt`` ("glb"/"fbx"; default: the path's suffix, else the engine preset's format). ``bone_names``
    "blender" / "unreal" writes side-suffixed bone names (and ``<asset>.bonemap.json``); "smal" keeps SMAL's.
    ``ground`` "root_motion" / "in_place" adds a ``ground`` bone under the pelvis as the skeleton's top bone."""
    path = Path(path)
    fmt = (fmt or path.suffix.lstrip(".") or _preset(engine).get("format", "glb")).lower()
    if fmt == "gltf":
        fmt = "glb"
    if fmt not in FORMATS:
        raise KirinError(f"Cannot export {fmt!r}; Kirin writes {' and '.join(FORMATS)}.")
    if path.suffix.lower() != f".{fmt}":
        path = path.with_suffix(f".{fmt}")
    _skeleton.styled_joint_names(bone_names)          # (an unknown style is refused before anything is written)
    if ground and ground not in _ground.VARIANTS:
        raise KirinError(f"Unknown ground-bone variant {ground!r}; choose one of {', '.join(_ground.VARIANTS)}.")
    return (export_glb if fmt == "glb" else export_fbx)(path, overwrite, objects, engine, bone_names, ground)


def _count(info: dict) -> dict:
    arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    # (the glTF importer also adds an "Icosphere" bone-shape mesh; count only the skinned meshes)
    meshes = [o for o in bpy.context.scene.objects if o.type == "MESH" and len(o.vertex_groups)]
    info.update({"armatures": len(arms), "bones": len(arms[0].data.bones) if arms else 0,
                 "bone_names": [b.name for b in arms[0].data.bones] if arms else [],
                 "meshes": len(meshes), "vertex_groups": max((len(m.vertex_groups) for m in meshes), default=0),
                 "actions": [a.name for a in bpy.data.actions], "frames": 0})
    for a in bpy.data.actions:      # frames = keys of the longest F-curve (the exporters sample every frame)
        keys = [len(fc.keyframe_points) for fc in blender_io.action_fcurves(a)]
        info["frames"] = max([info["frames"], *keys])
    return info


def inspect_glb(path: Path) -> dict:
    """Import a GLB into an empty scene; count its armature bones, animation frames, meshes and vertex groups."""
    blender_io.empty_scene()
    bpy.ops.import_scene.gltf(filepath=str(path))
    return _count({"format": "glb"})


def inspect_fbx(path: Path) -> dict:
    """Import an FBX into an empty scene (Blender's importer); the same counts as :func:`inspect_glb`."""
    blender_io.empty_scene()
    bpy.ops.import_scene.fbx(filepath=str(path), use_anim=True, ignore_leaf_bones=False,
                             automatic_bone_orientation=False)
    return _count({"format": "fbx"})


def inspect(path: Path) -> dict:
    return inspect_fbx(path) if Path(path).suffix.lower() == ".fbx" else inspect_glb(path)
