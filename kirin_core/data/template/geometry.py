"""Mesh primitives of the template builder: the uniform Laplacian, surface nets, mirror symmetry, ear refinement and
surface samples with normals (drawn by :func:`kirin_core.rig.mesh_io.sample_surface_faces`, the one sampler)."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from ...errors import KirinError
from ...rig.mesh_io import face_normals, sample_surface_faces

MIRROR_X = np.array([-1.0, 1.0, 1.0])


def uniform_laplacian(n: int, faces: np.ndarray) -> sp.csr_matrix:
    """(n, n) I − D⁻¹A over the mesh's edges (each neighbour weighted alike)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.concatenate([e, e[:, ::-1]])
    A = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    A.data[:] = 1.0
    deg = np.asarray(A.sum(1)).ravel()
    return (sp.identity(n) - sp.diags(1.0 / np.maximum(deg, 1)) @ A).tocsr()


def sample_surface(V: np.ndarray, F: np.ndarray, count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Area-uniform random surface points and their unit face normals (deterministic for a seed; the square-root
    warp of :func:`~kirin_core.rig.mesh_io.sample_surface_faces`)."""
    pts, faces = sample_surface_faces(V, F, count, seed, square_root=True)
    return pts, face_normals(V, F)[faces]


def surface_nets(F: np.ndarray, origin: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Polygonise the zero level of a sampled field (negative inside) into a triangle mesh (naive surface nets)."""
    inside = F < 0
    nx, ny, nz = F.shape
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    cin = np.stack([inside[i:nx - 1 + i, j:ny - 1 + j, k:nz - 1 + k] for i, j, k in corners], axis=-1)
    active = cin.any(-1) & ~cin.all(-1)
    cells = np.argwhere(active)
    index = -np.ones(active.shape, np.int64)
    index[tuple(cells.T)] = np.arange(len(cells))
    edges = [(a, b) for a in range(8) for b in range(a + 1, 8) if np.abs(corners[a] - corners[b]).sum() == 1]
    acc = np.zeros((len(cells), 3))
    cnt = np.zeros(len(cells))
    for a, b in edges:
        pa, pb = cells + corners[a], cells + corners[b]
        fa, fb = F[tuple(pa.T)], F[tuple(pb.T)]
        x = (fa < 0) != (fb < 0)
        t = np.where(x, fa / np.where(x, fa - fb, 1.0), 0.0)
        acc += np.where(x[:, None], pa + t[:, None] * (pb - pa), 0.0)
        cnt += x
    verts = origin + h * acc / np.maximum(cnt, 1)[:, None]
    quads = []
    for axis in range(3):
        o1, o2 = [a for a in range(3) if a != axis]
        sl = [slice(None)] * 3
        sl[axis] = slice(0, -1)
        lo = inside[tuple(sl)]
        sl[axis] = slice(1, None)
        hi = inside[tuple(sl)]
        cross = lo != hi
        for s in (o1, o2):  # the quad needs cells on both sides
            sl2 = [slice(None)] * 3
            sl2[s] = 0
            cross[tuple(sl2)] = False
            sl2[s] = -1
            cross[tuple(sl2)] = False
        e = np.argwhere(cross)
        out_lo = lo[tuple(e.T)]  # inside at the low end → outward normal +axis

        def cell(d1, d2):
            c = e.copy()
            c[:, o1] -= d1
            c[:, o2] -= d2
            return index[tuple(c.T)]
        q = np.stack([cell(1, 1), cell(0, 1), cell(0, 0), cell(1, 0)], axis=1)
        if axis == 1:  # (o1, o2) = (x, z) is clockwise seen from +y
            q = q[:, ::-1]
        q = np.where(out_lo[:, None], q, q[:, ::-1])
        quads.append(q)
    q = np.concatenate(quads)
    d1 = np.linalg.norm(verts[q[:, 0]] - verts[q[:, 2]], axis=1)
    d2 = np.linalg.norm(verts[q[:, 1]] - verts[q[:, 3]], axis=1)
    t1 = np.where((d1 <= d2)[:, None], q[:, [0, 1, 2]], q[:, [0, 1, 3]])
    t2 = np.where((d1 <= d2)[:, None], q[:, [0, 2, 3]], q[:, [1, 2, 3]])
    return verts, np.concatenate([t1, t2]).astype(np.int64)


def mirror_map(V: np.ndarray, tol: float) -> np.ndarray:
    """Each vertex's mirror image across x = 0 (an index); refused when one is farther than ``tol``."""
    d, m = cKDTree(V).query(V * MIRROR_X)
    if d.max() > tol:
        raise KirinError(f"The base mesh is not mirror-symmetric (a vertex is {d.max():.2g} from its mirror image).")
    return m


def symmetrise(V: np.ndarray, mirror: np.ndarray) -> np.ndarray:
    """The mean of the vertices and their mirror images (exactly left/right symmetric)."""
    return 0.5 * (V + V[mirror] * MIRROR_X)


def mirror_faces(V: np.ndarray, F: np.ndarray, mirror: np.ndarray) -> np.ndarray:
    """The same mesh with the triangles wholly on the right replaced by the mirror images of those wholly on the left
    (surface nets splits a quad by its shorter diagonal, and exact ties can split mirrored quads differently)."""
    left, right = (V[F][:, :, 0] > 0).all(1), (V[F][:, :, 0] < 0).all(1)
    G = np.concatenate([F[~right], mirror[F[left]][:, ::-1]])
    if len(G) != len(F):
        raise KirinError("The base mesh's triangles could not be made mirror-symmetric.")
    e = np.sort(np.concatenate([G[:, [0, 1]], G[:, [1, 2]], G[:, [2, 0]]]), axis=1)
    _, cnt = np.unique(e, axis=0, return_counts=True)
    if np.any(cnt != 2):
        raise KirinError("The base mesh's triangles could not be made mirror-symmetric.")
    return G


def refine(V: np.ndarray, F: np.ndarray, label: np.ndarray,
           mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split every edge of the triangles whose three vertices are in ``mask`` (red-green refinement, conforming).

    Triangles with three split edges become four, with one become two, with two become three (the shorter diagonal,
    so mirrored triangles split alike). New vertices are edge midpoints and take their edge's label."""
    tri = mask[F].all(1)
    e = np.sort(np.concatenate([F[tri][:, [0, 1]], F[tri][:, [1, 2]], F[tri][:, [2, 0]]]), axis=1)
    e = np.unique(e, axis=0)
    mid = {(int(a), int(b)): len(V) + k for k, (a, b) in enumerate(e)}
    V = np.concatenate([V, 0.5 * (V[e[:, 0]] + V[e[:, 1]])])
    label = np.concatenate([label, label[e[:, 0]]])

    def m(a, b):
        return mid.get((min(a, b), max(a, b)))
    out = []
    for a, b, c in F.tolist():
        ms = [m(a, b), m(b, c), m(c, a)]
        n = sum(x is not None for x in ms)
        if n == 0:
            out.append((a, b, c))
        elif n == 3:
            x, y, z = ms
            out += [(a, x, z), (x, b, y), (z, y, c), (x, y, z)]
        else:
            k = next(i for i in range(3) if (ms[i] is not None) and (n == 1 or ms[(i + 1) % 3] is not None))
            p, q, r = [(a, b, c)[(k + i) % 3] for i in range(3)]
            if n == 1:
                x = m(p, q)
                out += [(p, x, r), (x, q, r)]
            else:  # p-q and q-r split, r-p not
                x, y = m(p, q), m(q, r)
                if np.linalg.norm(V[p] - V[y]) <= np.linalg.norm(V[r] - V[x]):
                    out += [(x, q, y), (p, x, y), (p, y, r)]
                else:
                    out += [(x, q, y), (p, x, r), (x, y, r)]
    return V, np.asarray(out, np.int64), label
