"""The network's per-frame motion features: HumanML3D-style and redundant (DESIGN.md §4), with dataset statistics.

Heading. The root's forward axis is −Y at rest; the heading yaw ψ_t is the angle about +Z of that axis rotated by the
root's rotation and projected on the ground plane (ψ = 0: facing −Y; ψ > 0: turned to the animal's left, i.e.
counterclockwise seen from above). ``H_t = Rz(−ψ_t)`` maps world vectors into the *heading frame* of frame t (the
animal faces −Y there, its left is +X, Z is up).

Layout of one frame (``D = 425`` for the 35-joint skeleton; :data:`SLICES` names each block):

=====================  =======  ==========================================================================
block                  dims     meaning
=====================  =======  ==========================================================================
root_yaw_velocity      1        wrap(ψ_{t+1} − ψ_t) · fps, rad/s (+ = turning left)
root_velocity          2        H_t · (r_{t+1} − r_t) · fps, x and y only, m/s (r = root joint position;
                                forward speed is −y)
root_height            1        z of the root joint, m (ground is z = 0)
joint_positions        34 × 3   H_t · (p_j − r) for joints 1…34, m (root-relative, heading frame)
rotations_6d           35 × 6   local rotations as 6D (first two matrix columns); the root's rotation is
                                H_t · R_root (relative to the heading)
joint_velocities       35 × 3   H_t · (p_{j,t+1} − p_{j,t}) · fps, m/s (world velocity in the heading frame)
foot_contacts          4        1 where the foot (LFoot, RFoot, LFootBack, RFootBack) is on the ground: speed
                                below ``contact_velocity`` body lengths/s and height below its rest height
                                plus ``contact_height`` body lengths; else 0
=====================  =======  ==========================================================================

Velocities are forward differences; the last frame repeats the previous frame's velocities (a one-frame clip has
zero velocities). :func:`decode` uses only the rotations, the root height and the integrated root yaw and planar
velocity (frames 0…T−2), so positions come from FK as everywhere in Kirin; the position, velocity and contact blocks
are redundant and serve losses and IK. The first frame's root xy and heading are not in the features: decoding
starts at ``start = (x, y, ψ)`` (default the origin, facing −Y; :func:`initial_state` gives a clip's own).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numpy as np

from ..body.kinematics import forward_kinematics
from ..body.model import body_length
from ..body.rotations import matrix_to_6d, sixd_to_matrix
from ..body.skeleton import FOOT_JOINTS, JOINT_INDEX, NUM_JOINTS
from ..errors import KirinError
from ..fileio import load_npz, save_npz
from .clip import MotionClip

LAYOUT: tuple[tuple[str, int], ...] = (
    ("root_yaw_velocity", 1),
    ("root_velocity", 2),
    ("root_height", 1),
    ("joint_positions", (NUM_JOINTS - 1) * 3),
    ("rotations_6d", NUM_JOINTS * 6),
    ("joint_velocities", NUM_JOINTS * 3),
    ("foot_contacts", len(FOOT_JOINTS)),
)


def _slices() -> dict[str, slice]:
    out, start = {}, 0
    for name, size in LAYOUT:
        out[name] = slice(start, start + size)
        start += size
    return out


SLICES: dict[str, slice] = _slices()
FEATURE_DIM: int = sum(size for _, size in LAYOUT)   # 425
FOOT_INDICES = np.array([JOINT_INDEX[n] for n in FOOT_JOINTS])

DEFAULT_CONTACT_VELOCITY = 0.15   # body lengths per second
DEFAULT_CONTACT_HEIGHT = 0.05     # body lengths above the foot's rest height


# ---- heading ------------------------------------------------------------------------------------------------
def heading_yaw(root_rotmats: np.ndarray) -> np.ndarray:
    """(..., 3, 3) root rotations → (...,) heading yaw ψ in (−π, π] (see the module docstring).

    Where the forward axis is (nearly) vertical the heading is taken from the root's up axis instead (a rearing
    animal's back faces backwards, a diving one's forwards)."""
    r = np.asarray(root_rotmats, dtype=np.float64)
    fwd = -r[..., :, 1]
    up = r[..., :, 2]
    flat = np.hypot(fwd[..., 0], fwd[..., 1]) < 1e-6
    back = np.where(fwd[..., 2] >= 0, -1.0, 1.0)        # nose up: the back faces backwards; nose down: forwards
    dx = np.where(flat, back * up[..., 0], fwd[..., 0])
    dy = np.where(flat, back * up[..., 1], fwd[..., 1])
    return np.arctan2(dx, -dy)


def rot_z(angle: np.ndarray) -> np.ndarray:
    """(...,) angles → (..., 3, 3) rotations about +Z."""
    angle = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(angle), np.sin(angle)
    m = np.zeros(angle.shape + (3, 3))
    m[..., 0, 0], m[..., 0, 1], m[..., 1, 0], m[..., 1, 1], m[..., 2, 2] = c, -s, s, c, 1.0
    return m


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to (−π, π]."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=np.float64), 2.0 * np.pi)


def initial_state(clip: MotionClip) -> tuple[float, float, float]:
    """The first frame's root (x, y) and heading yaw ψ: what :func:`decode` needs to put a clip back in place."""
    root = clip.root_positions()[0]
    yaw = heading_yaw(clip.rotation_matrices()[0, 0])
    return float(root[0]), float(root[1]), float(yaw)


def canonicalize(clip: MotionClip) -> MotionClip:
    """The clip moved on the ground so its first frame's root is above the origin, facing −Y (what decoding with the
    default start gives back)."""
    x0, y0, yaw0 = initial_state(clip)
    turn = rot_z(-yaw0)
    rot = clip.rotation_matrices()
    rot[:, 0] = turn @ rot[:, 0]
    root = (clip.root_positions() - np.array([x0, y0, 0.0])) @ turn.T
    return MotionClip.from_matrices(clip.fps, rot, root - clip.rest_joints[0], clip.rest_joints,
                                    beta=clip.beta, captions=clip.captions, category=clip.category,
                                    source=clip.source, licence=clip.licence, name=clip.name)


# ---- encode / decode ----------------------------------------------------------------------------------------
def _forward_diff(x: np.ndarray, fps: float) -> np.ndarray:
    """Forward differences × fps along axis 0: (T-1, ...)."""
    return (x[1:] - x[:-1]) * fps


def _repeat_last(x: np.ndarray, t_len: int) -> np.ndarray:
    """(T-1, ...) per-frame velocities → (T, ...): the last frame repeats the previous one (zeros for one frame)."""
    if t_len < 2:
        return np.zeros((1,) + x.shape[1:])
    return np.concatenate([x, x[-1:]], axis=0)


def foot_contacts(positions: np.ndarray, rest_joints: np.ndarray, fps: float,
                  contact_velocity: float = DEFAULT_CONTACT_VELOCITY,
                  contact_height: float = DEFAULT_CONTACT_HEIGHT) -> np.ndarray:
    """(T, 4) contacts (1.0/0.0) of the four feet from world joint positions (T, 35, 3)."""
    scale = float(body_length(rest_joints))
    feet = positions[:, FOOT_INDICES]
    speed = np.linalg.norm(_repeat_last(_forward_diff(feet, fps), feet.shape[0]), axis=-1)
    rest_h = np.maximum(np.asarray(rest_joints)[FOOT_INDICES, 2], 0.0)
    return ((speed < contact_velocity * scale) & (feet[..., 2] < rest_h + contact_height * scale)).astype(np.float64)


def contact_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """The runs of True in a (T,) mask as half-open frame ranges [start, end)."""
    d = np.diff(np.concatenate([[0], np.asarray(mask).astype(np.int8), [0]]))
    return list(zip(np.nonzero(d == 1)[0].tolist(), np.nonzero(d == -1)[0].tolist()))


def encode(clip: MotionClip, contact_velocity: float = DEFAULT_CONTACT_VELOCITY,
           contact_height: float = DEFAULT_CONTACT_HEIGHT) -> np.ndarray:
    """(T, D) float64 features of a clip (layout in the module docstring)."""
    t_len, fps = clip.num_frames, clip.fps
    rot = clip.rotation_matrices()
    _, pos = forward_kinematics(rot, clip.rest_joints, clip.root_translation)
    yaw = heading_yaw(rot[:, 0])
    to_heading = rot_z(-yaw)                                             # (T, 3, 3)
    root = pos[:, 0]

    dyaw = _repeat_last(wrap_angle(yaw[1:] - yaw[:-1]) * fps, t_len)
    root_vel = _repeat_last(np.einsum("tab,tb->ta", to_heading[:-1], _forward_diff(root, fps))[:, :2], t_len)
    rel = np.einsum("tab,tjb->tja", to_heading, pos[:, 1:] - root[:, None])
    local = rot.copy()
    local[:, 0] = to_heading @ rot[:, 0]
    joint_vel = _repeat_last(np.einsum("tab,tjb->tja", to_heading[:-1], _forward_diff(pos, fps)), t_len)
    contacts = foot_contacts(pos, clip.rest_joints, fps, contact_velocity, contact_height)

    out = np.empty((t_len, FEATURE_DIM))
    out[:, SLICES["root_yaw_velocity"]] = dyaw[:, None]
    out[:, SLICES["root_velocity"]] = root_vel
    out[:, SLICES["root_height"]] = root[:, 2:3]
    out[:, SLICES["joint_positions"]] = rel.reshape(t_len, -1)
    out[:, SLICES["rotations_6d"]] = matrix_to_6d(local).reshape(t_len, -1)
    out[:, SLICES["joint_velocities"]] = joint_vel.reshape(t_len, -1)
    out[:, SLICES["foot_contacts"]] = contacts
    return out


def _check_features(features: np.ndarray) -> np.ndarray:
    f = np.asarray(features, dtype=np.float64)
    if f.ndim != 2 or f.shape[1] != FEATURE_DIM or f.shape[0] < 1:
        raise KirinError(f"Motion features must have shape (frames, {FEATURE_DIM}); got {tuple(f.shape)}.")
    if not np.all(np.isfinite(f)):
        raise KirinError("The motion features contain NaN or infinite values.")
    return f


def decode(features: np.ndarray, rest_joints: np.ndarray, fps: float,
           start: tuple[float, float, float] = (0.0, 0.0, 0.0), **meta) -> MotionClip:
    """A clip from (T, D) features: local rotations from the 6D block, the root's heading and ground position by
    integrating its yaw and planar velocities from ``start = (x, y, ψ)``, its height from the height block."""
    f = _check_features(features)
    rest = np.asarray(rest_joints, dtype=np.float64)
    t_len = f.shape[0]
    x0, y0, yaw0 = (float(v) for v in start)
    dt = 1.0 / float(fps)

    yaw = yaw0 + np.concatenate([[0.0], np.cumsum(f[:-1, SLICES["root_yaw_velocity"]][:, 0]) * dt])
    from_heading = rot_z(yaw)
    v_world = np.einsum("tab,tb->ta", from_heading[:, :2, :2], f[:, SLICES["root_velocity"]])
    xy = np.array([x0, y0]) + np.concatenate([np.zeros((1, 2)), np.cumsum(v_world[:-1], axis=0) * dt])
    root = np.concatenate([xy, f[:, SLICES["root_height"]]], axis=1)

    rot = sixd_to_matrix(f[:, SLICES["rotations_6d"]].reshape(t_len, NUM_JOINTS, 6))
    rot[:, 0] = from_heading @ rot[:, 0]
    return MotionClip.from_matrices(fps, rot, root - rest[0], rest, **meta)


def feature_block(features: np.ndarray, name: str) -> np.ndarray:
    """One named block of (..., D) features, reshaped to (..., n, 3) / (..., 35, 6) where it is per joint."""
    f = np.asarray(features)[..., SLICES[name]]
    if name in ("joint_positions", "joint_velocities"):
        return f.reshape(f.shape[:-1] + (-1, 3))
    if name == "rotations_6d":
        return f.reshape(f.shape[:-1] + (NUM_JOINTS, 6))
    return f


# ---- dataset statistics -------------------------------------------------------------------------------------
PER_JOINT_BLOCKS = {"joint_positions": (3, 1), "rotations_6d": (6, 0), "joint_velocities": (3, 0)}  # (size, skip)


def block_weights(weights: dict[str, float] | None) -> np.ndarray:
    """(D,) per-dimension weights from {block name: weight} (blocks not named weigh 1). A key ``"block:Joint"``
    (``rotations_6d:spine1``, ``joint_velocities:Head``; the per-joint blocks of :data:`PER_JOINT_BLOCKS`) weighs
    that joint's part of the block alone, and wins over its block's weight whatever the order."""
    w = np.ones(FEATURE_DIM)
    joint_keys = []
    for name, value in (weights or {}).items():
        block, _, joint = str(name).partition(":")
        if block not in SLICES or (joint and (block not in PER_JOINT_BLOCKS or joint not in JOINT_INDEX)) or \
                (joint and block == "joint_positions" and JOINT_INDEX[joint] == 0):
            raise KirinError(f"Unknown feature block {name!r} in the feature weights; the blocks are "
                             f"{', '.join(SLICES)}, and BLOCK:JOINT for {', '.join(PER_JOINT_BLOCKS)} (joints other "
                             "than the root for joint_positions).")
        if not (isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value) and value > 0):
            raise KirinError(f"The feature weight of {name!r} must be a positive number; got {value!r}.")
        if joint:
            joint_keys.append((block, joint, float(value)))
        else:
            w[SLICES[block]] = float(value)
    for block, joint, value in joint_keys:
        size, skip = PER_JOINT_BLOCKS[block]
        start = SLICES[block].start + (JOINT_INDEX[joint] - skip) * size
        w[start:start + size] = value
    return w


STATS_FORMAT_NAME = "kirin-feature-stats"
STATS_FORMAT_VERSION = 1
DEFAULT_MIN_STD = 1e-2


@dataclass
class FeatureStats:
    """Per-dimension mean and standard deviation of the features over a dataset (std floored at ``min_std`` so that
    dimensions that never vary — a joint that never moves, a foot always on the ground — do not blow up)."""

    mean: np.ndarray      # (D,)
    std: np.ndarray       # (D,), ≥ min_std
    count: int = 0        # frames the statistics were computed from
    min_std: float = DEFAULT_MIN_STD

    def __post_init__(self) -> None:
        self.mean = np.asarray(self.mean, dtype=np.float64).reshape(-1)
        self.std = np.asarray(self.std, dtype=np.float64).reshape(-1)
        if self.mean.shape != (FEATURE_DIM,) or self.std.shape != (FEATURE_DIM,):
            raise KirinError(f"Feature statistics need {FEATURE_DIM} means and stds; got {self.mean.shape[0]} and "
                             f"{self.std.shape[0]}.")
        if not (np.all(np.isfinite(self.mean)) and np.all(np.isfinite(self.std)) and np.all(self.std > 0)):
            raise KirinError("Feature statistics contain NaN, infinite or non-positive standard deviations.")

    @classmethod
    def from_features(cls, arrays: Iterable[np.ndarray], min_std: float = DEFAULT_MIN_STD) -> "FeatureStats":
        """Statistics over every frame of every (T, D) array (streamed: one clip in memory at a time)."""
        n, s, ss = 0, np.zeros(FEATURE_DIM), np.zeros(FEATURE_DIM)
        shift = None
        for a in arrays:
            a = _check_features(a)
            if shift is None:
                shift = a[0].copy()            # shifted sums keep the variance accurate
            d = a - shift
            n += a.shape[0]
            s += d.sum(0)
            ss += (d * d).sum(0)
        if n == 0:
            raise KirinError("Cannot compute feature statistics from an empty dataset.")
        mean_d = s / n
        var = np.maximum(ss / n - mean_d ** 2, 0.0)
        return cls(mean=shift + mean_d, std=np.maximum(np.sqrt(var), min_std), count=n, min_std=min_std)

    @classmethod
    def from_clips(cls, clips: Iterable[MotionClip], min_std: float = DEFAULT_MIN_STD) -> "FeatureStats":
        return cls.from_features((encode(c) for c in clips), min_std)

    def reweighted(self, weights: dict[str, float] | None) -> "FeatureStats":
        """Statistics whose std is divided by a per-block weight (HumanML3D's ``feat_bias``): a block weighted w has
        w times its usual spread in normalised units, so its signal stands w² times higher above the diffusion noise
        and the model's loss counts it w² times more. Unknown block names or non-positive weights are one KirinError."""
        return FeatureStats(mean=self.mean, std=self.std / block_weights(weights), count=self.count,
                            min_std=self.min_std)

    def normalise(self, features: np.ndarray) -> np.ndarray:
        return (np.asarray(features) - self.mean) / self.std

    def denormalise(self, features: np.ndarray) -> np.ndarray:
        return np.asarray(features) * self.std + self.mean

    def save(self, path: str | os.PathLike, overwrite: bool = False) -> Path:
        """Write ``stats.npz`` atomically (format name, version and the feature layout it belongs to)."""
        return save_npz(path, {
            "format": np.array(STATS_FORMAT_NAME), "version": np.array(STATS_FORMAT_VERSION),
            "layout": np.array([f"{n}:{k}" for n, k in LAYOUT]), "mean": self.mean, "std": self.std,
            "count": np.array(self.count), "min_std": np.array(self.min_std)}, overwrite=overwrite)


def load_stats(path: str | os.PathLike) -> FeatureStats:
    """Read a ``stats.npz``; a wrong format, version or feature layout is one KirinError sentence."""
    import zlib
    path = Path(path)
    try:
        d = load_npz(path, "feature-statistics")
    except zlib.error as exc:
        raise KirinError(f"{path} is not a readable feature-statistics file (it is truncated or corrupt: {exc}).") \
            from None
    fmt = str(d["format"]) if "format" in d else ""
    if fmt != STATS_FORMAT_NAME:
        raise KirinError(f"{path} is not a Kirin feature-statistics file (its 'format' field is missing or different).")
    version = int(d["version"]) if "version" in d else -1
    if version != STATS_FORMAT_VERSION:
        raise KirinError(f"{path} is feature-statistics version {version}; this Kirin reads version "
                         f"{STATS_FORMAT_VERSION}.")
    if "layout" not in d or [str(x) for x in d["layout"]] != [f"{n}:{k}" for n, k in LAYOUT]:
        raise KirinError(f"{path} holds statistics of another feature layout than this Kirin's {FEATURE_DIM} "
                         f"dimensions.")
    if "mean" not in d or "std" not in d:
        raise KirinError(f"{path} lacks the mean or std of a feature-statistics file.")
    return FeatureStats(mean=d["mean"], std=d["std"], count=int(d.get("count", 0)),
                        min_std=float(d.get("min_std", DEFAULT_MIN_STD)))
