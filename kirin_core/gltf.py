"""A small bpy-free glTF 2.0 / GLB reader (numpy only): the one glTF reader of Kirin, and the GLB container's writer
(:func:`write_glb`, for :mod:`kirin_core.gltf_skin`'s rewrite of an exported file).

It reads what Kirin needs from rigged, animated assets — the node hierarchy (TRS or matrix) with world matrices,
meshes (positions, normals, indices, ``JOINTS_0``/``WEIGHTS_0``; primitives merged, optionally welded at seams),
skins (joint nodes, inverse bind matrices) and animations (per node channel: sampler times, values, interpolation).
Everything stays in glTF's own frame (Y up, +Z forward); :func:`y_up_to_z_up` is the one conversion to Kirin's frame
(Z up, the asset's front −Y) and callers apply it at the file boundary. Node and channel rotations keep glTF's
(x, y, z, w) order (convert with :func:`quat_xyzw_to_matrix`). Sparse accessors, data URIs and external ``.bin``
buffers beside a ``.gltf`` are read; Draco/meshopt compression is refused with a KirinError sentence.
"""
from __future__ import annotations

import base64
import json
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import KirinError
from .fileio import read_bytes

_COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_NORM_DIV = {np.int8: 127.0, np.uint8: 255.0, np.int16: 32767.0, np.uint16: 65535.0}

# glTF (Y up, asset front +Z, left +X) → Kirin (Z up, front −Y, left +X): (x, y, z) ↦ (x, −z, y).
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def y_up_to_z_up(points: np.ndarray) -> np.ndarray:
    """Map (..., 3) points or directions from glTF's Y-up frame to Kirin's Z-up, front −Y frame."""
    return np.asarray(points, dtype=np.float64) @ Y_UP_TO_Z_UP.T


def y_up_to_z_up_matrix(matrices: np.ndarray) -> np.ndarray:
    """Conjugate (..., 4, 4) glTF transforms into Kirin's frame (C · M · C⁻¹)."""
    c = np.eye(4)
    c[:3, :3] = Y_UP_TO_Z_UP
    return c @ np.asarray(matrices, dtype=np.float64) @ c.T


def quat_xyzw_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) glTF quaternions (x, y, z, w) → (..., 3, 3) rotation matrices."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def trs_matrix(translation=None, rotation_xyzw=None, scale=None) -> np.ndarray:
    """A 4×4 matrix T · R · S from glTF TRS (defaults: identity)."""
    m = np.eye(4)
    r = np.eye(3) if rotation_xyzw is None else quat_xyzw_to_matrix(np.asarray(rotation_xyzw))
    s = np.ones(3) if scale is None else np.asarray(scale, dtype=np.float64)
    m[:3, :3] = r * s[None, :]
    if translation is not None:
        m[:3, 3] = translation
    return m


@dataclass
class Node:
    index: int
    name: str
    parent: int                      # −1 for a scene root
    children: list[int]
    translation: np.ndarray          # (3,)
    rotation: np.ndarray             # (4,) x, y, z, w (glTF order)
    scale: np.ndarray                # (3,)
    matrix: np.ndarray | None        # (4, 4) when the node gives a matrix instead of TRS
    mesh: int | None = None
    skin: int | None = None

    @property
    def local_matrix(self) -> np.ndarray:
        if self.matrix is not None:
            return self.matrix.copy()
        return trs_matrix(self.translation, self.rotation, self.scale)


@dataclass
class MeshData:
    """One glTF mesh with its primitives merged (vertex arrays concatenated, indices offset)."""

    name: str
    positions: np.ndarray                # (V, 3) float64
    faces: np.ndarray                    # (F, 3) int64 (triangles only)
    normals: np.ndarray | None = None    # (V, 3)
    joints: np.ndarray | None = None     # (V, 4) int64, indices into the skin's joint list
    weights: np.ndarray | None = None    # (V, 4) float64
    primitive_of_vertex: np.ndarray | None = None  # (V,) which primitive each vertex came from


@dataclass
class Skin:
    name: str
    joints: list[int]                    # node indices
    inverse_bind_matrices: np.ndarray    # (J, 4, 4)
    skeleton: int | None = None


@dataclass
class Channel:
    node: int
    path: str                            # "translation" | "rotation" | "scale" | "weights"
    times: np.ndarray                    # (K,) seconds
    values: np.ndarray                   # (K, C) — rotations as glTF (x, y, z, w); CUBICSPLINE keeps (K, 3, C)
    interpolation: str                   # "LINEAR" | "STEP" | "CUBICSPLINE"


@dataclass
class Animation:
    name: str
    channels: list[Channel] = field(default_factory=list)

    @property
    def duration(self) -> float:
        return max((float(c.times[-1]) for c in self.channels if len(c.times)), default=0.0)


class GLTF:
    """A parsed glTF asset. Build with :func:`load_gltf`."""

    def __init__(self, doc: dict, buffers: list[bytes], where: str):
        self.doc, self.buffers, self.where = doc, buffers, where
        self.nodes = self._read_nodes()
        self.skins = [self._read_skin(i) for i in range(len(doc.get("skins", [])))]
        self.animations = [self._read_animation(i) for i in range(len(doc.get("animations", [])))]

    # ---- accessors --------------------------------------------------------------------------------------------
    def accessor(self, index: int) -> np.ndarray:
        """The data of an accessor as a (count, ncomp) float64/int array (normalised ints become floats)."""
        try:
            acc = self.doc["accessors"][index]
            dtype = _COMPONENT[acc["componentType"]]
            ncomp = _NCOMP[acc["type"]]
            count = int(acc["count"])
            out = np.zeros((count, ncomp), dtype=dtype)
            if "bufferView" in acc:
                bv = self.doc["bufferViews"][acc["bufferView"]]
                buf = self.buffers[bv["buffer"]]
                itemsize = np.dtype(dtype).itemsize
                start = int(bv.get("byteOffset", 0)) + int(acc.get("byteOffset", 0))
                stride = int(bv.get("byteStride", 0)) or itemsize * ncomp
                end = start + stride * (count - 1) + itemsize * ncomp if count else start
                if end > len(buf) or end > int(bv.get("byteOffset", 0)) + int(bv["byteLength"]):
                    raise KirinError(f"{self.where} is truncated or corrupt (accessor {index} runs past its buffer).")
                raw = np.frombuffer(buf, dtype=np.uint8, count=end - start, offset=start)
                if stride == itemsize * ncomp:
                    out = raw.view(dtype).reshape(count, ncomp).copy()
                else:
                    rows = np.lib.stride_tricks.as_strided(raw, shape=(count, itemsize * ncomp), strides=(stride, 1))
                    out = np.ascontiguousarray(rows).view(dtype).reshape(count, ncomp).copy()
            sparse = acc.get("sparse")
            if sparse:
                n = int(sparse["count"])
                idx = self._raw_view(sparse["indices"], _COMPONENT[sparse["indices"]["componentType"]], n, 1)[:, 0]
                vals = self._raw_view(sparse["values"], dtype, n, ncomp)
                out[idx.astype(np.int64)] = vals
        except KirinError:
            raise
        except (KeyError, IndexError, TypeError, ValueError) as exc:
            raise KirinError(f"{self.where} has a malformed accessor {index} ({exc}).") from None
        if acc.get("normalized") and dtype in _NORM_DIV:
            return np.maximum(out.astype(np.float64) / _NORM_DIV[dtype], -1.0)
        return out.astype(np.float64) if dtype == np.float32 else out.astype(np.int64)

    def _raw_view(self, spec: dict, dtype, count: int, ncomp: int) -> np.ndarray:
        bv = self.doc["bufferViews"][spec["bufferView"]]
        buf = self.buffers[bv["buffer"]]
        start = int(bv.get("byteOffset", 0)) + int(spec.get("byteOffset", 0))
        nbytes = np.dtype(dtype).itemsize * ncomp * count
        if start + nbytes > len(buf):
            raise KirinError(f"{self.where} is truncated or corrupt (a sparse accessor runs past its buffer).")
        return np.frombuffer(buf, dtype=dtype, count=ncomp * count, offset=start).reshape(count, ncomp)

    # ---- nodes ------------------------------------------------------------------------------------------------
    def _read_nodes(self) -> list[Node]:
        raw = self.doc.get("nodes", [])
        parent = [-1] * len(raw)
        for i, n in enumerate(raw):
            for c in n.get("children", []):
                parent[c] = i
        nodes = []
        for i, n in enumerate(raw):
            m = n.get("matrix")
            nodes.append(Node(
                index=i, name=str(n.get("name", f"node{i}")), parent=parent[i], children=list(n.get("children", [])),
                translation=np.asarray(n.get("translation", [0, 0, 0]), np.float64),
                rotation=np.asarray(n.get("rotation", [0, 0, 0, 1]), np.float64),
                scale=np.asarray(n.get("scale", [1, 1, 1]), np.float64),
                matrix=None if m is None else np.asarray(m, np.float64).reshape(4, 4).T,  # column-major in glTF
                mesh=n.get("mesh"), skin=n.get("skin")))
        return nodes

    def node_index(self, name: str) -> int:
        for n in self.nodes:
            if n.name == name:
                return n.index
        raise KirinError(f"{self.where} has no node named {name!r}.")

    def world_matrices(self, local: list[np.ndarray] | None = None) -> np.ndarray:
        """(N, 4, 4) world matrices of all nodes (rest pose, or the given local matrices)."""
        local = [n.local_matrix for n in self.nodes] if local is None else local
        world: list[np.ndarray | None] = [None] * len(self.nodes)

        def solve(i: int, depth: int = 0) -> np.ndarray:
            if world[i] is None:
                if depth > len(self.nodes):
                    raise KirinError(f"{self.where} has a cycle in its node hierarchy.")
                p = self.nodes[i].parent
                world[i] = local[i] if p < 0 else solve(p, depth + 1) @ local[i]
            return world[i]

        return np.stack([solve(i) for i in range(len(self.nodes))]) if self.nodes else np.zeros((0, 4, 4))

    # ---- meshes -----------------------------------------------------------------------------------------------
    def mesh(self, index: int = 0, weld: bool = False, weld_tol: float = 1e-5) -> MeshData:
        """Mesh ``index`` with all triangle primitives merged; ``weld`` merges vertices at equal positions."""
        meshes = self.doc.get("meshes", [])
        if not 0 <= index < len(meshes):
            raise KirinError(f"{self.where} has no mesh {index} (it has {len(meshes)}).")
        m = meshes[index]
        pos, nor, jnt, wts, fac, prim_id = [], [], [], [], [], []
        offset = 0
        for pi, prim in enumerate(m.get("primitives", [])):
            if prim.get("mode", 4) != 4:
                continue
            if "extensions" in prim and ("KHR_draco_mesh_compression" in prim["extensions"]):
                raise KirinError(f"{self.where} uses Draco compression, which Kirin cannot read; re-export without it.")
            attrs = prim.get("attributes", {})
            if "POSITION" not in attrs:
                continue
            p = self.accessor(attrs["POSITION"])
            n = len(p)
            idx = self.accessor(prim["indices"])[:, 0] if "indices" in prim else np.arange(n)
            if idx.size % 3:
                raise KirinError(f"{self.where}: a triangle primitive of mesh {index} has {idx.size} indices.")
            if idx.size and (idx.min() < 0 or idx.max() >= n):
                raise KirinError(f"{self.where}: mesh {index} indexes vertices outside its primitive.")
            pos.append(p)
            nor.append(self.accessor(attrs["NORMAL"]) if "NORMAL" in attrs else np.full((n, 3), np.nan))
            jnt.append(self.accessor(attrs["JOINTS_0"]).astype(np.int64) if "JOINTS_0" in attrs
                       else np.zeros((n, 4), np.int64))
            wts.append(self.accessor(attrs["WEIGHTS_0"]) if "WEIGHTS_0" in attrs else np.zeros((n, 4)))
            fac.append(idx.reshape(-1, 3).astype(np.int64) + offset)
            prim_id.append(np.full(n, pi, np.int64))
            offset += n
        if not pos:
            raise KirinError(f"{self.where}: mesh {index} has no triangle primitives with positions.")
        has_skin = any("JOINTS_0" in p.get("attributes", {}) for p in m["primitives"])
        has_normals = all("NORMAL" in p.get("attributes", {}) for p in m["primitives"])
        out = MeshData(name=str(m.get("name", f"mesh{index}")), positions=np.concatenate(pos),
                       faces=np.concatenate(fac), normals=np.concatenate(nor) if has_normals else None,
                       joints=np.concatenate(jnt) if has_skin else None,
                       weights=np.concatenate(wts) if has_skin else None, primitive_of_vertex=np.concatenate(prim_id))
        return weld_mesh(out, weld_tol) if weld else out

    def skinned_mesh_node(self) -> int:
        """The first node that carries both a mesh and a skin."""
        for n in self.nodes:
            if n.mesh is not None and n.skin is not None:
                return n.index
        raise KirinError(f"{self.where} has no skinned mesh.")

    # ---- skins and animations ---------------------------------------------------------------------------------
    def _read_skin(self, i: int) -> Skin:
        s = self.doc["skins"][i]
        joints = list(s["joints"])
        ibm = (self.accessor(s["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)
               if "inverseBindMatrices" in s else np.broadcast_to(np.eye(4), (len(joints), 4, 4)).copy())
        if len(ibm) != len(joints):
            raise KirinError(f"{self.where}: skin {i} has {len(joints)} joints but {len(ibm)} inverse bind matrices.")
        return Skin(name=str(s.get("name", f"skin{i}")), joints=joints, inverse_bind_matrices=ibm,
                    skeleton=s.get("skeleton"))

    def _read_animation(self, i: int) -> Animation:
        a = self.doc["animations"][i]
        anim = Animation(name=str(a.get("name", f"animation{i}")))
        for ch in a.get("channels", []):
            target = ch.get("target", {})
            if "node" not in target:
                continue
            smp = a["samplers"][ch["sampler"]]
            times = self.accessor(smp["input"])[:, 0].astype(np.float64)
            values = self.accessor(smp["output"]).astype(np.float64)
            interp = smp.get("interpolation", "LINEAR")
            if interp == "CUBICSPLINE":
                values = values.reshape(len(times), 3, -1)
            elif target["path"] != "weights":
                values = values.reshape(len(times), -1)
            anim.channels.append(Channel(node=int(target["node"]), path=str(target["path"]), times=times,
                                         values=values, interpolation=interp))
        return anim

    def animation(self, name: str) -> Animation:
        for a in self.animations:
            if a.name == name:
                return a
        raise KirinError(f"{self.where} has no animation {name!r}; it has {', '.join(a.name for a in self.animations)}.")


def sample_channel(channel: Channel, t: np.ndarray) -> np.ndarray:
    """Values of a channel at times ``t`` (K',) — linear (slerp for rotations), step or cubic spline."""
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    times = channel.times
    if channel.interpolation == "CUBICSPLINE":
        vals = channel.values  # (K, 3, C): in-tangent, value, out-tangent
        k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1)
        k1 = np.minimum(k + 1, len(times) - 1)
        dt = np.where(k1 > k, times[k1] - times[k], 1.0)
        s = np.clip((t - times[k]) / dt, 0, 1)[:, None]
        p0, m0 = vals[k, 1], vals[k, 2] * dt[:, None]
        p1, m1 = vals[k1, 1], vals[k1, 0] * dt[:, None]
        out = ((2 * s**3 - 3 * s**2 + 1) * p0 + (s**3 - 2 * s**2 + s) * m0 + (-2 * s**3 + 3 * s**2) * p1
               + (s**3 - s**2) * m1)
    else:
        vals = channel.values
        if len(times) == 1:
            return np.repeat(vals[:1], len(t), axis=0)
        k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
        s = np.clip((t - times[k]) / np.maximum(times[k + 1] - times[k], 1e-12), 0, 1)[:, None]
        if channel.interpolation == "STEP":
            s = (s >= 1.0).astype(np.float64)
        a, b = vals[k], vals[k + 1]
        if channel.path == "rotation":
            dot = np.sum(a * b, axis=-1, keepdims=True)
            b = np.where(dot < 0, -b, b)
            dot = np.abs(dot)
            theta = np.arccos(np.clip(dot, -1, 1))
            sin = np.sin(theta)
            small = sin < 1e-6
            wa = np.where(small, 1 - s, np.sin((1 - s) * theta) / np.where(small, 1, sin))
            wb = np.where(small, s, np.sin(s * theta) / np.where(small, 1, sin))
            out = wa * a + wb * b
        else:
            out = (1 - s) * a + s * b
    if channel.path == "rotation":
        out = out / np.linalg.norm(out, axis=-1, keepdims=True)
    return out


def weld_mesh(mesh: MeshData, tol: float = 1e-5) -> MeshData:
    """Merge vertices whose positions agree within ``tol`` (relative to the mesh size); skin data of the first
    copy is kept, normals are averaged. Faces that collapse are dropped."""
    p = mesh.positions
    scale = float(np.ptp(p, axis=0).max()) if len(p) else 1.0
    key = np.round(p / max(tol * scale, 1e-12)).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    faces = inverse[mesh.faces]
    ok = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    normals = None
    if mesh.normals is not None:
        normals = np.zeros((len(first), 3))
        np.add.at(normals, inverse, np.nan_to_num(mesh.normals))
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    return MeshData(name=mesh.name, positions=p[first], faces=faces[ok], normals=normals,
                    joints=None if mesh.joints is None else mesh.joints[first],
                    weights=None if mesh.weights is None else mesh.weights[first],
                    primitive_of_vertex=None if mesh.primitive_of_vertex is None else mesh.primitive_of_vertex[first])


def _parse_glb(data: bytes, where: str) -> tuple[dict, list[bytes]]:
    if len(data) < 20:
        raise KirinError(f"{where} is truncated (a GLB file needs at least a 20-byte header).")
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    if magic != b"glTF":
        raise KirinError(f"{where} is not a glTF binary file (its header does not start with 'glTF').")
    if version != 2:
        raise KirinError(f"{where} is glTF version {version}; Kirin reads glTF 2.0.")
    if length > len(data):
        raise KirinError(f"{where} is truncated (its header says {length} bytes, the file has {len(data)}).")
    pos, doc, binary = 12, None, b""
    while pos + 8 <= length:
        clen, ctype = struct.unpack_from("<I4s", data, pos)
        chunk = data[pos + 8:pos + 8 + clen]
        if len(chunk) < clen:
            raise KirinError(f"{where} is truncated (a chunk runs past the end of the file).")
        if ctype == b"JSON":
            doc = _parse_json(chunk, where)
        elif ctype == b"BIN\x00" and not binary:
            binary = bytes(chunk)
        pos += 8 + clen
    if doc is None:
        raise KirinError(f"{where} has no JSON chunk, so it is not a usable GLB file.")
    return doc, [binary]


def _parse_json(raw: bytes, where: str) -> dict:
    try:
        doc = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise KirinError(f"{where} is not a glTF file (its JSON part cannot be parsed).") from None
    if not isinstance(doc, dict) or "asset" not in doc:
        raise KirinError(f"{where} is not a glTF file (it has no 'asset' block).")
    ver = str(doc["asset"].get("version", ""))
    if not ver.startswith("2"):
        raise KirinError(f"{where} is glTF version {ver or 'unknown'}; Kirin reads glTF 2.0.")
    required = set(doc.get("extensionsRequired", [])) - {"KHR_materials_unlit", "KHR_texture_transform"}
    if required:
        raise KirinError(f"{where} requires the glTF extension(s) {', '.join(sorted(required))}, which Kirin cannot read.")
    return doc


def read_glb(path: str | os.PathLike) -> tuple[dict, bytes]:
    """A GLB's JSON document and its binary chunk (one sentence if it is not a usable GLB)."""
    doc, buffers = _parse_glb(read_bytes(path, "glTF"), str(path))
    return doc, buffers[0]


def write_glb(path: str | os.PathLike, doc: dict, parts: list[bytes]) -> None:
    """Write a GLB from a JSON document and its binary buffer given as consecutive pieces (written one after the
    other, not joined: at 300k vertices the buffer is ~90 MB); both chunks padded to 4 bytes."""
    raw = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    raw += b" " * (-len(raw) % 4)
    size = sum(len(p) for p in parts)
    pad = b"\0" * (-size % 4)
    size += len(pad)
    total = 12 + 8 + len(raw) + (8 + size if size else 0)
    with open(path, "wb") as f:
        f.write(struct.pack("<4sII", b"glTF", 2, total))
        f.write(struct.pack("<I4s", len(raw), b"JSON"))
        f.write(raw)
        if size:
            f.write(struct.pack("<I4s", size, b"BIN\x00"))
            for p in parts:
                f.write(p)
            f.write(pad)


def load_gltf(path: str | os.PathLike) -> GLTF:
    """Parse a ``.glb`` or ``.gltf`` file; a file that is not glTF or is truncated raises one KirinError sentence."""
    path = Path(path)
    data = read_bytes(path, "glTF")
    where = str(path)
    if data[:4] == b"glTF":
        doc, buffers = _parse_glb(data, where)
    elif data.lstrip()[:1] == b"{":
        doc = _parse_json(data, where)
        buffers = []
        for i, b in enumerate(doc.get("buffers", [])):
            uri = b.get("uri", "")
            if uri.startswith("data:"):
                try:
                    buffers.append(base64.b64decode(uri.split(",", 1)[1]))
                except (IndexError, ValueError):
                    raise KirinError(f"{where}: buffer {i} has a malformed data URI.") from None
            else:
                bin_path = path.parent / uri
                if not bin_path.is_file():
                    raise KirinError(f"{where} refers to the buffer file {bin_path}, which does not exist.")
                buffers.append(bin_path.read_bytes())
    else:
        raise KirinError(f"{where} is not a glTF file (neither a GLB header nor JSON).")
    for i, b in enumerate(doc.get("buffers", [])):
        if i < len(buffers) and len(buffers[i]) < int(b.get("byteLength", 0)):
            raise KirinError(f"{where} is truncated (buffer {i} has {len(buffers[i])} of {b['byteLength']} bytes).")
    try:
        return GLTF(doc, buffers, where)
    except KirinError:
        raise
    except (KeyError, IndexError, TypeError, ValueError) as exc:
        raise KirinError(f"{where} is a malformed glTF file ({type(exc).__name__}: {exc}).") from None
