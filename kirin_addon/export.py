"""Writing rigged, animated assets out of Blender — glTF (GLB) and FBX, plain or with an engine preset — atomically.

Engine presets (:data:`ENGINE_PRESETS`; the README's "Studios" section explains each):

=========  =======  ====================================================================================================
engine     format   what the preset sets
=========  =======  ====================================================================================================
unity      FBX      metres (FBX unit scale "all", so Unity's import scale is 1 and no 100× root), −Z forward / Y up,
                    Apply Transform (no −90° X root rotation), no leaf bones, Y primary / X secondary bone axis, one
                    baked take per action; glTF (glTFast / UnityGLTF) through ``--format glb``
unreal     FBX      centimetres (global scale 1, FBX unit scale "units": Unreal reads centimetres and scales by 100),
                    −Y forward / Z up (Unreal is Z-up, so no axis change), no leaf bones, armature object named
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

from contextlib import contextmanager
from pathlib import Path

import bpy

from . import blender_io
from ._core import core

_fileio = core("fileio")
KirinError = core("errors").KirinError

FORMATS = ("glb", "fbx")

ENGINE_PRESETS: dict[str, dict] = {
    "unity": {"label": "Unity", "format": "fbx",
              "fbx": dict(axis_forward="-Z", axis_up="Y", global_scale=1.0, apply_unit_scale=True,
                          apply_scale_options="FBX_SCALE_ALL", bake_space_transform=True),
              "gltf": dict(export_yup=True)},
    "unreal": {"label": "Unreal", "format": "fbx", "armature_name": "Armature",
               "fbx": dict(axis_forward="-Y", axis_up="Z", global_scale=1.0, apply_unit_scale=True,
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


def export_glb(path: Path, overwrite: bool = False, objects=None, engine: str | None = None) -> Path:
    """Export the given objects (default: all) as a binary glTF with skins and animations, atomically."""
    path = Path(path)
    preset = _preset(engine)
    _check_dir(path)
    with _fileio.atomic_path(path, overwrite=overwrite) as tmp, _selection(objects), _engine_names(preset, objects):
        settings = dict(
            filepath=str(tmp), export_format="GLB", use_selection=objects is not None,
            export_yup=True, export_apply=False, export_skins=True, export_influence_nb=4,
            export_all_influences=False, export_animations=True, export_animation_mode="ACTIONS",
            export_force_sampling=True, export_materials="EXPORT", export_cameras=False, export_lights=False)
        settings.update(preset.get("gltf", {}))
        bpy.ops.export_scene.gltf(**settings)
        if not tmp.exists() or tmp.stat().st_size == 0:
            raise KirinError(f"The glTF exporter wrote nothing for {path}.")
    return path


def export_fbx(path: Path, overwrite: bool = False, objects=None, engine: str | None = None) -> Path:
    """Export armature + skinned mesh as FBX: no leaf bones, the active action baked on every frame, atomically."""
    path = Path(path)
    preset = _preset(engine)
    _check_dir(path)
    with _fileio.atomic_path(path, overwrite=overwrite) as tmp, _selection(objects), _engine_names(preset, objects):
        settings = dict(
            filepath=str(tmp), use_selection=objects is not None, object_types={"ARMATURE", "MESH"},
            axis_forward="-Z", axis_up="Y", global_scale=1.0, apply_unit_scale=True,
            apply_scale_options="FBX_SCALE_NONE", bake_space_transform=False, use_mesh_modifiers=False,
            mesh_smooth_type="FACE", add_leaf_bones=False, primary_bone_axis="Y", secondary_bone_axis="X",
            use_armature_deform_only=True, armature_nodetype="NULL",
            bake_anim=True, bake_anim_use_all_bones=True, bake_anim_use_nla_strips=False,
            bake_anim_use_all_actions=False, bake_anim_force_startend_keying=True, bake_anim_step=1.0,
            bake_anim_simplify_factor=0.0, path_mode="COPY", embed_textures=True)
        settings.update(preset.get("fbx", {}))
        bpy.ops.export_scene.fbx(**settings)
        if not tmp.exists() or tmp.stat().st_size == 0:
            raise KirinError(f"The FBX exporter wrote nothing for {path}.")
    return path


def export_asset(path: Path, fmt: str | None = None, engine: str | None = None, overwrite: bool = False,
                 objects=None) -> Path:
    """Export in ``fmt`` ("glb"/"fbx"; default: the path's suffix, else the engine preset's format)."""
    path = Path(path)
    fmt = (fmt or path.suffix.lstrip(".") or _preset(engine).get("format", "glb")).lower()
    if fmt == "gltf":
        fmt = "glb"
    if fmt not in FORMATS:
        raise KirinError(f"Cannot export {fmt!r}; Kirin writes {' and '.join(FORMATS)}.")
    if path.suffix.lower() != f".{fmt}":
        path = path.with_suffix(f".{fmt}")
    return (export_glb if fmt == "glb" else export_fbx)(path, overwrite, objects, engine)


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
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=str(path))
    return _count({"format": "glb"})


def inspect_fbx(path: Path) -> dict:
    """Import an FBX into an empty scene (Blender's importer); the same counts as :func:`inspect_glb`."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.fbx(filepath=str(path), use_anim=True, ignore_leaf_bones=False,
                             automatic_bone_orientation=False)
    return _count({"format": "fbx"})


def inspect(path: Path) -> dict:
    return inspect_fbx(path) if Path(path).suffix.lower() == ".fbx" else inspect_glb(path)
