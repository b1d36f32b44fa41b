"""Deformation quality of auto-rigged meshes against the artists' own rigs (issue 3's edge-strain check).

For each shared Quaternius species and clip (Walk, Gallop): the artist rig deforms the mesh with its own skin weights
and the glTF animation (standard glTF skinning, ``Σ_j w_j · W_j(t) · IBM_j``); our rig — fitted from the mesh alone —
deforms it with the same clip retargeted onto the fitted skeleton through the one bone map. Edge strain of an edge at a
frame is ``| ‖e_t‖ / ‖e_rest‖ − 1 |``; the score is its 95th percentile over edges and frames. The check passes when
ours is at most 1.5× the artist rig's.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..body.model import BodyModel
from ..rig.autorig import RigResult, rig_mesh
from ..rig.mesh_io import check_mesh

CLIPS = ("Walk", "Gallop")
RATIO_TARGET = 1.5


@dataclass
class StrainRow:
    species: str
    clip: str
    frames: int
    artist_p95_pct: float
    kirin_p95_pct: float
    ratio: float


def edges_of(faces: np.ndarray) -> np.ndarray:
    """Unique undirected edges (E, 2) of a triangle mesh."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def edge_strain_p95(rest: np.ndarray, posed: np.ndarray, edges: np.ndarray) -> float:
    """95th percentile of |‖e_t‖/‖e_rest‖ − 1| over edges and frames; posed is (T, V, 3)."""
    l0 = np.linalg.norm(rest[edges[:, 0]] - rest[edges[:, 1]], axis=1)
    ok = l0 > 1e-9 * max(float(l0.max()), 1e-12)
    lt = np.linalg.norm(posed[:, edges[:, 0]] - posed[:, edges[:, 1]], axis=2)
    return float(np.percentile(np.abs(lt[:, ok] / l0[ok] - 1.0), 95))


def artist_deformation(source, clip: str, n_frames: int) -> np.ndarray:
    """(T, V, 3) the artist rig's glTF skinning of the welded mesh (Kirin frame, metres) at our clip's frame times."""
    from ..data.quaternius_clips import LOOPED, FPS, world_transforms

    g = source.g
    node = g.skinned_mesh_node()
    skin = g.skins[g.nodes[node].skin]
    ai = source.clip_names.index(clip)
    times = np.arange(n_frames) / FPS
    period = source.period_of(ai)[0] if clip in LOOPED else None
    world = world_transforms(g, ai, times, period=period)[:, skin.joints]          # (T, J, 4, 4) glTF frame
    node_world = g.world_matrices()[node]
    asset = source.asset
    k = np.eye(4)
    k[:3, :3] = asset.scale * _y_up_to_z_up()
    k[:3, 3] = -asset.scale * source.shift
    m = k @ world @ skin.inverse_bind_matrices @ np.linalg.inv(node_world) @ np.linalg.inv(k)
    # Blend the per-joint matrices with the artist weights (V, J) and apply to the rest vertices (Kirin frame).
    n_t, n_j = m.shape[:2]
    blended = (asset.skin_weights @ m[:, :, :3, :].transpose(1, 0, 2, 3).reshape(n_j, -1)).reshape(-1, n_t, 3, 4)
    v = asset.vertices
    return np.einsum("vtab,vb->tva", blended[..., :3], v) + blended[..., 3].transpose(1, 0, 2)


def _y_up_to_z_up() -> np.ndarray:
    from ..gltf import Y_UP_TO_Z_UP
    return Y_UP_TO_Z_UP


def kirin_deformation(rig: RigResult, source, clip: str) -> np.ndarray:
    """(T, V, 3) our rig's deformation of the mesh under the clip, retargeted onto the fitted *bind* skeleton.

    The artist's rest pose is the mesh as given, which our rig binds as ``θ̂_bind``; retargeting onto the bind-pose
    skeleton (in the rig frame) and composing with θ̂_bind (:meth:`RigResult.from_bind_relative`) keeps the artist's
    rest pose at our bind pose exactly, so twist that the shortest-arc bone alignment cannot see is not invented."""
    from ..body.skeleton import NUM_JOINTS
    from ..data.quaternius_clips.retargeting import LEG_CHAINS
    from ..motion.retarget import retarget_global_motion

    src = source.sample(clip, root_motion=False)
    a = rig.placement[:3, :3]
    s = float(np.cbrt(np.linalg.det(a)))
    R = a / s
    t = rig.placement[:3, 3]
    to_rig_rot = lambda m: R.T @ m @ R                                     # noqa: E731
    to_rig_pos = lambda x: ((x - t) @ R) / s                               # noqa: E731
    _, bind_pos = rig.bind_pose()
    local_bind, root_t, _, _ = retarget_global_motion(
        to_rig_rot(src.rotations), to_rig_pos(src.positions), to_rig_rot(src.rest_rotations),
        to_rig_pos(src.rest_positions), np.arange(NUM_JOINTS), bind_pos, scale=1.0,
        where=f"the {src.species} {src.clip} clip", track_positions=LEG_CHAINS)
    return rig.animate(rig.from_bind_relative(local_bind), root_t + rig.bind_translation)   # root_t: from the bind root


def strain_benchmark(model: BodyModel, species: tuple[str, ...] | None = None,
                     clips: tuple[str, ...] = CLIPS, progress=None) -> list[StrainRow]:
    """Edge strain of our auto-rig vs the artist rig on each species' Walk and Gallop."""
    from ..data import quaternius
    from ..data.quaternius_clips.asset_source import _AssetSource

    rows = []
    species = species or quaternius.SPECIES
    for i, sp in enumerate(species):
        source = _AssetSource(sp)
        asset = source.asset
        mesh = check_mesh(asset.vertices, asset.faces, sp)
        rig = rig_mesh(mesh, model)
        edges = edges_of(asset.faces)
        for clip in clips:
            if clip not in source.clip_names:
                continue
            ours = kirin_deformation(rig, source, clip)
            theirs = artist_deformation(source, clip, len(ours))
            a = edge_strain_p95(asset.vertices, theirs, edges)
            b = edge_strain_p95(asset.vertices, ours, edges)
            rows.append(StrainRow(sp, clip, len(ours), 100 * a, 100 * b, b / max(a, 1e-12)))
        if progress:
            progress((i + 1) / len(species), sp)
    return rows
