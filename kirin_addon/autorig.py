"""Auto-rig a Blender mesh object: arrays out, ``kirin_core.rig.autorig.rig_mesh``, armature + groups + modifier in.

No algorithm here (DESIGN.md §1): the fit, the weights and the verdict (:mod:`kirin_core.rig.verdict`) come from the
core. A rig the verdict calls unusable is refused before anything is created (:class:`RigRefused`, one sentence),
unless forced. Nothing is left behind when rigging fails or is cancelled (:func:`remove_rig` undoes exactly what
:func:`apply_rig` created).

Transforms (what engines see): the rig→asset similarity ``placement = [s·R | t]`` is applied *into the bones* —
rest heads, tails and rolls are the placement-mapped bind skeleton, in world space — and the armature object has the
identity transform, so an exported file's armature node has no scale or rotation. The user's mesh is never
rewritten: its data and its object transform stay as they are (applying a non-identity object transform into the
vertices would change the user's mesh data, and resetting it would move their object); it is parented to the
identity armature keeping its world placement, and the Armature modifier deforms it correctly whatever its own
transform. A mesh object that already has the identity transform (as every mesh `kirin rig` and batch import does:
:func:`kirin_addon.import_mesh.import_mesh_file` applies the importer's object transform into *its own copy*) then
gives a file whose armature and mesh nodes are both identity.
"""
from __future__ import annotations

import bpy
import numpy as np

from kirin_core.errors import KirinError
from kirin_core.rig import verdict as _verdict

from . import blender_io

RigRefused = _verdict.RigRefused
JOINT_NAMES = blender_io.JOINT_NAMES
ADDON_FORCE_HINT = "press Rig Anyway to rig it as it is"


def check_rig_target(obj) -> None:
    """One clear sentence when ``obj`` cannot be auto-rigged (nothing is changed)."""
    if obj is None:
        raise KirinError("Select a mesh object to auto-rig.")
    if obj.type != "MESH":
        raise KirinError(f"{obj.name!r} is a {obj.type.lower()}, not a mesh; select the animal's mesh.")
    if len(obj.data.polygons) == 0:
        raise KirinError(f"{obj.name!r} has no faces; a point cloud cannot be rigged.")
    if any(m.type == "ARMATURE" for m in obj.modifiers):
        raise KirinError(f"{obj.name!r} is already rigged (it has an Armature modifier); remove it first or use a "
                         "copy — Kirin never replaces an existing rig.")
    clash = [g.name for g in obj.vertex_groups if g.name in JOINT_NAMES]
    if clash:
        raise KirinError(f"{obj.name!r} already has vertex groups named like Kirin's bones ({', '.join(clash[:3])}); "
                         "rename or remove them first.")


def world_mesh_arrays(obj) -> tuple[np.ndarray, np.ndarray]:
    """The base mesh's vertices in world space and its triangles (vertex order = the mesh's, for vertex groups)."""
    verts, tris = blender_io.mesh_arrays(obj)
    mw = np.array(obj.matrix_world, dtype=np.float64)
    return verts @ mw[:3, :3].T + mw[:3, 3], tris


def rig_input(obj):
    """The checked core mesh of a Blender object (main thread; reads Blender data, changes nothing)."""
    from kirin_core.rig.mesh_io import check_mesh
    check_rig_target(obj)
    verts, tris = world_mesh_arrays(obj)
    return check_mesh(verts, tris, repr(obj.name))


def compute_rig_from_mesh(mesh, model=None, progress=None, mode: str = "clean"):
    """The core rig of a checked mesh; touches no Blender data, so it may run in a worker thread."""
    from kirin_core.body.model import load_default_model
    from kirin_core.rig.autorig import rig_mesh
    if model is None:
        model = load_default_model()
    return rig_mesh(mesh, model, mode=mode, progress=progress)


def compute_rig(obj, model=None, progress=None, mode: str = "clean"):
    """The core rig of a mesh object (no Blender data is changed)."""
    return compute_rig_from_mesh(rig_input(obj), model, progress, mode)


def refusal(rig, force_hint: str = ADDON_FORCE_HINT) -> str | None:
    """The verdict's sentence when ``rig`` is unusable (:func:`kirin_core.rig.verdict.unusable_reason`), else None."""
    return _verdict.unusable_reason(rig, force_hint)


def rig_warnings(rig, scene=None) -> list[str]:
    """The rig's warnings and the size warning, measured in metres with the scene's unit scale."""
    scene = scene if scene is not None else bpy.context.scene
    unit = float(scene.unit_settings.scale_length) if scene is not None else 1.0
    return _verdict.rig_warnings(rig, unit or 1.0)


def apply_rig(obj, rig, name: str | None = None, force: bool = False, force_hint: str = ADDON_FORCE_HINT,
              vertex_groups: str = "auto"):
    """Create the armature for a computed rig and skin ``obj`` to it; returns the armature object.

    An unusable rig (the verdict) raises :class:`RigRefused` before anything is created unless ``force``. The
    placement goes into the bones and the armature object stays identity (see the module docstring). On any error
    everything created so far is removed again and the error re-raised. ``vertex_groups`` is
    :func:`blender_io.write_vertex_groups`' method ("batched": the data API only, no operator in the Info log)."""
    check_rig_target(obj)
    why = refusal(rig, force_hint)
    if why is not None and not force:
        raise RigRefused(why)
    name = name or f"{obj.name}_rig"
    created = {"armature": None, "groups": [], "modifier": None, "parent": (obj.parent, obj.matrix_parent_inverse.copy(),
                                                                             obj.matrix_world.copy())}
    try:
        collection = obj.users_collection[0] if obj.users_collection else None
        arm = blender_io.build_armature(name, rig.rest_joints, collection, bind_rotmats=rig.bind_rotmats,
                                        placement=rig.placement,
                                        bind_translation=getattr(rig, "bind_translation", None))
        created["armature"] = arm
        before = {g.name for g in obj.vertex_groups}
        blender_io.write_vertex_groups(obj, rig.weights, method=vertex_groups)
        created["groups"] = [g.name for g in obj.vertex_groups if g.name not in before]
        mod = blender_io.skin_to_armature(obj, arm, modifier_name="Kirin Armature")
        created["modifier"] = mod.name
        arm["kirin_rig_residual"] = float(rig.fit.residual)
        arm["kirin_rig_confidence"] = float(rig.fit.confidence)
        arm["kirin_beta"] = [float(b) for b in rig.beta]
        if why is not None:
            arm["kirin_forced"] = why
        return arm
    except BaseException:
        remove_rig(obj, created)
        raise


def remove_rig(obj, created: dict) -> None:
    """Undo :func:`apply_rig`'s changes recorded in ``created``."""
    if created.get("modifier") and created["modifier"] in obj.modifiers:
        obj.modifiers.remove(obj.modifiers[created["modifier"]])
    for g in created.get("groups", []):
        if g in obj.vertex_groups:
            obj.vertex_groups.remove(obj.vertex_groups[g])
    parent, inverse, world = created.get("parent", (None, None, None))
    if world is not None:
        obj.parent = parent
        obj.matrix_parent_inverse = inverse
        obj.matrix_world = world
    arm = created.get("armature")
    if arm is not None:
        data = arm.data
        bpy.data.objects.remove(arm)
        if data.users == 0:
            bpy.data.armatures.remove(data)


def rig_object(obj, model=None, progress=None, mode: str = "clean", force: bool = False,
               force_hint: str = ADDON_FORCE_HINT):
    """Synchronous auto-rig (background mode, batch, CLI): returns (armature object, core rig). Raises
    :class:`RigRefused` (nothing created) when the rig is unusable and not ``force``."""
    rig = compute_rig(obj, model, progress, mode)
    return apply_rig(obj, rig, force=force, force_hint=force_hint), rig
