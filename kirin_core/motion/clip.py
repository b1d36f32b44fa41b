"""The motion clip: Kirin's one in-memory and on-disk type for a piece of animation (DESIGN.md §4).

A clip holds local joint rotations (unit quaternions ``w, x, y, z``, SMAL convention: expressed in world axes at
rest, see :mod:`kirin_core.body.kinematics`), a root translation, and the rest joints of the skeleton it was made on.
Joint positions are never stored: they always come from forward kinematics, so bone lengths are constant by
construction. The shape β is stored too when the clip was made on the body model (it is optional: a clip retargeted
from BVH has rest joints but no β); FK uses ``rest_joints`` only, so reading a clip never needs the template.

Root translation convention: the root joint's world position at frame t is ``rest_joints[0] + root_translation[t]``
(so a clip that stands still in the rest pose has zero translation). Ground is the plane z = 0.

A generated clip also carries where its paws are planted (``contacts`` (T, 4) bool, the denoiser's contact block as
:func:`kirin_core.motion.generated.generated_contacts` reads it) and where its paws should be (``paw_targets``
(T, 4, 3), the joint-position block's paws), both in FOOT_JOINTS order: the one foot lock, run on whatever skeleton
the clip is put on (:func:`kirin_core.motion.retarget.lock_on`), uses what the network said instead of guessing
from the retargeted motion.

File format (``.npz``, written atomically): ``format = "kirin-motion-clip"``, ``version`` 1 (or 2 when the clip
carries contacts), ``fps`` (scalar), ``rotations (T, 35, 4)``, ``root_translation (T, 3)``, ``rest_joints (35, 3)``,
``joint_names (35,)``, optional ``beta (S,)``, ``captions (C,)`` strings, ``category``, ``source``, ``licence``,
``name`` (scalar strings); version 2 adds ``contacts (T, 4)`` and optional ``paw_targets (T, 4, 3)``.
"""
from __future__ import annotations

import os
import zlib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..body.kinematics import forward_kinematics
from ..body.model import body_length
from ..body.rotations import quat_normalize, quat_to_matrix
from ..body.skeleton import JOINT_NAMES, NUM_JOINTS
from ..errors import KirinError
from ..fileio import load_npz, save_npz

FORMAT_NAME = "kirin-motion-clip"
FORMAT_VERSION = 2                 # written when the clip carries contacts; 1 otherwise (older Kirin reads it)
READ_VERSIONS = (1, 2)
_REQUIRED = ("format", "version", "fps", "rotations", "root_translation", "rest_joints")


@dataclass
class MotionClip:
    """An animation on the 35-joint skeleton. Arrays are float64; quaternions are normalised on construction."""

    fps: float
    rotations: np.ndarray                       # (T, 35, 4) local quaternions w, x, y, z
    root_translation: np.ndarray                # (T, 3) metres; root world position = rest_joints[0] + this
    rest_joints: np.ndarray                     # (35, 3) rest joint positions the clip was made on
    beta: np.ndarray | None = None              # (S,) shape coefficients on the body model, when known
    captions: list[str] = field(default_factory=list)
    category: str = ""
    source: str = ""
    licence: str = ""
    name: str = ""
    contacts: np.ndarray | None = None          # (T, 4) bool: paws planted (a generated clip's; FOOT_JOINTS order)
    paw_targets: np.ndarray | None = None       # (T, 4, 3) where its paws should be (world, the clip's skeleton)

    def __post_init__(self) -> None:
        self.fps = float(self.fps)
        self.rotations = np.asarray(self.rotations, dtype=np.float64)
        self.root_translation = np.asarray(self.root_translation, dtype=np.float64)
        self.rest_joints = np.asarray(self.rest_joints, dtype=np.float64)
        self.beta = None if self.beta is None else np.asarray(self.beta, dtype=np.float64).reshape(-1)
        self.captions = [str(c) for c in self.captions]
        if self.contacts is not None:
            self.contacts = np.asarray(self.contacts) > 0.5
        if self.paw_targets is not None:
            self.paw_targets = np.asarray(self.paw_targets, dtype=np.float64)
        validate(self)
        norm = np.linalg.norm(self.rotations, axis=-1, keepdims=True)
        if np.any(np.abs(norm - 1.0) > 1e-12) or np.any(self.rotations[..., 0] < 0):   # keep exact values exact
            self.rotations = quat_normalize(self.rotations)

    # ---- construction ---------------------------------------------------------------------------------------
    @classmethod
    def from_matrices(cls, fps: float, rotmats: np.ndarray, root_translation: np.ndarray, rest_joints: np.ndarray,
                      **meta) -> "MotionClip":
        """A clip from (T, 35, 3, 3) local rotation matrices."""
        from ..body.rotations import matrix_to_quat
        return cls(fps=fps, rotations=matrix_to_quat(np.asarray(rotmats, dtype=np.float64)),
                   root_translation=root_translation, rest_joints=rest_joints, **meta)

    @classmethod
    def rest(cls, rest_joints: np.ndarray, num_frames: int = 1, fps: float = 20.0, **meta) -> "MotionClip":
        """A clip that holds the rest pose for ``num_frames`` frames."""
        q = np.zeros((num_frames, NUM_JOINTS, 4))
        q[..., 0] = 1.0
        return cls(fps=fps, rotations=q, root_translation=np.zeros((num_frames, 3)), rest_joints=rest_joints, **meta)

    def copy(self, **changes) -> "MotionClip":
        """A deep copy with some fields replaced. Contacts and paw targets belong to the motion: a copy with other
        rotations, root motion or rest joints drops them unless it is given its own."""
        base = dict(rotations=self.rotations.copy(), root_translation=self.root_translation.copy(),
                    rest_joints=self.rest_joints.copy(), beta=None if self.beta is None else self.beta.copy(),
                    captions=list(self.captions),
                    contacts=None if self.contacts is None else self.contacts.copy(),
                    paw_targets=None if self.paw_targets is None else self.paw_targets.copy())
        if any(k in changes for k in ("rotations", "root_translation", "rest_joints")):
            for k in ("contacts", "paw_targets"):
                if k not in changes:
                    base[k] = None
        base.update(changes)
        return replace(self, **base)

    # ---- derived quantities ---------------------------------------------------------------------------------
    @property
    def num_frames(self) -> int:
        return int(self.rotations.shape[0])

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (self.num_frames - 1) / self.fps

    def rotation_matrices(self) -> np.ndarray:
        """(T, 35, 3, 3) local rotation matrices."""
        return quat_to_matrix(self.rotations)

    def global_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """Global joint rotations (T, 35, 3, 3) and positions (T, 35, 3) by FK."""
        return forward_kinematics(self.rotation_matrices(), self.rest_joints, self.root_translation)

    def joint_positions(self) -> np.ndarray:
        """(T, 35, 3) world joint positions, always by forward kinematics."""
        return self.global_transforms()[1]

    def body_length(self) -> float:
        """The skeleton's body length (jaw tip to tail base), the scale of every relative tolerance."""
        return float(body_length(self.rest_joints))

    def root_positions(self) -> np.ndarray:
        """(T, 3) world positions of the root joint."""
        return self.rest_joints[0] + self.root_translation

    # ---- files ----------------------------------------------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The arrays of the clip ``.npz`` format: version 2 with contacts, 1 without."""
        arrays = {
            "format": np.array(FORMAT_NAME),
            "version": np.array(FORMAT_VERSION if self.contacts is not None else 1, dtype=np.int64),
            "fps": np.array(self.fps), "rotations": self.rotations, "root_translation": self.root_translation,
            "rest_joints": self.rest_joints, "joint_names": np.array(JOINT_NAMES),
            "captions": np.array(self.captions, dtype=str) if self.captions else np.zeros(0, dtype="<U1"),
            "category": np.array(self.category), "source": np.array(self.source),
            "licence": np.array(self.licence), "name": np.array(self.name),
        }
        if self.beta is not None:
            arrays["beta"] = self.beta
        if self.contacts is not None:
            arrays["contacts"] = self.contacts.astype(np.uint8)
            if self.paw_targets is not None:
                arrays["paw_targets"] = self.paw_targets
        return arrays

    def save(self, path: str | os.PathLike, overwrite: bool = False) -> Path:
        """Write the clip atomically (an existing file is only replaced with ``overwrite``)."""
        validate(self, str(path))
        return save_npz(path, self.to_arrays(), overwrite=overwrite)


def validate(clip: MotionClip, where: str = "motion clip") -> None:
    """Raise KirinError with one sentence if the clip's arrays are inconsistent."""
    r, t, j = clip.rotations, clip.root_translation, clip.rest_joints
    if not np.isfinite(clip.fps) or clip.fps <= 0:
        raise KirinError(f"The {where} has fps {clip.fps}; it must be a positive number.")
    if r.ndim != 3 or r.shape[1:] != (NUM_JOINTS, 4):
        raise KirinError(f"The {where} has rotations of shape {r.shape}; Kirin needs (frames, {NUM_JOINTS}, 4) "
                         f"quaternions on SMAL's {NUM_JOINTS} joints.")
    if r.shape[0] < 1:
        raise KirinError(f"The {where} has no frames.")
    if t.shape != (r.shape[0], 3):
        raise KirinError(f"The {where} has a root translation of shape {t.shape} for {r.shape[0]} frames; "
                         f"it needs ({r.shape[0]}, 3).")
    if j.shape != (NUM_JOINTS, 3):
        raise KirinError(f"The {where} has rest joints of shape {j.shape}; Kirin needs ({NUM_JOINTS}, 3).")
    for label, a in (("rotations", r), ("root translation", t), ("rest joints", j)):
        if not np.all(np.isfinite(a)):
            raise KirinError(f"The {where} has NaN or infinite values in its {label}.")
    if clip.beta is not None and not np.all(np.isfinite(clip.beta)):
        raise KirinError(f"The {where} has NaN or infinite values in its shape β.")
    if np.any(np.linalg.norm(r, axis=-1) < 1e-6):
        raise KirinError(f"The {where} has zero-length quaternions, which are not rotations.")
    if clip.contacts is not None and clip.contacts.shape != (r.shape[0], 4):
        raise KirinError(f"The {where} has foot contacts of shape {clip.contacts.shape}; they must be "
                         f"({r.shape[0]}, 4).")
    if clip.paw_targets is not None:
        if clip.contacts is None:
            raise KirinError(f"The {where} has paw targets but no foot contacts.")
        if clip.paw_targets.shape != (r.shape[0], 4, 3) or not np.all(np.isfinite(clip.paw_targets)):
            raise KirinError(f"The {where} has paw targets of shape {clip.paw_targets.shape} or with NaN; they "
                             f"must be finite, ({r.shape[0]}, 4, 3).")


def _str(a: np.ndarray) -> str:
    return str(a.item()) if a.shape == () else str(a)


def load_clip(path: str | os.PathLike) -> MotionClip:
    """Read a clip ``.npz``; every problem (wrong format or version, wrong joint count, NaNs, a truncated or corrupt
    file) is one KirinError sentence."""
    path = Path(path)
    try:
        d = load_npz(path, "motion-clip")
    except zlib.error as exc:
        raise KirinError(f"{path} is not a readable motion-clip file (it is truncated or corrupt: {exc}).") from None
    if "format" not in d or _str(d["format"]) != FORMAT_NAME:
        raise KirinError(f"{path} is not a Kirin motion-clip file (its 'format' field is missing or different).")
    try:
        version = int(d["version"]) if "version" in d else -1
    except (TypeError, ValueError):
        version = -1
    if version not in READ_VERSIONS:
        raise KirinError(f"{path} is motion-clip format version {version}; this Kirin reads versions "
                         f"{', '.join(map(str, READ_VERSIONS))}.")
    missing = [k for k in _REQUIRED if k not in d]
    if missing:
        raise KirinError(f"{path} lacks the field(s) {', '.join(missing)} of a motion-clip file.")
    if "joint_names" in d and [str(x) for x in d["joint_names"]] != list(JOINT_NAMES):
        raise KirinError(f"{path} has {len(d['joint_names'])} joints with other names; Kirin needs SMAL's "
                         f"{NUM_JOINTS} joints in SMAL's order.")
    try:
        fps = float(d["fps"])
    except (TypeError, ValueError):
        raise KirinError(f"{path} has an fps field that is not a number.") from None
    if d["rotations"].dtype.kind != "f" or d["root_translation"].dtype.kind != "f":
        raise KirinError(f"{path} stores rotations or translations that are not floating-point numbers.")
    try:
        return _build(d, fps)
    except KirinError as exc:
        raise KirinError(str(exc).replace("The motion clip", f"The motion clip {path}", 1)) from None


def _build(d: dict[str, np.ndarray], fps: float) -> MotionClip:
    return MotionClip(
        fps=fps, rotations=d["rotations"], root_translation=d["root_translation"], rest_joints=d["rest_joints"],
        beta=d["beta"] if "beta" in d else None,
        captions=[str(c) for c in d.get("captions", [])],
        category=_str(d.get("category", np.array(""))), source=_str(d.get("source", np.array(""))),
        licence=_str(d.get("licence", np.array(""))), name=_str(d.get("name", np.array(""))),
        contacts=d["contacts"] if "contacts" in d else None,
        paw_targets=d["paw_targets"] if "paw_targets" in d else None,
    )

