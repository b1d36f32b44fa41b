"""The one adapter between Blender data and arrays (DESIGN.md §1, §7).

Meshes come out of Blender as arrays; armatures, vertex groups and animation keys go in. There is no algorithm here:
every convention (bone frames, pose-bone quaternions, root location) comes from ``kirin_core.body.bone_frames``, so
what Blender shows equals what the core computes (``tests/bpy/test_parity.py`` checks it).

All bulk data moves through ``foreach_get`` / ``foreach_set``; animation keys are written with ``keyframe_points.add``
+ ``foreach_set`` (never one key at a time), through the slotted-action API on Blender 4.4+ and ``Action.fcurves``
on 4.2–4.3.
"""
from __future__ import annotations

import bpy
import numpy as np

from kirin_core.body import bone_frames as _bf
from kirin_core.body import skeleton as _sk
from kirin_core.errors import KirinError
from kirin_core.gltf_skin import top_influences
from kirin_core.motion import resample as _resample


JOINT_NAMES = _sk.JOINT_NAMES
PARENTS = _sk.PARENTS
NUM_JOINTS = _sk.NUM_JOINTS

# Blender's enum value of LINEAR in FCurve keyframe interpolation (CONSTANT=0, LINEAR=1, BEZIER=2).
_LINEAR = 1
SLOTTED_ACTIONS = bpy.app.version >= (4, 4, 0)


# ---- small helpers ---------------------------------------------------------------------------------------------
def _collection(collection=None):
    return collection if collection is not None else bpy.context.scene.collection


def _object_mode():
    if bpy.context.object is not None and bpy.context.object.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")


def make_active(obj, view_layer=None) -> None:
    """``obj`` the only selected object and the active one (of ``view_layer``, default the context's)."""
    view_layer = view_layer or bpy.context.view_layer
    for o in view_layer.objects:
        if o.select_get():
            o.select_set(False)
    view_layer.objects.active = obj
    obj.select_set(True)


def empty_scene(fps: int | None = None) -> None:
    """Start again from Blender's factory startup file with no objects (and ``fps`` frames per second when given),
    keeping the preferences. ``read_factory_settings`` would reset them too: every enabled add-on and extension is
    disabled and Blender then removes the extensions' wheels from its shared site-packages, under any other Blender
    process importing them (a real Blender 4.3 batch emptied it; the next process found an ``onnxruntime`` without
    ``SessionOptions``)."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    if fps is not None:
        bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = int(fps), 1.0


# ---- meshes ----------------------------------------------------------------------------------------------------
def mesh_object_from_arrays(name: str, verts: np.ndarray, faces: np.ndarray, collection=None, smooth: bool = True):
    """A new mesh object from (V, 3) vertices and (F, 3) triangles, linked to ``collection`` (the scene's default)."""
    verts = np.asarray(verts, dtype=np.float32).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int32).reshape(-1, 3)
    if len(verts) == 0 or len(faces) == 0:
        raise KirinError(f"Cannot build the mesh {name!r}: it has {len(verts)} vertices and {len(faces)} faces.")
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(verts))
    mesh.vertices.foreach_set("co", verts.ravel())
    mesh.loops.add(faces.size)
    mesh.loops.foreach_set("vertex_index", faces.ravel())
    mesh.polygons.add(len(faces))
    mesh.polygons.foreach_set("loop_start", np.arange(0, faces.size, 3, dtype=np.int32))
    mesh.polygons.foreach_set("loop_total", np.full(len(faces), 3, dtype=np.int32))
    mesh.polygons.foreach_set("use_smooth", np.full(len(faces), smooth, dtype=bool))
    mesh.update(calc_edges=True)
    if mesh.validate(verbose=False):
        raise KirinError(f"The mesh {name!r} had invalid geometry (faces naming missing vertices or repeated ones).")
    obj = bpy.data.objects.new(name, mesh)
    _collection(collection).objects.link(obj)
    return obj


def mesh_arrays(obj) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) local vertex positions and (F, 3) triangles of a mesh object (polygons fan-triangulated)."""
    mesh = obj.data
    verts = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", verts)
    mesh.calc_loop_triangles()
    tris = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int32)
    mesh.loop_triangles.foreach_get("vertices", tris)
    return verts.reshape(-1, 3).astype(np.float64), tris.reshape(-1, 3).astype(np.int64)


# ---- armature --------------------------------------------------------------------------------------------------
def build_armature(name: str, rest_joints: np.ndarray, collection=None, tolerance: float = 1e-3,
                   bind_rotmats: np.ndarray | None = None, matrix_world: np.ndarray | None = None,
                   placement: np.ndarray | None = None, bind_translation: np.ndarray | None = None):
    """An armature object with the 35 SMAL bones (names, parents), built in one edit-mode pass.

    Each edit bone gets the head, tail and roll of ``bone_frames.bone_rest_frames`` (set through ``EditBone.matrix``),
    and after leaving edit mode every ``bone.matrix_local`` rotation is checked against the core frames. An
    auto-rigged asset passes its bind pose θ_bind: the rest pose is then the bind pose
    (``bone_frames.bind_bone_frames``, shifted by the bind pose's root offset ``bind_translation``) and the zero-pose joints, θ_bind and the offset are
    stored on the armature data (``kirin_rest_joints``, ``kirin_bind_rotmats``, ``kirin_bind_translation``) so that
    :func:`bake_motion` writes quaternions relative to the bind pose.

    ``placement`` (4×4 ``[s·R | t]``, the rig→asset similarity of an auto-rigged asset) is applied *into the bones*:
    heads, tails and rolls are the rig-frame bind skeleton mapped by it (bone lengths × s, frames ``R·E``), the
    armature object keeps the identity transform, and the placement is stored (``kirin_placement``) so that
    :func:`bake_motion` turns core rig-frame motion into pose keys (engines then see no root scale or rotation).
    ``matrix_world`` (4×4) places the armature object itself (default identity).
    """
    rest_joints = np.asarray(rest_joints, dtype=np.float64)
    if rest_joints.shape != (NUM_JOINTS, 3) or not np.all(np.isfinite(rest_joints)):
        raise KirinError(f"An armature needs ({NUM_JOINTS}, 3) finite rest joints, got shape {rest_joints.shape}.")
    from mathutils import Matrix

    if bind_rotmats is None:
        frames, heads, tails = _bf.bone_rest_frames(rest_joints)
    else:
        bind_rotmats = np.asarray(bind_rotmats, dtype=np.float64)
        frames, heads, tails = _bf.bind_bone_frames(rest_joints, bind_rotmats)
    if bind_translation is not None:
        bind_translation = np.asarray(bind_translation, dtype=np.float64).reshape(3)
        heads, tails = heads + bind_translation, tails + bind_translation
    if placement is not None:
        placement = np.asarray(placement, dtype=np.float64)
        s, rot, t = similarity_parts(placement)
        frames = rot @ frames
        heads, tails = s * heads @ rot.T + t, s * tails @ rot.T + t
    arm = bpy.data.armatures.new(name)
    arm["kirin_rest_joints"] = rest_joints.ravel().tolist()
    if bind_rotmats is not None:
        arm["kirin_bind_rotmats"] = bind_rotmats.ravel().tolist()
    if bind_translation is not None:
        arm["kirin_bind_translation"] = bind_translation.tolist()
    if placement is not None:
        arm["kirin_placement"] = placement.ravel().tolist()
    obj = bpy.data.objects.new(name, arm)
    if matrix_world is not None:
        obj.matrix_world = Matrix(np.asarray(matrix_world, dtype=np.float64).tolist())
    _collection(collection).objects.link(obj)
    _object_mode()
    make_active(obj)
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        ebones = []
        for j, bone_name in enumerate(JOINT_NAMES):
            eb = arm.edit_bones.new(bone_name)
            eb.head = heads[j]
            eb.tail = tails[j]
            m = np.eye(4)
            m[:3, :3] = frames[j]
            m[:3, 3] = heads[j]
            eb.matrix = Matrix(m.tolist())          # sets the roll (and keeps head and length)
            eb.use_connect = False
            eb.use_deform = True
            if PARENTS[j] >= 0:
                eb.parent = ebones[PARENTS[j]]
            ebones.append(eb)
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    got = armature_rest_frames(obj)
    err = float(np.abs(got - frames).max())
    if err > tolerance:
        raise KirinError(f"Blender changed the bone frames of {name!r} by {err:.2e}; the armature does not follow "
                         "the Kirin convention.")
    head_err = float(np.abs(armature_rest_heads(obj) - heads).max())
    if head_err > 1e-4 * max(1.0, float(np.abs(heads).max())):
        raise KirinError(f"Blender moved the bone heads of {name!r} by {head_err:.2e}.")
    for pb in obj.pose.bones:
        pb.rotation_mode = "QUATERNION"
    obj.data.display_type = "STICK"
    obj.show_in_front = True
    return obj


def _bone_matrices(arm_obj) -> np.ndarray:
    bones = arm_obj.data.bones
    _check_bones(arm_obj)
    buf = np.empty(len(bones) * 16, dtype=np.float32)
    bones.foreach_get("matrix_local", buf)
    mats = buf.reshape(-1, 4, 4).transpose(0, 2, 1)   # foreach_get gives Blender's column-major storage
    order = [bones.find(n) for n in JOINT_NAMES]
    return mats[order].astype(np.float64)


def _check_bones(arm_obj) -> None:
    if arm_obj is None or arm_obj.type != "ARMATURE":
        raise KirinError(f"{getattr(arm_obj, 'name', arm_obj)!r} is not an armature object.")
    missing = [n for n in JOINT_NAMES if n not in arm_obj.data.bones]
    if missing:
        raise KirinError(f"The armature {arm_obj.name!r} lacks the Kirin bone(s) {', '.join(missing[:5])}"
                         f"{' …' if len(missing) > 5 else ''}.")


def armature_rest_frames(arm_obj) -> np.ndarray:
    """(35, 3, 3) rest rotations (``bone.matrix_local``) of the Kirin bones, in JOINT_NAMES order."""
    return _bone_matrices(arm_obj)[:, :3, :3]


def armature_bind_rotmats(arm_obj) -> np.ndarray | None:
    """θ_bind (35, 3, 3) stored by :func:`build_armature` for an auto-rigged asset, or None (bound at zero pose)."""
    data = arm_obj.data.get("kirin_bind_rotmats")
    return None if data is None else np.asarray(list(data), dtype=np.float64).reshape(NUM_JOINTS, 3, 3)


def similarity_parts(placement: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(s, R, t) of a 4×4 similarity ``[s·R | t]`` (R a proper rotation); one sentence if it is not one."""
    a = np.asarray(placement, dtype=np.float64)[:3, :3]
    det = float(np.linalg.det(a))
    if not np.all(np.isfinite(placement)) or det <= 0:
        raise KirinError("The rig placement is not a proper similarity (scale × rotation + translation).")
    s = float(np.cbrt(det))
    rot = a / s
    if float(np.abs(rot.T @ rot - np.eye(3)).max()) > 1e-6:
        raise KirinError("The rig placement has a non-uniform scale or shear; the bones cannot carry it.")
    return s, rot, np.asarray(placement, dtype=np.float64)[:3, 3].copy()


def armature_placement(arm_obj) -> np.ndarray:
    """The rig→asset similarity applied into the bones by :func:`build_armature` (identity when none was)."""
    data = arm_obj.data.get("kirin_placement")
    return np.eye(4) if data is None else np.asarray(list(data), dtype=np.float64).reshape(4, 4)


def armature_bind_translation(arm_obj) -> np.ndarray:
    """The bind pose's root offset (rig frame) stored by :func:`build_armature` (zero when none was)."""
    data = arm_obj.data.get("kirin_bind_translation")
    return np.zeros(3) if data is None else np.asarray(list(data), dtype=np.float64).reshape(3)


def armature_rig_frames(arm_obj) -> np.ndarray:
    """(35, 3, 3) the bones' rest frames in the *rig frame* (``Rᵀ · matrix_local``): what the core's conventions
    (``bone_frames``) are written in, whether or not the placement was applied into the bones."""
    _, rot, _ = similarity_parts(armature_placement(arm_obj))
    return rot.T @ armature_rest_frames(arm_obj)


def armature_zero_pose_joints(arm_obj) -> np.ndarray:
    """(35, 3) zero-pose joints stored by :func:`build_armature` (falls back to the bone heads)."""
    data = arm_obj.data.get("kirin_rest_joints")
    if data is None:
        return armature_rest_heads(arm_obj)
    return np.asarray(list(data), dtype=np.float64).reshape(NUM_JOINTS, 3)


def armature_rest_heads(arm_obj) -> np.ndarray:
    """(35, 3) rest bone heads (armature space) in JOINT_NAMES order."""
    return _bone_matrices(arm_obj)[:, :3, 3]


# ---- skinning --------------------------------------------------------------------------------------------------
def write_vertex_groups(obj, weights, threshold: float = 1e-6, method: str = "auto") -> int:
    """One vertex group per joint (named as the bone) holding the weights above ``threshold``; returns the count of
    (vertex, group) entries written.

    ``method="attribute"`` writes each group as a float point attribute with ``foreach_set`` and converts it to a
    vertex group in C (``geometry.attribute_convert``); ``"batched"`` calls ``VertexGroup.add`` once per distinct
    weight value of each group; ``"naive"`` once per vertex (the reference the benchmark compares with); ``"auto"``
    is ``"attribute"`` with ``"batched"`` as the fallback.
    """
    w = np.asarray(weights.toarray() if hasattr(weights, "toarray") else weights, dtype=np.float64)
    n_verts = len(obj.data.vertices)
    if w.shape != (n_verts, NUM_JOINTS):
        raise KirinError(f"Skin weights of shape {w.shape} do not fit {obj.name!r} ({n_verts} vertices, "
                         f"{NUM_JOINTS} joints).")
    keep = w > threshold
    if method == "auto":
        try:
            return _groups_by_attribute(obj, w, keep)
        except (RuntimeError, AttributeError, TypeError):
            for name in JOINT_NAMES:
                vg = obj.vertex_groups.get(name)
                if vg is not None:
                    obj.vertex_groups.remove(vg)
            method = "batched"
    if method == "attribute":
        return _groups_by_attribute(obj, w, keep)
    count = 0
    for j, name in enumerate(JOINT_NAMES):
        vg = obj.vertex_groups.get(name) or obj.vertex_groups.new(name=name)
        idx = np.nonzero(keep[:, j])[0]
        if method == "naive":
            for i in idx:
                vg.add([int(i)], float(w[i, j]), "REPLACE")
        elif method == "batched":
            vals = w[idx, j].astype(np.float32)
            uniq, inv = np.unique(vals, return_inverse=True)
            order = np.argsort(inv, kind="stable")
            bounds = np.searchsorted(inv[order], np.arange(len(uniq) + 1))
            sorted_idx = idx[order]
            for u in range(len(uniq)):
                vg.add(sorted_idx[bounds[u]:bounds[u + 1]].tolist(), float(uniq[u]), "REPLACE")
        else:
            raise KirinError(f"Unknown vertex-group method {method!r}.")
        count += len(idx)
    return count


def _groups_by_attribute(obj, w: np.ndarray, keep: np.ndarray) -> int:
    mesh = obj.data
    _object_mode()
    # Every operator call updates the view layer, which re-evaluates a linked mesh each time; with the object
    # briefly out of its collections that update is free (the cost drops about 4x). Links, selection and the
    # active object are restored afterwards.
    view_layer = bpy.context.view_layer
    collections = list(obj.users_collection)
    was_active = view_layer.objects.active == obj
    was_selected = obj.select_get() if obj.name in view_layer.objects else False
    for coll in collections:
        coll.objects.unlink(obj)
    count = 0
    try:
        with bpy.context.temp_override(object=obj, active_object=obj, selected_objects=[obj],
                                       selected_editable_objects=[obj]):
            for j, name in enumerate(JOINT_NAMES):
                if name in obj.vertex_groups:
                    obj.vertex_groups.remove(obj.vertex_groups[name])
                col = np.where(keep[:, j], w[:, j], 0.0).astype(np.float32)
                if name in mesh.attributes:
                    mesh.attributes.remove(mesh.attributes[name])
                attr = mesh.attributes.new(name, "FLOAT", "POINT")
                attr.data.foreach_set("value", col)
                mesh.attributes.active = attr
                res = bpy.ops.geometry.attribute_convert(mode="VERTEX_GROUP")
                if "FINISHED" not in res or name not in obj.vertex_groups:
                    raise RuntimeError(f"attribute_convert did not make the vertex group {name}")
                count += int(keep[:, j].sum())
    finally:
        for coll in collections:
            coll.objects.link(obj)
        if was_selected:
            obj.select_set(True)
        if was_active:
            view_layer.objects.active = obj
    return count


def _group_entries(obj) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every (vertex, vertex-group index, weight) entry of a mesh object, as three flat arrays. Blender has no bulk
    read of vertex-group weights, so this is the one loop over them (0.07 s on 50k vertices)."""
    counts, groups, weights = [], [], []
    for v in obj.data.vertices:
        gs = v.groups
        counts.append(len(gs))
        for g in gs:
            groups.append(g.group)
            weights.append(g.weight)
    vertex = np.repeat(np.arange(len(counts)), np.asarray(counts, dtype=np.int64))
    return vertex, np.asarray(groups, dtype=np.int64), np.asarray(weights, dtype=np.float64)


def vertex_group_weights(obj) -> np.ndarray:
    """(V, 35) weights read back from the vertex groups named like the joints (missing groups give zeros)."""
    out = np.zeros((len(obj.data.vertices), NUM_JOINTS))
    col = np.full(max(len(obj.vertex_groups), 1), -1, dtype=np.int64)
    for vg in obj.vertex_groups:
        if vg.name in JOINT_NAMES:
            col[vg.index] = JOINT_NAMES.index(vg.name)
    vertex, group, weight = _group_entries(obj)
    joint = col[group] if group.size else group
    ok = joint >= 0
    out[vertex[ok], joint[ok]] = weight[ok]
    return out


def vertex_influences(obj, bone_names: list[str], k: int = 4,
                      deforming: set[str] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(V, k) joints (indices into ``bone_names``) and weights of each vertex: its ``k`` largest vertex-group
    weights on groups named like the bones (only those in ``deforming`` when given — the Armature modifier ignores
    a non-deforming bone's group), normalised: what a glTF skin holds."""
    col = {b: i for i, b in enumerate(bone_names) if deforming is None or b in deforming}
    group_joint = np.full(max(len(obj.vertex_groups), 1), -1, dtype=np.int64)
    for vg in obj.vertex_groups:
        group_joint[vg.index] = col.get(vg.name, -1)
    vertex, group, weight = _group_entries(obj)
    joint = group_joint[group] if group.size else group
    ok = joint >= 0
    return top_influences(vertex[ok], joint[ok], weight[ok], len(obj.data.vertices), k)


def skin_to_armature(mesh_obj, arm_obj, modifier_name: str = "Armature"):
    """Parent the mesh to the armature (keeping its world placement) and add an Armature modifier using vertex
    groups. Returns the modifier."""
    mesh_obj.parent = arm_obj
    mesh_obj.matrix_parent_inverse = arm_obj.matrix_world.inverted()
    mod = mesh_obj.modifiers.get(modifier_name) or mesh_obj.modifiers.new(modifier_name, "ARMATURE")
    mod.object = arm_obj
    mod.use_vertex_groups = True
    mod.use_bone_envelopes = False
    mod.use_deform_preserve_volume = False
    return mod


def rigged_mesh(name: str, verts, faces, weights, rest_joints, collection=None, threshold: float = 1e-6):
    """Armature + skinned mesh in one call: (armature object, mesh object)."""
    arm = build_armature(f"{name}_rig", rest_joints, collection)
    mesh = mesh_object_from_arrays(name, verts, faces, collection)
    write_vertex_groups(mesh, weights, threshold)
    skin_to_armature(mesh, arm)
    return arm, mesh


def template_objects(asset, collection=None):
    """The template asset (:func:`kirin_core.pipeline.template_asset`: shaped, standing on the floor) as an armature
    and a skinned mesh named after it: (armature object, mesh object)."""
    return rigged_mesh(asset.name, asset.vertices, asset.faces, asset.weights, asset.joints, collection)


# ---- animation -------------------------------------------------------------------------------------------------
def continuous_quaternions(quats: np.ndarray) -> np.ndarray:
    """Flip quaternion signs along time so neighbouring keys lie in one hemisphere (q and −q are the same rotation;
    this keeps Blender's component-wise key interpolation short). (T, …, 4); vectorised: a key's sign is the product
    of the sign changes up to it."""
    q = np.asarray(quats, dtype=np.float64)
    if len(q) < 2:
        return q.copy()
    step = np.where(np.sum(q[1:] * q[:-1], axis=-1) < 0, -1.0, 1.0)
    sign = np.concatenate([np.ones((1,) + step.shape[1:]), np.cumprod(step, axis=0)], 0)
    return q * sign[..., None]


def new_action(arm_obj, name: str):
    """A new action for ``arm_obj`` (a slot, a layer and a keyframe strip on Blender 4.4+): (action, slot or None,
    the F-curve collection, the group collection)."""
    action = bpy.data.actions.new(name)
    action.use_fake_user = False
    if arm_obj.animation_data is None:
        arm_obj.animation_data_create()
    if SLOTTED_ACTIONS:
        slot = action.slots.new(id_type="OBJECT", name=arm_obj.name)
        strip = action.layers.new("Layer").strips.new(type="KEYFRAME")
        bag = strip.channelbag(slot, ensure=True)
        return action, slot, bag.fcurves, bag.groups
    return action, None, action.fcurves, action.groups


def write_keys(fcurves, groups, channels, key_frames: np.ndarray) -> None:
    """One F-curve per ``(bone, data path, index, values)`` of ``channels``, grouped by bone, keyed at ``key_frames``
    (linear) with ``keyframe_points.add`` + ``foreach_set``."""
    n = len(key_frames)
    group_of: dict[str, object] = {}
    co = np.empty((n, 2), dtype=np.float32)
    co[:, 0] = key_frames
    interp = np.full(n, _LINEAR, dtype=np.int32)
    for bone, path, index, values in channels:
        fc = fcurves.new(path, index=index)
        if bone not in group_of:
            group_of[bone] = groups.new(bone)
        fc.group = group_of[bone]
        fc.keyframe_points.add(n)
        co[:, 1] = values
        fc.keyframe_points.foreach_set("co", co.ravel())
        fc.keyframe_points.foreach_set("interpolation", interp)
        fc.update()


def assign_action(arm_obj, action, slot) -> None:
    arm_obj.animation_data.action = action
    if slot is not None:
        arm_obj.animation_data.action_slot = slot


def bake_motion(arm_obj, rotmats, root_translation=None, fps: float = 20.0, action_name: str = "Kirin",
                frame_start: int = 1, set_scene_range: bool = True):
    """Key a motion onto the armature as one new action and assign it; returns the action.

    ``rotmats`` (T, 35, 3, 3) are core local rotations, ``root_translation`` (T, 3) root offsets (both in the rig
    frame, as :meth:`kirin_core.rig.autorig.RigResult.animate` takes them; the placement and bind offset stored by
    :func:`build_armature` are applied here, so Blender shows what ``animate`` computes). The motion is re-timed
    onto whole scene frames from ``frame_start`` (:func:`kirin_core.motion.resample.onto_whole_frames`: first and
    last frame kept, the span rounded to whole scene frames), so every exporter sees the same keys at any scene fps.
    Quaternions come from ``bone_frames.local_to_pose_quaternions`` with the armature's own rest frames.
    """
    _check_bones(arm_obj)
    rotmats = np.asarray(rotmats, dtype=np.float64)
    if rotmats.ndim != 4 or rotmats.shape[1:] != (NUM_JOINTS, 3, 3) or len(rotmats) == 0:
        raise KirinError(f"A motion needs (T, {NUM_JOINTS}, 3, 3) rotations, got shape {rotmats.shape}.")
    if not np.all(np.isfinite(rotmats)):
        raise KirinError("The motion contains NaN or infinite rotations.")
    n = len(rotmats)
    if root_translation is not None:
        root_translation = np.asarray(root_translation, dtype=np.float64)
        if root_translation.shape != (n, 3) or not np.all(np.isfinite(root_translation)):
            raise KirinError(f"The root translation must be ({n}, 3) finite values, got {root_translation.shape}.")
    if fps <= 0:
        raise KirinError(f"The motion fps must be positive, got {fps}.")
    if root_translation is None and np.any(armature_bind_translation(arm_obj) != 0):
        root_translation = np.zeros((n, 3))     # (the zero-pose root is off the bind root: key where it stands)
    if root_translation is None:
        arm_obj.pose.bones[JOINT_NAMES[0]].location = (0.0, 0.0, 0.0)   # (not left where an earlier take put it)
    scene = bpy.context.scene
    scene_fps = scene.render.fps / scene.render.fps_base
    rotmats, root_translation = _resample.onto_whole_frames(rotmats, root_translation, fps, scene_fps)
    n = len(rotmats)
    # Core motion lives in the rig frame. With the placement [s·R | t] applied into the bones, a pose-bone
    # quaternion is the same as in the rig frame (every rest frame is R·E, so Rᵀ cancels), and the root's location
    # is the rig-frame root offset from the bind root, × s, in the root bone's rig-frame rest axes.
    scale, _, _ = similarity_parts(armature_placement(arm_obj))
    frames = armature_rig_frames(arm_obj)
    quats = continuous_quaternions(                                                           # (T, 35, 4)
        _bf.local_to_pose_quaternions(rotmats, frames, armature_bind_rotmats(arm_obj)))
    key_frames = frame_start + np.arange(n, dtype=np.float64)

    channels: list[tuple[str, str, int, np.ndarray]] = []
    for j, name in enumerate(JOINT_NAMES):
        path = f'pose.bones["{name}"].rotation_quaternion'
        for c in range(4):
            channels.append((name, path, c, quats[:, j, c]))
    if root_translation is not None:
        loc = _bf.root_location(scale * (root_translation - armature_bind_translation(arm_obj)), frames)
        path = f'pose.bones["{JOINT_NAMES[0]}"].location'
        for c in range(3):
            channels.append((JOINT_NAMES[0], path, c, loc[:, c]))

    action, slot, fcurves, groups = new_action(arm_obj, action_name)
    write_keys(fcurves, groups, channels, key_frames)
    assign_action(arm_obj, action, slot)
    for pb in arm_obj.pose.bones:
        pb.rotation_mode = "QUATERNION"
    if set_scene_range:
        scene.frame_start = frame_start
        scene.frame_end = int(np.ceil(key_frames[-1]))
    return action


def action_channels(action):
    """(fcurves, groups) collections that new F-curves of ``action`` go into (its first slot's channel bag on 4.4+)."""
    if SLOTTED_ACTIONS:
        if not len(action.slots) or not len(action.layers) or not len(action.layers[0].strips):
            raise KirinError(f"The action {action.name!r} has no slot to add channels to.")
        bag = action.layers[0].strips[0].channelbag(action.slots[0], ensure=True)
        return bag.fcurves, bag.groups
    return action.fcurves, action.groups


def action_fcurves(action, arm_obj=None):
    """The F-curves of an action on any supported Blender (slotted 4.4+ or legacy)."""
    if SLOTTED_ACTIONS:
        out = []
        for layer in action.layers:
            for strip in layer.strips:
                for slot in action.slots:
                    bag = strip.channelbag(slot)
                    if bag is not None:
                        out.extend(bag.fcurves)
        return out
    return list(action.fcurves)


# ---- evaluation ------------------------------------------------------------------------------------------------
def evaluated_vertices(obj, frame: float | None = None, world: bool = True) -> np.ndarray:
    """(V, 3) vertices of ``obj`` after modifiers (the Armature deformation) at ``frame`` via the depsgraph."""
    scene = bpy.context.scene
    if frame is not None:
        whole = int(np.floor(frame))
        scene.frame_set(whole, subframe=float(frame) - whole)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    ob_eval = obj.evaluated_get(depsgraph)
    mesh = ob_eval.to_mesh()
    try:
        co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
        mesh.vertices.foreach_get("co", co)
    finally:
        ob_eval.to_mesh_clear()
    co = co.reshape(-1, 3).astype(np.float64)
    if world:
        mw = np.array(ob_eval.matrix_world, dtype=np.float64)
        co = co @ mw[:3, :3].T + mw[:3, 3]
    return co
