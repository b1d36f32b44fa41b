"""Writing rigged, animated assets out of Blender (glTF now; FBX and engine presets build on this), atomically.

Also :func:`inspect_glb`, the read-back check every exporter's test uses: a fresh scene, Blender's own importer, and
counts of bones, frames, skinned meshes and vertex groups.
"""
from __future__ import annotations

from pathlib import Path

import bpy

from . import blender_io
from ._core import core

_fileio = core("fileio")
KirinError = core("errors").KirinError


def export_glb(path: Path, overwrite: bool = False, objects=None) -> Path:
    """Export the given objects (default: all) as a binary glTF with skins and animations, atomically."""
    with _fileio.atomic_path(path, overwrite=overwrite) as tmp:
        if objects is not None:
            for o in bpy.context.view_layer.objects:
                o.select_set(o in objects)
        bpy.ops.export_scene.gltf(
            filepath=str(tmp), export_format="GLB", use_selection=objects is not None,
            export_yup=True, export_apply=False, export_skins=True, export_influence_nb=4,
            export_all_influences=False, export_animations=True, export_animation_mode="ACTIONS",
            export_force_sampling=True, export_materials="EXPORT", export_cameras=False, export_lights=False)
        if not tmp.exists() or tmp.stat().st_size == 0:
            raise KirinError(f"The glTF exporter wrote nothing for {path}.")
    return path


def inspect_glb(path: Path) -> dict:
    """Import a GLB into an empty scene; count its armature bones, animation frames, meshes and vertex groups."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=str(path))
    arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    # (the importer also adds an "Icosphere" bone-shape mesh; count only the skinned meshes)
    meshes = [o for o in bpy.context.scene.objects if o.type == "MESH" and len(o.vertex_groups)]
    info = {"armatures": len(arms), "bones": len(arms[0].data.bones) if arms else 0,
            "bone_names": [b.name for b in arms[0].data.bones] if arms else [],
            "meshes": len(meshes), "vertex_groups": max((len(m.vertex_groups) for m in meshes), default=0),
            "actions": [a.name for a in bpy.data.actions], "frames": 0}
    for a in bpy.data.actions:      # frames = keys of the longest F-curve (the exporter samples every frame)
        keys = [len(fc.keyframe_points) for fc in blender_io.action_fcurves(a)]
        info["frames"] = max([info["frames"], *keys])
    return info
