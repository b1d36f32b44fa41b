"""Torch twins of the numpy rotation, FK and LBS maths, for optimisers (the reconstruction refinement).

The numpy modules (:mod:`.rotations`, :mod:`.kinematics`, :mod:`.skinning`) stay the definition; every function here
computes the same thing differentiably and is tested for equality against them (tests/test_recon_torch_ops.py). torch
is imported only by this module, and only callers that optimise import it — DESIGN.md §1: run time needs no torch).
"""
from __future__ import annotations

from .skeleton import PARENTS

_EPS = 1e-12


def sixd_to_matrix(r) -> torch.Tensor:
    """(..., 6) → (..., 3, 3) by Gram–Schmidt on the two columns (Zhou et al.), as :func:`rotations.sixd_to_matrix`."""
    import torch
    a1, a2 = r[..., :3], r[..., 3:6]
    b1 = a1 / torch.linalg.vector_norm(a1, dim=-1, keepdim=True).clamp_min(_EPS)
    a2 = a2 - (b1 * a2).sum(-1, keepdim=True) * b1
    b2 = a2 / torch.linalg.vector_norm(a2, dim=-1, keepdim=True).clamp_min(_EPS)
    b3 = torch.cross(b1, b2, dim=-1)
    return torch.stack([b1, b2, b3], dim=-1)


def matrix_to_6d(m) -> torch.Tensor:
    """(..., 3, 3) → (..., 6): the first two columns."""
    import torch
    return torch.cat([m[..., :, 0], m[..., :, 1]], dim=-1)


def geodesic_angle(r1: torch.Tensor, r2: torch.Tensor, eps: float = 0.0) -> torch.Tensor:
    """Angle in [0, π] of ``r1ᵀ r2`` (atan2 of sin and cos of the relative rotation, as the numpy version).

    ``eps`` > 0 is added under the square root of sin² so the gradient stays finite at equal rotations (the
    optimiser's smoothness term uses 1e-12: an angle error of 1e-6 rad, its square 1e-12)."""
    import torch
    rel = r1.transpose(-1, -2) @ r2
    cos = 0.5 * (rel.diagonal(dim1=-2, dim2=-1).sum(-1) - 1.0)
    vee = torch.stack([rel[..., 2, 1] - rel[..., 1, 2], rel[..., 0, 2] - rel[..., 2, 0],
                       rel[..., 1, 0] - rel[..., 0, 1]], dim=-1)
    sin = 0.5 * torch.sqrt((vee * vee).sum(-1) + 4.0 * eps)
    return torch.atan2(sin, cos)


def forward_kinematics(rotmats: torch.Tensor, rest_joints: torch.Tensor, root_translation: torch.Tensor | None = None,
                       parents=PARENTS) -> tuple[torch.Tensor, torch.Tensor]:
    """Global rotations (..., J, 3, 3) and positions (..., J, 3), as :func:`kinematics.forward_kinematics`."""
    import torch
    lead = rotmats.shape[:-3]
    rest = rest_joints.expand(lead + rest_joints.shape[-2:])
    eye = torch.eye(3, dtype=rotmats.dtype)
    g_rot: list[torch.Tensor] = []
    g_pos: list[torch.Tensor] = []
    for j in range(rotmats.shape[-3]):
        p = int(parents[j])
        if p < 0:
            g_rot.append(rotmats[..., j, :, :])
            g_pos.append(rest[..., j, :] if root_translation is None else rest[..., j, :] + root_translation)
        else:
            g_rot.append(g_rot[p] @ rotmats[..., j, :, :])
            offset = rest[..., j, :] - rest[..., p, :]
            g_pos.append(rest[..., j, :] + (g_pos[p] - rest[..., p, :])
                         + ((g_rot[p] - eye) @ offset[..., None])[..., 0])
    return torch.stack(g_rot, dim=-3), torch.stack(g_pos, dim=-2)


def skinning_transforms(global_rot: torch.Tensor, global_pos: torch.Tensor, bind_pos: torch.Tensor) -> torch.Tensor:
    """(..., J, 3, 4) ``G_j · B_j⁻¹`` for a rest-pose bind (identity bind rotations), as the numpy version."""
    import torch
    trans = global_pos - (global_rot @ bind_pos[..., None])[..., 0]
    return torch.cat([global_rot, trans[..., None]], dim=-1)


def linear_blend_skinning(vertices: torch.Tensor, weights: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
    """Skin (V, 3) or (..., V, 3) bind vertices with (V, J) weights and (..., J, 3, 4) transforms → (..., V, 3).

    Same difference-from-identity form as :func:`skinning.linear_blend_skinning`."""
    import torch
    delta = transforms - torch.eye(3, 4, dtype=transforms.dtype)
    blended = torch.einsum("vj,...jab->...vab", weights, delta)
    return vertices + (blended[..., :3] @ vertices[..., None])[..., 0] + blended[..., 3]
