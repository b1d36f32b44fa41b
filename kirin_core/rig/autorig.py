"""Auto-rigging a mesh (the paper's Sec. 3.3 (i)–(iii)): fit the template, transfer weights, bind transforms, LBS.

The one core implementation that the CLI (`kirin rig`), the Blender operator and the pipeline all call. Frames:

* the *asset frame* is the mesh's own (whatever units and orientation it came in);
* the *rig frame* is the template's: metres of the fitted template, Z up, facing −Y. ``placement = [s·R | t]`` maps
  rig frame → asset frame. Bones, motions and bone frames all live in the rig frame; in Blender the armature object
  carries ``placement`` as its matrix, so the user's mesh is never moved.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..body.kinematics import forward_kinematics, skinning_transforms
from ..body.model import BodyModel, body_length
from ..body.skeleton import JOINT_INDEX
from ..body.skinning import linear_blend_skinning
from .fit import FitConfig, FitResult, fit_template
from .mesh_io import Mesh, sample_surface, vertex_normals
from .skin_transfer import transfer_weights

Progress = Callable[[float, str], None]


@dataclass
class RigResult:
    """Everything needed to deform the asset with a motion and to build the Blender rig."""

    vertices: np.ndarray          # (V, 3) the asset's vertices, asset frame (unchanged)
    faces: np.ndarray             # (F, 3)
    weights: np.ndarray           # (V, 35) float32, rows sum to 1
    rest_joints: np.ndarray       # (35, 3) zero-pose joints of the fitted shape β̂, rig frame
    bind_rotmats: np.ndarray      # (35, 3, 3) θ̂_bind, local rotations of the pose the mesh is in
    placement: np.ndarray         # (4, 4) rig frame → asset frame, [s·R | t]
    beta: np.ndarray              # (S,)
    fit: FitResult
    timings: dict[str, float] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    @property
    def scale(self) -> float:
        return float(np.cbrt(np.linalg.det(self.placement[:3, :3])))

    def bind_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Global bind rotations (35, 3, 3) and bind joint positions (35, 3), rig frame: ``B_j = FK_j(β̂, θ̂_bind)``."""
        return forward_kinematics(self.bind_rotmats, self.rest_joints)

    def to_rig_frame(self, points: np.ndarray) -> np.ndarray:
        """Asset-frame points → rig frame."""
        a = self.placement[:3, :3]
        return (np.asarray(points) - self.placement[:3, 3]) @ np.linalg.inv(a).T

    def to_asset_frame(self, points: np.ndarray) -> np.ndarray:
        """Rig-frame points → asset frame."""
        return np.asarray(points) @ self.placement[:3, :3].T + self.placement[:3, 3]

    def canonical_vertices(self) -> np.ndarray:
        """The mesh normalised: rig frame (Z up, facing −Y, metres of the fitted template), standing on z = 0."""
        v = self.to_rig_frame(self.vertices)
        return v - np.array([0.0, 0.0, v[:, 2].min()])

    def leg_length(self) -> float:
        """Mean hip-to-hind-paw and shoulder-to-front-paw chain length of the fitted skeleton (rig frame)."""
        return leg_length(self.rest_joints)

    def from_bind_relative(self, local_bind: np.ndarray) -> np.ndarray:
        """Local rotations that are relative to the *bind* pose (identity = the mesh as given; e.g. a motion retargeted
        onto the bind-pose skeleton) → the rig's zero-pose parameterisation that :meth:`animate` takes.

        Globals compose as ``G_t = G'_t · G_bind`` (``G'`` from the bind-relative locals), then
        ``θ_j = G_parent(j)ᵀ · G_j``; joint positions are unchanged because the bind skeleton is ``FK(J, θ_bind)``."""
        from ..body.skeleton import PARENTS
        b_rot, _ = self.bind_pose()
        g_rel, _ = forward_kinematics(local_bind, np.zeros_like(self.rest_joints))
        g = g_rel @ b_rot
        parent = np.stack([g[..., p, :, :] if p >= 0 else np.broadcast_to(np.eye(3), g.shape[:-3] + (3, 3))
                           for p in PARENTS], axis=-3)
        return np.swapaxes(parent, -1, -2) @ g

    def animate(self, rotmats: np.ndarray, root_translation: np.ndarray | None = None) -> np.ndarray:
        """Deform the asset: ``ṽ_t = Σ_j w_j(v) · G_{j,t} · B_j⁻¹ · ṽ`` with G from FK(β̂, θ_t). Returns (..., V, 3)
        in the asset frame. ``root_translation`` is in the rig frame (already scaled, see :func:`retarget_scale`)."""
        b_rot, b_pos = self.bind_pose()
        g_rot, g_pos = forward_kinematics(rotmats, self.rest_joints, root_translation)
        tr = skinning_transforms(g_rot, g_pos, b_pos, b_rot)
        posed = linear_blend_skinning(self.to_rig_frame(self.vertices), self.weights, tr)
        return self.to_asset_frame(posed)


def leg_length(joints: np.ndarray) -> float:
    """Mean length of the four leg chains (shoulder/hip to paw) of a (35, 3) skeleton."""
    chains = (("LLeg1", "LLeg2", "LLeg3", "LFoot"), ("RLeg1", "RLeg2", "RLeg3", "RFoot"),
              ("LLegBack1", "LLegBack2", "LLegBack3", "LFootBack"), ("RLegBack1", "RLegBack2", "RLegBack3", "RFootBack"))
    total = 0.0
    for chain in chains:
        idx = [JOINT_INDEX[n] for n in chain]
        total += float(np.linalg.norm(np.diff(joints[idx], axis=0), axis=1).sum())
    return total / len(chains)


def retarget_scale(rig_rest_joints: np.ndarray, motion_rest_joints: np.ndarray) -> float:
    """Factor for a motion's root translation when it drives another skeleton: the ratio of leg lengths."""
    return leg_length(rig_rest_joints) / max(leg_length(motion_rest_joints), 1e-12)


def rig_mesh(mesh: Mesh, model: BodyModel, *, mode: str = "clean", max_influences: int | None = 4,
             fit_config: FitConfig | None = None, progress: Progress | None = None) -> RigResult:
    """Rig ``mesh`` with ``model``: fit (β̂, θ̂_bind, similarity), then transfer skin weights."""
    timings: dict[str, float] = {}
    report = progress or (lambda f, m: None)
    cfg = fit_config or FitConfig()
    t0 = time.perf_counter()
    report(0.0, "sampling the surface")
    pts = sample_surface(mesh.vertices, mesh.faces, cfg.n_samples, seed=cfg.seed)
    # Include vertices too (thin parts such as ears and tails are under-sampled by area).
    rng = np.random.default_rng(cfg.seed)
    vsel = mesh.vertices[rng.choice(len(mesh.vertices), min(len(mesh.vertices), cfg.n_samples // 3), replace=False)]
    pts = np.concatenate([pts, vsel])
    timings["sample"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    fit = fit_template(model, pts, cfg, progress=lambda f, m: report(0.05 + 0.8 * f, m))
    timings["fit"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    report(0.85, "transferring skin weights")
    s, R, t = fit.scale, fit.rotation, fit.translation
    placement = np.eye(4)
    placement[:3, :3] = s * R
    placement[:3, 3] = t
    need_normals = mode == "clean"
    weights = transfer_weights(
        mesh.vertices, fit.vertices, model.weights, faces=mesh.faces,
        normals=vertex_normals(mesh.vertices, mesh.faces) if need_normals else None,
        template_normals=vertex_normals(fit.vertices, model.faces) if need_normals else None,
        mode=mode, max_influences=max_influences)
    timings["weights"] = time.perf_counter() - t0
    rest = model.rest_joints(fit.beta)
    report(1.0, "rigged")
    return RigResult(vertices=mesh.vertices, faces=mesh.faces, weights=weights, rest_joints=rest,
                     bind_rotmats=fit.bind_rotmats, placement=placement, beta=fit.beta, fit=fit, timings=timings,
                     warnings=list(fit.warnings))


def rig_body_length(rig: RigResult) -> float:
    """Body length of the rigged asset in asset units."""
    return float(body_length(rig.fit.joints))
