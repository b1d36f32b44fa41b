"""Loading and checking meshes to rig, outside Blender (trimesh), in Kirin's frame (Z up).

glTF/GLB files are Y-up by specification; they are turned Z-up here, at the file boundary, the way Blender's glTF
importer does (x, y, z)_gltf → (x, −z, y). OBJ/PLY/STL/OFF are taken as they are (their orientation is unknown; the
fit tries every axis-aligned orientation anyway). Inside Blender the add-on hands the evaluated mesh over as arrays
and only :func:`check_mesh` applies.
"""
from __future__ import annotations

import os
import re
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import KirinError
from ..gltf import Y_UP_TO_Z_UP

MAX_VERTICES = 5_000_000
MESH_SUFFIXES = {".glb", ".gltf", ".obj", ".ply", ".stl", ".off"}


@dataclass
class Mesh:
    """A triangle mesh as arrays; ``parts`` counts connected pieces (merged here)."""

    vertices: np.ndarray   # (V, 3) float64
    faces: np.ndarray      # (F, 3) int64
    parts: int = 1
    name: str = "mesh"

    @property
    def extent(self) -> float:
        return float(np.linalg.norm(self.vertices.max(0) - self.vertices.min(0)))


# Bad-input thresholds (DESIGN.md §11).
FLAT_THICKNESS = 0.02   # RMS spread along the smallest principal axis / along the largest: below it, a sheet
FAR_APART = 0.5         # pieces farther apart than this × the largest piece's size are separate objects
_GRID = 64              # cells along the longest side of the bounding box, for telling touching pieces from far ones


def check_mesh(vertices: np.ndarray, faces: np.ndarray, name: str = "the mesh", *, check_shape: bool = True) -> Mesh:
    """Validate arrays (finite, has faces, not too large); drop degenerate faces. One KirinError sentence if unusable.

    With ``check_shape`` (the default) two more refusals: a mesh whose pieces lie far apart (:func:`far_pieces`: two
    animals, or an animal and stray geometry, in one file) and a mesh with no volume (:func:`thickness`: a plane, a
    flat grid, a single sheet). Both are refused rather than half-handled: rigging only the largest piece would leave
    the rest unskinned and frozen in place inside the user's object (or delete the user's geometry), so the one
    sentence says how to separate or clean the mesh instead."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise KirinError(f"{name} has no vertices.")
    if f.size == 0:
        raise KirinError(f"{name} has no faces (a point cloud cannot be rigged); give it a surface first.")
    if f.ndim != 2 or f.shape[1] != 3:
        raise KirinError(f"{name} must be triangulated (faces of 3 vertices), got faces of shape {f.shape}.")
    f = f.astype(np.int64)
    if f.min() < 0 or f.max() >= len(v):
        raise KirinError(f"{name} has faces that refer to missing vertices.")
    if len(v) > MAX_VERTICES:
        raise KirinError(f"{name} has {len(v):,} vertices; Kirin rigs meshes of up to {MAX_VERTICES:,}.")
    if not np.all(np.isfinite(v)):
        raise KirinError(nonfinite_sentence(name, int((~np.isfinite(v)).any(1).sum()), len(v)))
    tri = v[f]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    extent = float(np.linalg.norm(v.max(0) - v.min(0)))
    if extent <= 0:
        raise KirinError(f"{name} has zero size.")
    good = area2 > (1e-12 * extent * extent)
    if not good.any():
        raise KirinError(f"{name} has only zero-area triangles.")
    f = f[good]
    used = np.unique(f)
    if len(used) < 4:
        raise KirinError(f"{name} is too small to rig (fewer than 4 vertices on faces).")
    labels = component_labels(len(v), f)
    parts = int(len(np.unique(labels[used])))
    if check_shape:
        far = far_pieces(v, f, labels, used=used) if parts > 1 else None
        if far is not None:
            n, gap = far
            raise KirinError(f"{name} is {n} separate pieces lying far apart (a gap of {gap:.1f}× the largest "
                             "piece's size): rig one animal per mesh — separate them (Edit Mode → Mesh → Separate → "
                             "By Loose Parts) or delete the stray geometry.")
        thick = max(surface_thickness(v, f), thickness(v[used]))   # (by area and by vertices: a big base
        # plate under an animal is flat by area, not by vertices)
        if thick < FLAT_THICKNESS:
            raise KirinError(f"{name} is flat, a single sheet with no volume (its thickness is {100 * thick:.2g} % of "
                             "its length): Kirin rigs a solid animal body, not a plane, a grid or one open surface.")
    return Mesh(vertices=v, faces=f, parts=parts, name=name)


def component_labels(n_vertices: int, faces: np.ndarray) -> np.ndarray:
    """(n_vertices,) connected-component label of each vertex (vertices on no face get their own labels)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    rows = np.concatenate([faces[:, 0], faces[:, 1]])
    cols = np.concatenate([faces[:, 1], faces[:, 2]])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_vertices, n_vertices))
    return connected_components(graph, directed=False)[1]


def count_parts(n_vertices: int, faces: np.ndarray) -> int:
    """Number of connected components among vertices that lie on faces."""
    labels = component_labels(n_vertices, faces)
    return int(len(np.unique(labels[np.unique(faces)])))


def thickness(points: np.ndarray) -> float:
    """RMS spread of ``points`` along their smallest principal axis over that along the largest (0 for a plane)."""
    c = np.asarray(points, dtype=np.float64)
    c = c[:: max(1, len(c) // 50000)] - c.mean(0)
    sv = np.linalg.svd(c, compute_uv=False)
    return float(sv[-1] / max(sv[0], 1e-300))


def surface_thickness(vertices: np.ndarray, faces: np.ndarray) -> float:
    """:func:`thickness` of the surface itself (area-weighted, exact second moments of the triangles; every k-th of
    more than 200k faces)."""
    faces = faces[:: max(1, len(faces) // 200_000)]
    tri = vertices[faces]
    g = tri.mean(1)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    w = area / max(float(area.sum()), 1e-300)
    mu = w @ g
    d = g - mu
    cov = (d * w[:, None]).T @ d
    e = (tri - g[:, None, :]).reshape(-1, 3)
    cov += (e * np.repeat(w, 3)[:, None]).T @ e / 12.0        # a uniform triangle's spread about its centroid
    ev = np.linalg.eigvalsh(cov)
    return float(np.sqrt(max(ev[0], 0.0) / max(ev[-1], 1e-300)))


def sample_surface_faces(vertices: np.ndarray, faces: np.ndarray, count: int, seed: int = 0, *,
                         square_root: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Area-weighted random points on the surface and the face each lies on (deterministic for ``seed``).

    Each point takes a face by area and two uniform draws (u, w), mapped into the triangle by folding the unit square
    (default), or with ``square_root`` by the square-root warp a + √u (1 − w)(b − a)… — the same draws, another
    point: the template builder's registration and its Chamfer table were made with it, so it keeps their figures."""
    rng = np.random.default_rng(seed)
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    pick = rng.choice(len(faces), size=count, p=area / area.sum())
    u, w = rng.random(count), rng.random(count)
    t = tri[pick]
    if square_root:
        s = np.sqrt(u)
        return (1 - s)[:, None] * t[:, 0] + (s * (1 - w))[:, None] * t[:, 1] + (s * w)[:, None] * t[:, 2], pick
    flip = u + w > 1
    u[flip], w[flip] = 1 - u[flip], 1 - w[flip]
    return t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + w[:, None] * (t[:, 2] - t[:, 0]), pick


def far_pieces(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray | None = None,
               far: float = FAR_APART, used: np.ndarray | None = None) -> tuple[int, float] | None:
    """(number of pieces, smallest gap / size of the largest piece) when the mesh's pieces lie far apart, else None.

    Connected components that touch or nearly touch (within about one cell of a 64-cell grid over the mesh: an eye
    in its socket, a saddle on the back, a low-poly mesh split at its seams, a base plate under the hooves) form one
    piece; the largest piece by surface area is the animal. Pieces whose gap to it is at most ``far`` × its size (the
    longest side of its bounding box: about 1.3 body lengths for an animal with its head and tail) join it, and so on;
    anything left is far away — a second animal, or stray geometry — and the mesh is reported."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if labels is None:
        labels = component_labels(len(v), f)
    used = np.unique(f) if used is None else used
    if len(np.unique(labels[used])) == 1:
        return None
    samples, sample_faces = sample_surface_faces(v, f, 20000)
    comp_of_face = labels[f[:, 0]]
    pts = np.concatenate([v[used], samples])
    comp = np.concatenate([labels[used], comp_of_face[sample_faces]])
    if len(np.unique(comp)) == 1:
        return None
    # Cells: points in one cell or in neighbouring cells are near; union components through shared cells.
    lo, hi = pts.min(0), pts.max(0)
    cell = float((hi - lo).max()) / _GRID or 1.0
    key = np.floor((pts - lo) / cell).astype(np.int64)
    dims = key.max(0) + 1
    flat = (key[:, 0] * dims[1] + key[:, 1]) * dims[2] + key[:, 2]
    cells, cell_of = np.unique(flat, return_inverse=True)
    cell_of = cell_of.reshape(-1)
    ucomp, comp_idx = np.unique(comp, return_inverse=True)
    comp_idx = comp_idx.reshape(-1)
    nc, nk = len(ucomp), len(cells)
    rows = [comp_idx]
    cols = [nc + cell_of]
    ck = np.stack(np.unravel_index(cells, tuple(dims)), 1)
    for off in np.ndindex(3, 3, 3):
        d = np.array(off) - 1
        if tuple(d) <= (0, 0, 0):
            continue                                    # each neighbour pair once
        nb = ck + d
        ok = np.all((nb >= 0) & (nb < dims), 1)
        nb_flat = np.ravel_multi_index(tuple(nb[ok].T), tuple(dims))
        pos = np.searchsorted(cells, nb_flat)
        pos = np.minimum(pos, nk - 1)
        hit = cells[pos] == nb_flat
        rows.append(nc + np.nonzero(ok)[0][hit])
        cols.append(nc + pos[hit])
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(len(r)), (r, c)), shape=(nc + nk, nc + nk))
    _, group = connected_components(graph, directed=False)
    piece = group[comp_idx]                              # piece of every point
    upiece, piece = np.unique(piece, return_inverse=True)
    piece = piece.reshape(-1)
    if len(upiece) == 1:
        return None
    # Surface area per piece from the samples (area-weighted), points per piece for sizes and gaps.
    n_v = len(used)
    area = np.bincount(piece[n_v:], minlength=len(upiece)).astype(np.float64)
    from scipy.spatial import cKDTree
    main = {int(np.argmax(area))}
    rest = set(range(len(upiece))) - main
    rng = np.random.default_rng(0)

    def subset(ids):
        idx = np.nonzero(np.isin(piece, list(ids)))[0]
        return pts[idx if len(idx) <= 20000 else rng.choice(idx, 20000, replace=False)]

    while rest:
        body = subset(main)
        size = float((body.max(0) - body.min(0)).max())
        tree = cKDTree(body)
        gaps = {k: float(tree.query(subset({k}), workers=1)[0].min()) for k in rest}
        near = {k for k, g in gaps.items() if g <= far * size}
        if not near:
            return len(rest) + 1, min(gaps.values()) / max(size, 1e-300)
        main |= near
        rest -= near
    return None


def load_mesh(path: str | os.PathLike) -> Mesh:
    """Load every mesh of a file, merged into one in Kirin's Z-up frame (world transforms of the scene applied)."""
    import trimesh

    from ..fileio import check_input_file
    path = check_input_file(path, "mesh")
    if path.suffix.lower() == ".fbx":
        raise KirinError(f"{path.name}: FBX files are read through Blender; use `kirin rig` or the add-on.")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise KirinError(f"{path.name} is not a mesh file Kirin can read ({', '.join(sorted(MESH_SUFFIXES))}).")
    try:
        scene = trimesh.load(str(path), force="scene", process=False)
    except Exception as exc:  # trimesh raises many types for broken files
        raise KirinError(f"{path.name} could not be read as a mesh ({type(exc).__name__}: {exc}).") from None
    meshes = []
    for node in scene.graph.nodes_geometry:
        transform, geom_name = scene.graph[node]
        geom = scene.geometry[geom_name]
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        v = trimesh.transform_points(np.asarray(geom.vertices, dtype=np.float64), transform)
        meshes.append((v, np.asarray(geom.faces, dtype=np.int64)))
    if not meshes:
        raise KirinError(f"{path.name} contains no triangle mesh (no faces).")
    offsets = np.cumsum([0] + [len(v) for v, _ in meshes])
    vertices = np.concatenate([v for v, _ in meshes])
    faces = np.concatenate([f + offsets[i] for i, (_, f) in enumerate(meshes)])
    if path.suffix.lower() in (".glb", ".gltf"):
        vertices = vertices @ Y_UP_TO_Z_UP.T
    vertices, faces = weld(vertices, faces)
    return check_mesh(vertices, faces, name=path.name)


def weld(vertices: np.ndarray, faces: np.ndarray, tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices closer than ``tol`` × extent (meshes split at UV/material seams become one surface)."""
    extent = float(np.linalg.norm(vertices.max(0) - vertices.min(0))) or 1.0
    key = np.round(vertices / (tol * extent)).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    return vertices[first], inverse[faces]


def face_normals(vertices: np.ndarray, faces: np.ndarray, unit: bool = True) -> np.ndarray:
    """(F, 3) face normals (right-hand rule); unit length, or with ``unit=False`` twice the face's area long."""
    tri = vertices[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return fn / np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-18) if unit else fn


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals."""
    fn = face_normals(vertices, faces, unit=False)
    n = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(n, faces[:, k], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-20)


def sample_surface(vertices: np.ndarray, faces: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    """Area-weighted random points on the surface (deterministic for ``seed``; :func:`sample_surface_faces`)."""
    return sample_surface_faces(vertices, faces, count, seed)[0]


# ---- raw file data: NaN/infinite vertices that an importer would hide ------------------------------------------------
def check_file_finite(path: str | os.PathLike) -> None:
    """Refuse a mesh file whose raw vertex data holds NaN or infinite coordinates, in one sentence.

    Blender's importers hide them: the OBJ, PLY and STL readers (and the FBX one) turn each NaN or infinite
    coordinate into 0, so the imported mesh looks finite with vertices pulled onto the axes, and the rig would be
    written. So the file is read here first (:func:`nonfinite_vertices`) — OBJ, ASCII and binary PLY and STL,
    GLB/glTF (plain float POSITION accessors) and OFF; a format or encoding it cannot read (Draco- or
    meshopt-compressed glTF, FBX: the add-on reads FBX with Blender's own parser) is left to the importer."""
    path = Path(path)
    try:
        bad = nonfinite_vertices(path)
    except (OSError, ValueError, KeyError, IndexError, struct.error):
        return                                           # unreadable here: the importer says what is wrong
    if bad:
        raise KirinError(nonfinite_sentence(path.name, bad))


def nonfinite_sentence(name: str, bad: int, total: int | None = None) -> str:
    """The one sentence for a mesh with ``bad`` NaN/infinite vertices."""
    count = f"{bad:,} vertex" if bad == 1 else f"{bad:,} vertices"
    if total is not None:
        count += f" of {total:,}"
    return (f"{name} has NaN or infinite vertex coordinates ({count}); fix or delete those vertices in the "
            "modelling tool and export it again.")


def nonfinite_vertices(path: str | os.PathLike) -> int | None:
    """Number of vertices with a NaN/infinite (or unreadable) coordinate in the file's raw data; None when this
    format or encoding is not read here."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".obj":
        return _count_bad_text(re.findall(rb"(?m)^[ \t]*v[ \t]+(\S+)[ \t]+(\S+)[ \t]+(\S+)", path.read_bytes()))
    if suffix == ".stl":
        return _stl_bad(path.read_bytes())
    if suffix == ".ply":
        return _ply_bad(path.read_bytes())
    if suffix == ".off":
        return _off_bad(path.read_bytes())
    if suffix in (".glb", ".gltf"):
        return _gltf_bad(path)
    return None


def _count_bad_text(rows) -> int:
    """Rows of 3 coordinate tokens (bytes) → how many hold a token that is not a finite number."""
    if not rows:
        return 0
    try:
        a = np.array(rows, dtype=np.float64)
        return int((~np.isfinite(a)).any(1).sum())
    except ValueError:                                   # some token is not a number at all (e.g. 1.#QNAN)
        bad = 0
        for row in rows:
            try:
                bad += not all(np.isfinite(float(x)) for x in row)
            except ValueError:
                bad += 1
        return bad


def _stl_bad(data: bytes) -> int | None:
    if len(data) >= 84:
        n = struct.unpack_from("<I", data, 80)[0]
        if len(data) == 84 + 50 * n:                     # binary STL
            rec = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]),
                                count=n, offset=84)
            return int((~np.isfinite(rec["v"])).any(2).sum())
    if data.lstrip()[:5].lower() == b"solid":
        return _count_bad_text(re.findall(rb"(?im)^[ \t]*vertex[ \t]+(\S+)[ \t]+(\S+)[ \t]+(\S+)", data))
    return None


_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def _ply_bad(data: bytes) -> int | None:
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        return None
    header = data[:end].decode("ascii", "replace").splitlines()
    body = data[data.index(b"\n", end) + 1:]
    fmt, elements = None, []
    for line in header:
        w = line.split()
        if not w:
            continue
        if w[0] == "format":
            fmt = w[1]
        elif w[0] == "element":
            elements.append((w[1], int(w[2]), []))
        elif w[0] == "property" and elements:
            elements[-1][2].append(w[1:])
    if not elements or elements[0][0] != "vertex":
        return None                                      # (vertices after other elements: not read here)
    _, n, props = elements[0]
    if any(p[0] == "list" for p in props):
        return None
    names = [p[1] for p in props]
    if not {"x", "y", "z"} <= set(names):
        return None
    cols = [names.index(c) for c in "xyz"]
    if fmt == "ascii":
        lines = body.split(b"\n", n)[:n]
        rows = [tuple(ln.split()[i] for i in cols) for ln in lines]
        return _count_bad_text(rows)
    order = "<" if fmt == "binary_little_endian" else ">"
    dt = np.dtype([(nm, order + _PLY_TYPES[p[0]]) for nm, p in zip(names, props)])
    rec = np.frombuffer(body, dtype=dt, count=n)
    xyz = np.stack([rec[c].astype(np.float64) for c in "xyz"], 1)
    return int((~np.isfinite(xyz)).any(1).sum())


def _off_bad(data: bytes) -> int | None:
    toks = re.sub(rb"#[^\n]*", b"", data).split()
    if not toks or not toks[0].endswith(b"OFF"):
        return None
    n = int(toks[1])
    return _count_bad_text([tuple(toks[4 + 3 * i: 7 + 3 * i]) for i in range(n)])


def _gltf_bad(path: Path) -> int | None:
    import base64
    import json
    data = path.read_bytes()
    bins: list[bytes | None] = []
    if data[:4] == b"glTF":
        length = struct.unpack_from("<I", data, 8)[0]
        off, doc, glb_bin = 12, None, None
        while off + 8 <= min(length, len(data)):
            clen, ctype = struct.unpack_from("<II", data, off)
            chunk = data[off + 8: off + 8 + clen]
            if ctype == 0x4E4F534A:
                doc = json.loads(chunk.decode("utf-8"))
            elif ctype == 0x004E4942:
                glb_bin = chunk
            off += 8 + clen
        if doc is None:
            return None
    else:
        doc = json.loads(data.decode("utf-8"))
        glb_bin = None
    if set(doc.get("extensionsRequired", [])) & {"KHR_draco_mesh_compression", "EXT_meshopt_compression"}:
        return None
    for i, buf in enumerate(doc.get("buffers", [])):
        uri = buf.get("uri")
        if uri is None:
            bins.append(glb_bin if i == 0 else None)
        elif uri.startswith("data:"):
            bins.append(base64.b64decode(uri.split(",", 1)[1]))
        else:
            from urllib.parse import unquote
            f = path.parent / unquote(uri)
            bins.append(f.read_bytes() if f.is_file() else None)
    bad, bounds_bad = 0, False
    seen = set()
    for mesh in doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            acc_i = prim.get("attributes", {}).get("POSITION")
            if acc_i is None or acc_i in seen:
                continue
            seen.add(acc_i)
            acc = doc["accessors"][acc_i]
            for key in ("min", "max"):                   # the JSON bounds themselves
                if any(x is None or not np.isfinite(x) for x in acc.get(key, [])):
                    bounds_bad = True
            if acc.get("componentType") != 5126 or acc.get("type") != "VEC3" or "bufferView" not in acc:
                continue
            view = doc["bufferViews"][acc["bufferView"]]
            raw = bins[view["buffer"]]
            if raw is None:
                continue
            start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
            stride = view.get("byteStride", 12)
            count = acc["count"]
            buf = np.frombuffer(raw, dtype=np.uint8, count=stride * (count - 1) + 12, offset=start)
            xyz = np.lib.stride_tricks.as_strided(buf, shape=(count, 12), strides=(stride, 1)).copy()
            pos = xyz.view("<f4").reshape(count, 3)
            bad += int((~np.isfinite(pos)).any(1).sum())
    return max(bad, int(bounds_bad))
