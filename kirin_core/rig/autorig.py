"""Auto-rigging a mesh (the paper's Sec. 3.3 (i)–(iii)): fit the template, transfer weights, bind transforms, LBS.

The one core implementation that the CLI (`kirin rig`), the Blender operator and the pipeline all call. Frames:

* the *asset frame* is the mesh's own (whatever units and orientation it came in);
* the *rig frame* is the template's: metres of the fitted template, Z up, facing −Y. ``placement = [s·R | t]`` maps
  rig frame → asset frame. Bones, motions and bone frames all live in the rig frame; the user's mesh is never moved.

The floor stays the floor (:func:`level_placement`): ``R`` is *level* — the rig frame's up is the asset's up axis
(the nearest of ±X, ±Y, ±Z to the fitted up when within :data:`SNAP_UP_DEGREES`, else the fitted up) — and the
rig frame's z = 0 plane is the floor the fitted animal stands on. The fit's residual tilt goes into the root's bind
rotation and the bind pose's root offset (``bind_translation``), never into the placement: a motion's root travel in
the rig frame's ground plane then stays on the asset's floor. (With the fit's 1–6° tilt carried by the placement, a
donkey's hooves sank 12 % of its height under the floor within 3 s of a walk.)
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
from .fit import FitConfig, FitResult, fit_template, refit_by_parts, support_points
from .mesh_io import Mesh, face_normals, sample_surface_faces, vertex_normals
from .skin_transfer import legs_swapped, transfer_weights, vertex_regions

Progress = Callable[[float, str], None]


@dataclass
class RigResult:
    """Everything needed to deform the asset with a motion and to build the Blender rig."""

    vertices: np.ndarray          # (V, 3) the asset's vertices, asset frame (unchanged)
    faces: np.ndarray             # (F, 3)
    weights: np.ndarray           # (V, 35) float32, rows sum to 1
    rest_joints: np.ndarray       # (35, 3) zero-pose joints of the fitted shape β̂, rig frame
    bind_rotmats: np.ndarray      # (35, 3, 3) θ̂_bind, local rotations of the pose the mesh is in
    placement: np.ndarray         # (4, 4) rig frame → asset frame, [s·R | t], R level (see the module docstring)
    beta: np.ndarray              # (S,)
    fit: FitResult
    timings: dict[str, float] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    bind_translation: np.ndarray = field(default_factory=lambda: np.zeros(3))   # (3,) rig frame: the bind pose's
    # root offset from the standing rest root (the mesh's root is where the fit put it; a motion's root is relative
    # to the rest root, so that the zero pose stands on the rig frame's floor)

    @property
    def scale(self) -> float:
        return float(np.cbrt(np.linalg.det(self.placement[:3, :3])))

    def bind_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Global bind rotations (35, 3, 3) and bind joint positions (35, 3), rig frame:
        ``B_j = FK_j(β̂, θ̂_bind) + bind_translation``."""
        return forward_kinematics(self.bind_rotmats, self.rest_joints, self.bind_translation)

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

    def from_bind_relative(self, local_bind: np.ndarray) -> np.ndarray:
        """Local rotations that are relative to the *bind* pose (identity = the mesh as given; e.g. a motion retargeted
        onto the bind-pose skeleton) → the rig's zero-pose parameterisation that :meth:`animate` takes.

        Globals compose as ``G_t = G'_t · G_bind`` (``G'`` from the bind-relative locals), then
        ``θ_j = G_parent(j)ᵀ · G_j``; joint positions are unchanged because the bind skeleton is ``FK(J, θ_bind)``
        (a root translation measured from the bind root adds :attr:`bind_translation`)."""
        from ..body.skeleton import PARENTS
        b_rot, _ = self.bind_pose()
        g_rel, _ = forward_kinematics(local_bind, np.zeros_like(self.rest_joints))
        g = g_rel @ b_rot
        parent = np.stack([g[..., p, :, :] if p >= 0 else np.broadcast_to(np.eye(3), g.shape[:-3] + (3, 3))
                           for p in PARENTS], axis=-3)
        return np.swapaxes(parent, -1, -2) @ g

    def animate(self, rotmats: np.ndarray, root_translation: np.ndarray | None = None) -> np.ndarray:
        """Deform the asset: ``ṽ_t = Σ_j w_j(v) · G_{j,t} · B_j⁻¹ · ṽ`` with G from FK(β̂, θ_t). Returns (..., V, 3)
        in the asset frame. ``root_translation`` is in the rig frame (already scaled, see :func:`retarget_scale`),
        from the standing rest root: zero puts the zero pose on the floor; ``bind_translation`` puts the root where the
        mesh's is (``animate(bind_rotmats, bind_translation)`` is the mesh as given)."""
        b_rot, b_pos = self.bind_pose()
        g_rot, g_pos = forward_kinematics(rotmats, self.rest_joints, root_translation)
        tr = skinning_transforms(g_rot, g_pos, b_pos, b_rot)
        posed = linear_blend_skinning(self.to_rig_frame(self.vertices), self.weights, tr)
        return self.to_asset_frame(posed)


def retarget_scale(rig_rest_joints: np.ndarray, motion_rest_joints: np.ndarray) -> float:
    """Factor for a motion's root translation when it drives another skeleton: the one leg-length rule of
    :func:`kirin_core.motion.retarget.leg_length_ratio` (hip-to-paw distances), which every retarget uses."""
    from ..body.skeleton import NUM_JOINTS
    from ..motion.retarget import leg_length_ratio
    return leg_length_ratio(np.asarray(rig_rest_joints, np.float64), np.asarray(motion_rest_joints, np.float64),
                            np.arange(NUM_JOINTS))


SNAP_UP_DEGREES = 20.0      # a fitted up within this of an asset axis is taken to be that axis (the asset's floor)


@dataclass
class LevelPlacement:
    """A fit re-expressed with a level placement (see :func:`level_placement`)."""

    placement: np.ndarray         # (4, 4) [s·R_level | t]
    bind_rotmats: np.ndarray      # (35, 3, 3) θ_bind with the tilt in the root's rotation
    up: np.ndarray                # (3,) the asset's up axis the rig stands on
    tilt_degrees: float           # the tilt moved out of the placement


def asset_up(fitted_up: np.ndarray, snap_degrees: float = SNAP_UP_DEGREES) -> np.ndarray:
    """The asset's up axis: the nearest of ±X, ±Y, ±Z to the fitted up when within ``snap_degrees`` (meshes come
    Z-up or Y-up; a fit 1–6° off is the fit's error, not the asset's floor), else the fitted up itself."""
    u = np.asarray(fitted_up, np.float64) / np.linalg.norm(fitted_up)
    k = int(np.argmax(np.abs(u)))
    axis = np.zeros(3)
    axis[k] = np.sign(u[k])
    return axis if float(u @ axis) >= np.cos(np.radians(snap_degrees)) else u


def level_placement(fit: FitResult, model: BodyModel, snap_degrees: float = SNAP_UP_DEGREES) -> LevelPlacement:
    """Move the fit's tilt out of the placement.

    With ``R = R_level · Q`` (``R_level`` maps rig Z onto :func:`asset_up` with the fitted heading; ``Q`` the residual
    tilt, in the rig frame), the root's bind rotation becomes ``Q · θ_root`` (FK turns it about the root joint ``J₀``)
    and the translation takes ``s · R_level · (Q·J₀ − J₀)``: the fitted template lands on exactly the same asset
    points."""
    s, R, t = float(fit.scale), np.asarray(fit.rotation, np.float64), np.asarray(fit.translation, np.float64)
    up = asset_up(R[:, 2], snap_degrees)
    fwd = -R[:, 1] - (-R[:, 1] @ up) * up
    if np.linalg.norm(fwd) < 1e-6:                   # facing straight up or down: keep the fitted left axis
        fwd = np.cross(up, R[:, 0])
    fwd /= np.linalg.norm(fwd)
    r_level = np.stack([np.cross(-fwd, up), -fwd, up], axis=1)
    q = r_level.T @ R
    rest = model.rest_joints(fit.beta)
    bind = np.array(fit.bind_rotmats, np.float64, copy=True)
    bind[0] = q @ bind[0]
    placement = np.eye(4)
    placement[:3, :3] = s * r_level
    placement[:3, 3] = t + s * r_level @ (q @ rest[0] - rest[0])
    tilt = float(np.degrees(np.arccos(np.clip((np.trace(q) - 1) / 2, -1.0, 1.0))))
    return LevelPlacement(placement, bind, up, tilt)


def floor_offset(rig_vertices: np.ndarray, weights: np.ndarray, bind_rotmats: np.ndarray,
                 rest_joints: np.ndarray) -> float:
    """Rig-frame height of the floor the mesh stands on above the floor its standing rest pose stands on.

    Both floors are the lowest of the mesh's own paw vertices (dominant joint a foot; all vertices if there are
    none): in the bind pose as given, and unposed to the zero pose by the rig's own skin
    (``Σ w_j (B_jᵀ (v − b_j) + J_j)``). A motion drives the zero-pose skeleton, so this is how far its paws must be
    raised to meet the asset's floor. (The fitted template's lowest point is no stand-in: the template's soles sat
    0.8 % of the height above the dog preset's own, and every animated frame stood that far in the floor.)"""
    from ..body.skeleton import FOOT_JOINTS
    feet = np.isin(np.argmax(weights, axis=1), [JOINT_INDEX[n] for n in FOOT_JOINTS])
    if feet.sum() < 4:
        feet = np.ones(len(rig_vertices), bool)
    v = np.asarray(rig_vertices, np.float64)[feet]
    w = np.asarray(weights, np.float64)[feet]
    b_rot, b_pos = forward_kinematics(bind_rotmats, rest_joints)
    used = np.flatnonzero(w.max(axis=0) > 0)
    local = np.einsum("jba,vjb->vja", b_rot[used], v[:, None, :] - b_pos[used][None])   # B_jᵀ (v − b_j)
    zero = np.einsum("vj,vja->va", w[:, used], local + rest_joints[used][None])
    return float(v[:, 2].min() - zero[:, 2].min())


def _off_support(animal: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``animal`` (the vertices above a found base's cut) without the pieces of the mesh that lie mostly below it:
    a ground patch or a plate that is its own piece is left out whole, not only up to the cut. A ground patch is
    uneven, and one of its vertices poking above the cut took a foot's weight; unposed by that foot's skin from a body
    length away it dropped the standing pose's floor, and the suite's husky on a ground patch floated 37 % of its
    height above its floor (one stray vertex of 961). A base fused with the animal into one piece keeps the cut."""
    from .mesh_io import component_labels
    labels = component_labels(len(animal), np.asarray(faces, np.int64))
    above = np.bincount(labels, weights=animal.astype(np.float64))
    support = above / np.maximum(np.bincount(labels), 1) < 0.5       # pieces mostly below the cut ...
    support[np.argmax(above)] = False                                 # ... but never the animal's own piece
    return animal & ~support[labels]


def rig_mesh(mesh: Mesh, model: BodyModel, *, mode: str = "clean", max_influences: int | None = 4,
             fit_config: FitConfig | None = None, progress: Progress | None = None) -> RigResult:
    """Rig ``mesh`` with ``model``: fit (β̂, θ̂_bind, similarity), then transfer skin weights; where the fitted legs
    cross the mesh's (the skin's limb pieces moved from one leg to another), the fit is polished part by part on
    those labels (:func:`kirin_core.rig.fit.refit_by_parts`) and the weights transferred again."""
    timings: dict[str, float] = {}
    report = progress or (lambda f, m: None)
    cfg = fit_config or FitConfig()
    t0 = time.perf_counter()
    report(0.0, "sampling the surface")
    pts, on_face = sample_surface_faces(mesh.vertices, mesh.faces, cfg.n_samples, seed=cfg.seed)
    report(0.01, "looking for a base under the animal")
    # A base plate or ground patch is left out of the fit (the template has nothing to match it; a plate 1.3× the
    # footprint turned every orientation hypothesis), and the animal itself resampled as densely as without it.
    support, up_hint, top = support_points(pts)
    notes = []
    animal = np.ones(len(mesh.vertices), bool)              # the mesh's vertices that are not the support
    if up_hint is not None:
        share = float(support.mean())
        dense, dense_face = sample_surface_faces(mesh.vertices, mesh.faces,
                                                 int(cfg.n_samples / max(1.0 - share, 0.05)) + 1, seed=cfg.seed + 1)
        pts, on_face, animal = dense[dense @ up_hint > top], dense_face[dense @ up_hint > top], \
            mesh.vertices @ up_hint > top
        notes.append(f"A flat base or ground under the animal ({100 * share:.0f} % of the surface) was left out of "
                     f"the fit.")
    # Include vertices too (thin parts such as ears and tails are under-sampled by area).
    rng = np.random.default_rng(cfg.seed)
    verts = mesh.vertices[animal]
    vpick = rng.choice(len(verts), min(len(verts), cfg.n_samples // 3), replace=False)
    vsel = verts[vpick]
    pts = np.concatenate([pts, vsel])
    normals = vertex_normals(mesh.vertices, mesh.faces)
    pts_normals = np.concatenate([face_normals(mesh.vertices, mesh.faces)[on_face], normals[animal][vpick]])
    timings["sample"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    report(0.03, "preparing the fit")
    fit = fit_template(model, pts, cfg, progress=lambda f, m: report(0.05 + 0.8 * f, m), up_hint=up_hint,
                       normals=pts_normals)
    fit.warnings[:0] = notes
    timings["fit"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    report(0.85, "transferring skin weights")
    level = level_placement(fit, model)
    need_normals = mode == "clean"
    paws = animal if up_hint is None else _off_support(animal, mesh.faces)      # the animal, without its base
    normals = normals if need_normals else None

    def transfer(f: FitResult, labels: dict | None = None) -> np.ndarray:
        return transfer_weights(mesh.vertices, f.vertices, model.weights, faces=mesh.faces, normals=normals,
                                template_normals=vertex_normals(f.vertices, model.faces) if need_normals else None,
                                mode=mode, max_influences=max_influences, body=None if up_hint is None else paws,
                                labels_out=labels)
    labels: dict = {}
    weights = transfer(fit, labels)
    if labels and legs_swapped(labels["voted"], labels["labels"]):
        # the fitted legs cross the mesh's (a lying animal's stacked legs): each part refitted to its own part of
        # the mesh, as the skin labels found it, then the weights transferred again
        report(0.9, "refitting crossed legs")
        t1 = time.perf_counter()
        fit = refit_by_parts(model, fit, mesh.vertices[paws], labels["labels"][paws], vertex_regions(model.weights),
                             pts, cfg)
        timings["refit"] = time.perf_counter() - t1
        level = level_placement(fit, model)
        weights = transfer(fit)
    timings["weights"] = time.perf_counter() - t0 - timings.get("refit", 0.0)
    rest = model.rest_joints(fit.beta)
    # the floor stays the floor: the rig frame shifted along up so that the zero pose's paws meet the mesh's floor,
    # the bind pose by the opposite amount (the mesh stays where it is)
    placement = level.placement.copy()
    rig_vertices = (mesh.vertices - placement[:3, 3]) @ placement[:3, :3] / fit.scale ** 2
    offset = floor_offset(rig_vertices[paws], weights[paws], level.bind_rotmats, rest)   # (its base is no paw)
    placement[:3, 3] += fit.scale * offset * level.up
    report(1.0, "rigged")
    return RigResult(vertices=mesh.vertices, faces=mesh.faces, weights=weights, rest_joints=rest,
                     bind_rotmats=level.bind_rotmats, placement=placement, beta=fit.beta, fit=fit,
                     timings=timings, warnings=list(fit.warnings), bind_translation=np.array([0.0, 0.0, -offset]))


def rig_body_length(rig: RigResult) -> float:
    """Body length of the rigged asset in asset units."""
    return float(body_length(rig.fit.joints))
