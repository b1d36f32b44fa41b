"""Linear blend skinning, vectorised over frames and chunked to bound memory."""
from __future__ import annotations

import numpy as np

# Upper bound on the floats of one blended-matrix chunk (V × frames × 12); about 128 MB of float64.
_CHUNK_FLOATS = 1 << 24


def linear_blend_skinning(vertices: np.ndarray, weights, transforms: np.ndarray) -> np.ndarray:
    """Skin bind-pose ``vertices`` (V, 3) with ``weights`` (V, J; dense or scipy.sparse) and (..., J, 3, 4)
    ``transforms`` (from :func:`kinematics.skinning_transforms`). Returns (..., V, 3).

    The weights blend each transform's *difference from identity*, ``v + Σ w_j ((A_j − [I|0]) ṽ)``: identical in exact
    arithmetic, but identity transforms give back the vertices bit for bit even when a weight row sums to 1 ± ulp."""
    vertices = np.asarray(vertices, dtype=np.float64)
    transforms = np.asarray(transforms, dtype=np.float64)
    lead = transforms.shape[:-3]
    n_joints = transforms.shape[-3]
    flat = (transforms - np.eye(3, 4)).reshape((-1, n_joints, 12))   # A_j − [I|0]
    n_frames, n_verts = flat.shape[0], vertices.shape[0]
    out = np.empty((n_frames, n_verts, 3))
    step = max(1, _CHUNK_FLOATS // max(1, n_verts * 12))
    for s in range(0, n_frames, step):
        chunk = flat[s:s + step]                                   # (c, J, 12)
        a = np.ascontiguousarray(chunk.transpose(1, 0, 2)).reshape(n_joints, -1)
        blended = np.asarray(weights @ a).reshape(n_verts, -1, 3, 4)  # (V, c, 3, 4)
        posed = vertices + np.einsum("vcab,vb->cva", blended[..., :3], vertices) + blended[..., 3].transpose(1, 0, 2)
        out[s:s + step] = posed
    return out.reshape(lead + (n_verts, 3))
