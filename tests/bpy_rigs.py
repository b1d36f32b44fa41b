"""Armatures the headless bpy tests build: Blender's bundled Rigify metarigs and a chain of bones that is no
quadruped (for the bone map's refusals). Imported only by tests that have bpy."""
from __future__ import annotations

import bpy
import pytest


def rigify_metarig(kind: str):
    """Add Rigify's ``kind`` metarig ("horse", "wolf", "human", …) to the scene; skip where Rigify is missing."""
    import addon_utils
    mod = addon_utils.enable("rigify", default_set=True)
    op = getattr(bpy.ops.object, f"armature_{kind}_metarig_add", None)
    if mod is None or op is None:
        pytest.skip("Rigify is not available in this bpy build")
    op()
    return bpy.context.object


def chain_armature(bones: int):
    """An armature that is no quadruped: its first bone and ``bones`` more in one chain along +Y."""
    bpy.ops.object.armature_add()
    arm = bpy.context.object
    bpy.ops.object.mode_set(mode="EDIT")
    prev = arm.data.edit_bones[0]
    for k in range(bones):
        b = arm.data.edit_bones.new(f"b{k}")
        b.head, b.tail, b.parent = prev.tail, prev.tail + type(prev.tail)((0, 0.5, 0)), prev
        prev = b
    bpy.ops.object.mode_set(mode="OBJECT")
    return arm
