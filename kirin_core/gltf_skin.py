"""Adding skins to a GLB after the fact: JOINTS_0/WEIGHTS_0, inverse bind matrices and the skin, written with numpy.

Why: Blender's glTF exporter builds each exported vertex's joints and weights in a Python loop over the vertices
(``primitive_extract``): `kirin rig` exported a 300k-vertex animal in 4.6 s with it and 2.8 s without (issue 18 §5).
The add-on's export (:func:`kirin_addon.export.export_glb`) therefore exports the armature and the mesh *without*
the skin, the mesh carrying each exported vertex's Blender vertex index as a temporary attribute, and this module
adds the skin from the Blender vertices' (V, 4) joints and weights — the same four largest influences, normalised,
that Blender's exporter writes — and drops the temporary attribute. bpy-free: the file in, the file out.

What it writes, per skinned mesh node (glTF 2.0 §3.7.3): ``JOINTS_0`` (unsigned byte, or short beyond 256 joints) and
``WEIGHTS_0`` (float, rows summing to 1) on every primitive; a skin whose joints are the armature's bone nodes in the
given order and whose inverse bind matrices are inverse(joint's world rest matrix) · (mesh node's world matrix) — so
the mesh's local vertices bind where they were — and the mesh node's own transform cleared (skinning ignores it). A
vertex with no influence goes to a ``neutral_bone`` joint under the armature node, as Blender's exporter does. The
binary chunk is rebuilt without the bytes nothing refers to any more.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import KirinError
from .gltf import GLTF, read_glb, write_glb

VERTEX_ATTRIBUTE = "_KIRIN_VERTEX"
NEUTRAL_BONE = "neutral_bone"
_FLOAT, _UBYTE, _USHORT = 5126, 5121, 5123
_ARRAY_BUFFER = 34962


@dataclass
class SkinSpec:
    """One skinned mesh: its node's name, its armature's node name, the joints' node names (joint k of ``joints``
    is ``joint_names[k]``) and each *Blender* vertex's four influences."""

    mesh_node: str
    armature_node: str
    joint_names: list[str]
    joints: np.ndarray          # (V, 4) int, indices into joint_names
    weights: np.ndarray         # (V, 4) float, ≥ 0


def top_influences(vertex: np.ndarray, joint: np.ndarray, weight: np.ndarray, n_vertices: int, k: int = 4,
                   min_weight: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """(V, k) joints and weights — the k largest of each vertex's (vertex, joint, weight) entries, weights at or
    below ``min_weight`` dropped (Blender's exporter drops those too), the rest normalised to sum 1 per vertex
    (a vertex with none keeps all-zero weights)."""
    vertex, joint, weight = (np.asarray(a).ravel() for a in (vertex, joint, weight))
    keep = weight > min_weight
    vertex, joint, weight = vertex[keep], joint[keep], weight[keep].astype(np.float64)
    order = np.lexsort((-weight, vertex))
    vertex, joint, weight = vertex[order], joint[order], weight[order]
    start = np.searchsorted(vertex, np.arange(n_vertices))
    rank = np.arange(len(vertex)) - start[vertex] if len(vertex) else np.zeros(0, dtype=np.int64)
    sel = rank < k
    joints = np.zeros((n_vertices, k), dtype=np.int64)
    weights = np.zeros((n_vertices, k), dtype=np.float64)
    joints[vertex[sel], rank[sel]] = joint[sel]
    weights[vertex[sel], rank[sel]] = weight[sel]
    total = weights.sum(1, keepdims=True)
    np.divide(weights, total, out=weights, where=total > 0)
    return joints, weights


class _Builder:
    """A GLB's document with its binary as one blob per buffer view, so views can be added and unused ones
    dropped before the binary is laid out again."""

    def __init__(self, doc: dict, binary: bytes):
        self.doc = doc
        if len(doc.get("buffers", [])) > 1:
            raise KirinError("Adding a skin needs a GLB with one buffer; this one has several.")
        self.blobs = []
        for v in doc.get("bufferViews", []):
            off = int(v.get("byteOffset", 0))
            self.blobs.append(binary[off:off + int(v["byteLength"])])

    def add_accessor(self, data: np.ndarray, component: int, kind: str, target: int | None = None) -> int:
        view = {"buffer": 0, "byteLength": int(data.nbytes)}
        if target is not None:
            view["target"] = target
        self.doc.setdefault("bufferViews", []).append(view)
        self.blobs.append(np.ascontiguousarray(data).tobytes())
        acc = {"bufferView": len(self.blobs) - 1, "componentType": component, "count": int(len(data)), "type": kind}
        self.doc.setdefault("accessors", []).append(acc)
        return len(self.doc["accessors"]) - 1

    def finish(self) -> list[bytes]:
        """Drop accessors and buffer views nothing refers to, renumber, and lay the binary out again (returned as
        its pieces, in order)."""
        doc = self.doc
        used_acc: set[int] = set()
        for mesh in doc.get("meshes", []):
            for prim in mesh.get("primitives", []):
                used_acc.update(prim.get("attributes", {}).values())
                if "indices" in prim:
                    used_acc.add(prim["indices"])
                for target in prim.get("targets", []):
                    used_acc.update(target.values())
        for skin in doc.get("skins", []):
            if "inverseBindMatrices" in skin:
                used_acc.add(skin["inverseBindMatrices"])
        for anim in doc.get("animations", []):
            for s in anim.get("samplers", []):
                used_acc.update((s["input"], s["output"]))
        accessors = doc.get("accessors", [])
        acc_map = {old: new for new, old in enumerate(sorted(used_acc))}
        used_view: set[int] = set()
        for i in acc_map:
            a = accessors[i]
            if "bufferView" in a:
                used_view.add(a["bufferView"])
            if "sparse" in a:
                used_view.update((a["sparse"]["indices"]["bufferView"], a["sparse"]["values"]["bufferView"]))
        for img in doc.get("images", []):
            if "bufferView" in img:
                used_view.add(img["bufferView"])
        view_map = {old: new for new, old in enumerate(sorted(used_view))}

        def remap_view(obj: dict) -> None:
            if "bufferView" in obj:
                obj["bufferView"] = view_map[obj["bufferView"]]

        new_acc = [accessors[i] for i in sorted(used_acc)]
        for a in new_acc:
            remap_view(a)
            if "sparse" in a:
                remap_view(a["sparse"]["indices"])
                remap_view(a["sparse"]["values"])
        for img in doc.get("images", []):
            remap_view(img)
        for mesh in doc.get("meshes", []):
            for prim in mesh.get("primitives", []):
                prim["attributes"] = {k: acc_map[v] for k, v in prim.get("attributes", {}).items()}
                if "indices" in prim:
                    prim["indices"] = acc_map[prim["indices"]]
                if "targets" in prim:
                    prim["targets"] = [{k: acc_map[v] for k, v in t.items()} for t in prim["targets"]]
        for skin in doc.get("skins", []):
            if "inverseBindMatrices" in skin:
                skin["inverseBindMatrices"] = acc_map[skin["inverseBindMatrices"]]
        for anim in doc.get("animations", []):
            for s in anim.get("samplers", []):
                s["input"], s["output"] = acc_map[s["input"]], acc_map[s["output"]]
        if new_acc:
            doc["accessors"] = new_acc
        else:
            doc.pop("accessors", None)
        views = doc.get("bufferViews", [])
        out, offset, new_views = [], 0, []
        for old in sorted(used_view):
            v, blob = dict(views[old]), self.blobs[old]
            pad = -offset % 4
            out.append(b"\0" * pad)
            offset += pad
            v["byteOffset"], v["byteLength"] = offset, len(blob)
            out.append(blob)
            offset += len(blob)
            new_views.append(v)
        if new_views:
            doc["bufferViews"] = new_views
            doc["buffers"] = [{"byteLength": offset + (-offset % 4)}]
        else:
            doc.pop("bufferViews", None)
            doc.pop("buffers", None)
        return out


def _find_node(nodes: list[dict], name: str, where: str, with_mesh: bool) -> int:
    """The one node called ``name`` that has a mesh (``with_mesh``) or has none (an armature's node)."""
    hits = [i for i, n in enumerate(nodes) if n.get("name") == name and ("mesh" in n) == with_mesh]
    if len(hits) != 1:
        raise KirinError(f"{where}: expected one {'mesh' if with_mesh else 'armature'} node named {name!r}, "
                         f"found {len(hits)}.")
    return hits[0]


def _descendants(nodes: list[dict], root: int) -> list[int]:
    out, stack = [], [root]
    while stack:
        i = stack.pop()
        out.append(i)
        stack.extend(nodes[i].get("children", []))
    return out


def add_skins(path: str | Path, skins: list[SkinSpec], drop_prefix: str = "_") -> None:
    """Rewrite the GLB at ``path`` with each :class:`SkinSpec` made a glTF skin (see the module docstring); the
    temporary vertex-index attribute, and every other attribute named with ``drop_prefix`` on any mesh (custom
    attributes the export did not ask for), is removed."""
    path = Path(path)
    where = str(path)
    doc, binary = read_glb(path)
    reader = GLTF(doc, [binary], where)
    world = reader.world_matrices()
    doc = json.loads(json.dumps(doc))          # a private copy: the reader keeps the original
    nodes = doc.get("nodes", [])
    b = _Builder(doc, binary)
    made: set[int] = set()
    for spec in skins:
        mesh_i = _find_node(nodes, spec.mesh_node, where, True)
        arm_i = _find_node(nodes, spec.armature_node, where, False)
        under = {nodes[i].get("name"): i for i in _descendants(nodes, arm_i) if i != arm_i}
        missing = [n for n in spec.joint_names if n not in under]
        if missing:
            raise KirinError(f"{where}: the armature {spec.armature_node!r} has no node for the bone(s) "
                             f"{', '.join(missing[:5])}.")
        joint_nodes = [under[n] for n in spec.joint_names]
        ibm = np.linalg.inv(world[joint_nodes]) @ world[mesh_i]
        joints = np.asarray(spec.joints, dtype=np.int64)
        weights = np.asarray(spec.weights, dtype=np.float64)
        total = weights.sum(1, keepdims=True)
        weights = np.divide(weights, total, out=np.zeros_like(weights), where=total > 0)
        mesh = doc["meshes"][nodes[mesh_i]["mesh"]]
        prims = []
        for prim in mesh.get("primitives", []):
            attrs = prim.get("attributes", {})
            if VERTEX_ATTRIBUTE not in attrs:
                raise KirinError(f"{where}: the mesh {spec.mesh_node!r} was written without its vertex indices.")
            idx = np.rint(reader.accessor(attrs[VERTEX_ATTRIBUTE])).astype(np.int64).ravel()
            if idx.size and (idx.min() < 0 or idx.max() >= len(joints)):
                raise KirinError(f"{where}: the mesh {spec.mesh_node!r} has vertex indices outside its "
                                 f"{len(joints)} vertices.")
            prims.append((prim, joints[idx], weights[idx]))
        neutral = any((w.sum(1) <= 0).any() for _, _, w in prims)
        if neutral:
            nodes.append({"name": NEUTRAL_BONE})
            nodes[arm_i].setdefault("children", []).append(len(nodes) - 1)
            joint_nodes = joint_nodes + [len(nodes) - 1]
            ibm = np.concatenate([ibm, (np.linalg.inv(world[arm_i]) @ world[mesh_i])[None]])
        big = len(joint_nodes) > 256
        for prim, j, w in prims:
            empty = w.sum(1) <= 0
            j, w = j.copy(), w.copy()
            j[empty], w[empty] = 0, 0.0
            j[empty, 0], w[empty, 0] = len(joint_nodes) - 1, 1.0
            j[w <= 0] = 0
            prim["attributes"]["JOINTS_0"] = b.add_accessor(j.astype(np.uint16 if big else np.uint8),
                                                            _USHORT if big else _UBYTE, "VEC4", _ARRAY_BUFFER)
            prim["attributes"]["WEIGHTS_0"] = b.add_accessor(w.astype(np.float32), _FLOAT, "VEC4", _ARRAY_BUFFER)
        # glTF wants the inverse bind matrices column-major.
        ibm_acc = b.add_accessor(np.ascontiguousarray(ibm.transpose(0, 2, 1)).astype(np.float32), _FLOAT, "MAT4")
        skin = {"name": spec.armature_node, "joints": joint_nodes, "inverseBindMatrices": ibm_acc}
        skins_doc = doc.setdefault("skins", [])
        # Blender's exporter writes the armature's skin even when no mesh uses it: ours takes its place.
        same = [i for i, sk in enumerate(skins_doc) if sk.get("name") == spec.armature_node and i not in made]
        if same:
            skins_doc[same[0]] = skin
        else:
            skins_doc.append(skin)
        made.add(same[0] if same else len(skins_doc) - 1)
        node = nodes[mesh_i]
        for key in ("translation", "rotation", "scale", "matrix"):
            node.pop(key, None)
        node["skin"] = same[0] if same else len(skins_doc) - 1
    for mesh in doc.get("meshes", []):          # the exporter's other custom attributes were not asked for either
        for prim in mesh.get("primitives", []):
            for name in [k for k in prim.get("attributes", {}) if k.startswith(drop_prefix)]:
                del prim["attributes"][name]
    write_glb(path, doc, b.finish())


__all__ = ["NEUTRAL_BONE", "VERTEX_ATTRIBUTE", "SkinSpec", "add_skins", "top_influences"]
