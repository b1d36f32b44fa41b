"""glTF export: the skin written by :mod:`kirin_core.gltf_skin` after Blender's exporter has written the rest.

Blender's glTF exporter builds each exported vertex's joints and weights in a Python loop (``primitive_extract``);
on a 300k-vertex animal that was 40 % of the export (issue 18 §5). :func:`skins_written_after` wraps the export
(:func:`kirin_addon.export.export_glb`): it hands the exporter each skinned mesh it can as an unskinned one carrying
its vertex indices, and returns what :func:`kirin_core.gltf_skin.add_skins` needs to add the skins to the file.
"""
from __future__ import annotations

from contextlib import contextmanager

import bpy
import numpy as np

from kirin_core.gltf_skin import VERTEX_ATTRIBUTE, SkinSpec

from . import blender_io


def numpy_skinnable(mesh, pool) -> bool:
    """Whether a mesh's skin can be written by :mod:`kirin_core.gltf_skin`: one Armature modifier, on vertex
    groups alone (no envelopes, no mask group), whose armature is exported too. Anything else keeps Blender's own
    skin export."""
    mods = [m for m in mesh.modifiers if m.type == "ARMATURE"]
    if len(mods) != 1:
        return False
    m = mods[0]
    return (m.object is not None and m.object in pool and m.use_vertex_groups and not m.use_bone_envelopes
            and not m.vertex_group and mesh.parent_type == "OBJECT")


@contextmanager
def skins_written_after(objects, skinned: list, deform_only: bool = False):
    """glTF: for each skinned mesh it can, exports the mesh unskinned (its Armature modifier's object unset, each
    exported vertex's Blender index in a temporary ``_KIRIN_VERTEX`` attribute) and yields the
    :class:`kirin_core.gltf_skin.SkinSpec` list that :func:`kirin_core.gltf_skin.add_skins` turns into the skins
    afterwards — Blender's exporter builds skin data in a Python loop per exported vertex (issue 18 §5: `kirin rig`
    on a 300k-vertex mesh exported in 4.6 s with it, 2.8 s without). Everything is put back afterwards.
    ``deform_only``: the export writes the deform bones only (``export_def_bones``), so only they are joints."""
    pool = set(objects) if objects is not None else set(bpy.context.view_layer.objects)
    specs, undo = [], []
    try:
        for mesh in skinned:
            if not numpy_skinnable(mesh, pool):
                continue
            mod = next(m for m in mesh.modifiers if m.type == "ARMATURE")
            arm = mod.object
            names = [b.name for b in arm.data.bones           # every bone a joint, as Blender's exporter does
                     if b.use_deform or not deform_only]
            joints, weights = blender_io.vertex_influences(
                mesh, names, deforming={b.name for b in arm.data.bones if b.use_deform})
            if VERTEX_ATTRIBUTE in mesh.data.attributes:
                mesh.data.attributes.remove(mesh.data.attributes[VERTEX_ATTRIBUTE])
            attr = mesh.data.attributes.new(VERTEX_ATTRIBUTE, "INT", "POINT")
            attr.data.foreach_set("value", np.arange(len(mesh.data.vertices), dtype=np.int32))
            undo.append((mesh, mod, arm))
            mod.object = None
            specs.append(SkinSpec(mesh.name, arm.name, names, joints, weights))
        yield specs
    finally:
        for mesh, mod, arm in reversed(undo):
            mod.object = arm
            a = mesh.data.attributes.get(VERTEX_ATTRIBUTE)
            if a is not None:
                mesh.data.attributes.remove(a)
