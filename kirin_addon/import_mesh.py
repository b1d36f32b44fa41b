"""Import a mesh file into Blender as one mesh object to rig (GLB/glTF, OBJ, FBX, PLY, STL).

Blender's own importers read the file (so FBX works, and glTF's Y-up is handled by the importer); all mesh parts are
joined into one object. A file that arrives with its own rig is refused unless ``strip_rig`` is set, in which case the
imported copy loses its armature, Armature modifiers and vertex groups (the file on disk is never changed).

Whatever else the import brought is removed with the objects it belonged to: the file's own animations (the glTF and
FBX importers make one action per clip; left behind, every later GLB carried them beside Kirin's take and three.js
played one of them first), its armature and camera/light data, and the collections the importer made that end up
empty (the glTF importer's ``glTF_not_exported``).

NaN or infinite vertex coordinates are refused *before* the import, from the file's raw data: Blender's OBJ, PLY,
STL and FBX importers silently turn each of them into 0 (checked on Blender 4.5), which would hide them and rig a
mesh with vertices pulled onto the axes. OBJ, PLY, STL, OFF and glTF/GLB are read by
:func:`kirin_core.rig.mesh_io.check_file_finite`; FBX through Blender's own FBX parser (``io_scene_fbx.parse_fbx``,
its ``Vertices`` arrays). What neither can read (Draco-compressed glTF; an FBX parser that is missing) is left to the
importer and to the check of the imported vertices (:func:`kirin_core.rig.mesh_io.check_mesh`).
"""
from __future__ import annotations

from pathlib import Path

import bpy

from kirin_core.errors import KirinError


IMPORTERS = {
    ".glb": lambda p: bpy.ops.import_scene.gltf(filepath=p),
    ".gltf": lambda p: bpy.ops.import_scene.gltf(filepath=p),
    ".fbx": lambda p: bpy.ops.import_scene.fbx(filepath=p),
    ".obj": lambda p: bpy.ops.wm.obj_import(filepath=p),
    ".ply": lambda p: bpy.ops.wm.ply_import(filepath=p),
    ".stl": lambda p: bpy.ops.wm.stl_import(filepath=p),
}


RIG_HINT = "pass --strip-rig"


def import_mesh_file(path: str | Path, strip_rig: bool = False, name: str | None = None,
                     apply_transform: bool = False, rig_hint: str = RIG_HINT):
    """Import ``path`` into the current scene and return one joined mesh object (new objects only).

    ``apply_transform`` applies the imported object's transform into its (freshly imported) mesh data, leaving the
    object at the identity: `kirin rig` and batch use it so that their files' nodes carry no scale or rotation (the
    OBJ importer, for one, puts a 90° rotation on the object). The add-on's Import leaves it as the importer made it.
    ``rig_hint`` is the refusal's advice for a rigged file, worded for the caller (a CLI flag, an operator option)."""
    from kirin_core.fileio import check_input_file
    path = check_input_file(path, "mesh")
    importer = IMPORTERS.get(path.suffix.lower())
    if importer is None:
        raise KirinError(f"{path.name} is not a mesh file Kirin can import ({', '.join(sorted(IMPORTERS))}).")
    check_raw_vertices(path)
    before = set(bpy.data.objects)
    before_data = _datablocks()
    try:
        result = importer(str(path))
    except (RuntimeError, ValueError, TypeError, AttributeError, IndexError, KeyError) as exc:
        _remove(set(bpy.data.objects) - before)
        _remove_new_data(before_data, keep=())
        first = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
        raise KirinError(f"{path.name} could not be imported as a mesh ({first[:160]}).") from None
    new = [o for o in bpy.data.objects if o not in before]
    if "FINISHED" not in result or not new:
        _remove(new)
        _remove_new_data(before_data, keep=())
        raise KirinError(f"{path.name} could not be imported as a mesh (the importer read nothing).")
    armatures = [o for o in new if o.type == "ARMATURE"]
    # Bone display shapes are not part of the animal (the glTF importer adds an "Icosphere" for them).
    shapes = {pb.custom_shape for a in armatures for pb in a.pose.bones if pb.custom_shape is not None}
    meshes = [o for o in new if o.type == "MESH" and len(o.data.polygons) > 0 and o not in shapes]
    if not meshes:
        _remove(new)
        _remove_new_data(before_data, keep=())
        raise KirinError(f"{path.name} contains no mesh with faces.")
    if armatures and not strip_rig:
        _remove(new)
        _remove_new_data(before_data, keep=())
        raise KirinError(f"{path.name} is already rigged ({len(armatures)} armature); {rig_hint} to rig the mesh "
                         "afresh (the file itself is not changed).")
    # Every mesh is unparented keeping its world placement before the other objects go: a file's parent nodes (a
    # glTF root node with the file's scale or rotation, an FBX null) would otherwise take their transform with them.
    bpy.context.view_layer.update()
    for m in meshes:
        if m.parent is not None:
            world = m.matrix_world.copy()
            m.parent = None
            m.matrix_world = world
    if strip_rig:
        for m in meshes:
            for mod in [md for md in m.modifiers if md.type == "ARMATURE"]:
                m.modifiers.remove(mod)
            m.vertex_groups.clear()
            m.animation_data_clear()
    _remove([o for o in new if o not in meshes])
    obj = join(meshes)
    obj.name = name or path.stem
    _remove_new_data(before_data, keep=(obj,))
    if apply_transform:
        bake_object_transform(obj)
    return obj


def bake_object_transform(obj) -> None:
    """Apply ``obj``'s world transform into its mesh data and give it the identity transform (no parent)."""
    from mathutils import Matrix
    mw = obj.matrix_world.copy()
    obj.parent = None
    if mw != Matrix.Identity(4):
        obj.data.transform(mw)
        if mw.determinant() < 0:
            obj.data.flip_normals()
        obj.data.update()
    obj.matrix_world = Matrix.Identity(4)


def check_raw_vertices(path: Path) -> None:
    """Refuse a file whose raw vertex data holds NaN or infinite coordinates (see the module docstring)."""
    from kirin_core.rig.mesh_io import check_file_finite, nonfinite_sentence
    if path.suffix.lower() == ".fbx":
        bad = _fbx_nonfinite(path)
        if bad:
            raise KirinError(nonfinite_sentence(path.name, bad))
        return
    check_file_finite(path)


def _fbx_nonfinite(path: Path) -> int | None:
    """Vertices with a non-finite coordinate in an FBX's geometry (Blender's own FBX parser); None if unread."""
    import numpy as np
    try:
        from io_scene_fbx import parse_fbx
    except ImportError:
        return None
    try:
        root, _ = parse_fbx.parse(str(path))
    except Exception:  # noqa: BLE001 — a broken file is the importer's to report
        return None
    bad = 0
    stack = [root]
    while stack:
        elem = stack.pop()
        for child in elem.elems:
            if child.id == b"Vertices" and child.props and child.props_type[:1] in (b"d", b"f"):
                v = np.asarray(child.props[0], dtype=np.float64)
                bad += int((~np.isfinite(v[: len(v) // 3 * 3].reshape(-1, 3))).any(1).sum())
            stack.append(child)
    return bad


def join(meshes):
    """Join mesh objects into the first one (their world placements kept)."""
    if len(meshes) == 1:
        return meshes[0]
    target = meshes[0]
    with bpy.context.temp_override(active_object=target, object=target, selected_objects=meshes,
                                   selected_editable_objects=meshes):
        bpy.ops.object.join()
    return target


def snapshot() -> tuple[set, dict[str, set]]:
    """What the open file holds now (objects, data-blocks), so a temporary import can be undone by
    :func:`remove_since`."""
    return set(bpy.data.objects), _datablocks()


def remove_since(snap: tuple[set, dict[str, set]]) -> None:
    """Remove every object and data-block an import added since :func:`snapshot` (nothing that was there before)."""
    before, data = snap
    _remove(set(bpy.data.objects) - before)
    _remove_new_data(data, keep=())


def _remove(objects) -> None:
    for o in list(objects):
        if o.name in bpy.data.objects:
            bpy.data.objects.remove(o)
    bpy.context.view_layer.update()     # (else view_layer.objects still lists the removed objects, as None)


_DATA_KINDS = ("actions", "armatures", "cameras", "lights", "meshes", "materials", "images", "collections")
_IF_UNUSED = {"meshes", "materials", "images"}      # removed only once nothing uses them (the kept mesh's stay)


def _datablocks() -> dict[str, set]:
    return {kind: set(getattr(bpy.data, kind)) for kind in _DATA_KINDS}


def _remove_new_data(before: dict[str, set], keep) -> None:
    """Remove what an import added besides ``keep``: actions, armature/camera/light data, the meshes, materials and
    images no object uses any more (a refused file's own, the bone shapes'), and the collections left empty."""
    kept = {o.data for o in keep} | {o.animation_data.action for o in keep
                                     if o.animation_data is not None and o.animation_data.action is not None}
    for kind in _DATA_KINDS[:-1]:                # in this order: a mesh goes before its materials, they before images
        store = getattr(bpy.data, kind)
        for block in [b for b in store if b not in before[kind] and b not in kept]:
            if kind not in _IF_UNUSED or block.users == 0:
                store.remove(block)
    # Collections last, innermost first: one is removed only when nothing is left in it.
    for coll in sorted((c for c in bpy.data.collections if c not in before["collections"]),
                       key=lambda c: len(c.children_recursive)):
        if not coll.all_objects and not coll.children:
            bpy.data.collections.remove(coll)
    bpy.context.view_layer.update()
