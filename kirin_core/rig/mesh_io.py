"""Loading and checking meshes to rig, outside Blender (trimesh), in Kirin's frame (Z up).

glTF/GLB files are Y-up by specification; they are turned Z-up here, at the file boundary, the way Blender's glTF
importer does (x, y, z)_gltf → (x, −z, y). OBJ/PLY/STL/OFF are taken as they are (their orientation is unknown; the
fit tries every axis-aligned orientation anyway). Inside Blender the add-on hands the evaluated mesh over as arrays
and only :func:`check_mesh` applies.
"""
from __future__ import annotations

import os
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


def check_mesh(vertices: np.ndarray, faces: np.ndarray, name: str = "the mesh") -> Mesh:
    """Validate arrays (finite, has faces, not too large); drop degenerate faces. One KirinError sentence if unusable."""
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
        raise KirinError(f"{name} has NaN or infinite vertex coordinates.")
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
    return Mesh(vertices=v, faces=f, parts=count_parts(len(v), f), name=name)


def count_parts(n_vertices: int, faces: np.ndarray) -> int:
    """Number of connected components among vertices that lie on faces."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    rows = np.concatenate([faces[:, 0], faces[:, 1]])
    cols = np.concatenate([faces[:, 1], faces[:, 2]])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_vertices, n_vertices))
    _, labels = connected_components(graph, directed=False)
    return int(len(np.unique(labels[np.unique(faces)])))


def load_mesh(path: str | os.PathLike) -> Mesh:
    """Load every mesh of a file, merged into one in Kirin's Z-up frame (world transforms of the scene applied)."""
    import trimesh

    path = Path(path)
    if not path.is_file():
        raise KirinError(f"The mesh file {path} does not exist.")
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


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals."""
    tri = vertices[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(n, faces[:, k], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-20)


def sample_surface(vertices: np.ndarray, faces: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    """Area-weighted random points on the surface (deterministic for ``seed``)."""
    rng = np.random.default_rng(seed)
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    pick = rng.choice(len(faces), size=count, p=area / area.sum())
    u, w = rng.random(count), rng.random(count)
    flip = u + w > 1
    u[flip], w[flip] = 1 - u[flip], 1 - w[flip]
    t = tri[pick]
    return t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + w[:, None] * (t[:, 2] - t[:, 0])
