"""The body model (template) and its ``.npz`` file format (DESIGN.md §3).

A body model is a skinned mesh on the 35-joint skeleton with a linear shape space:
``v(β) = v_template + shapedirs · β``, rest joints ``J(β) = J_regressor · v(β)``, optional SMAL pose blend shapes,
and LBS weights. Named presets are β vectors; keypoints are vertex sets whose mean is the keypoint.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import KirinError
from ..fileio import load_npz, save_npz
from .kinematics import forward_kinematics, skinning_transforms
from .rotations import axis_angle_to_matrix
from .skeleton import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS, PARENTS
from .skinning import linear_blend_skinning

FORMAT_NAME = "kirin-body-model"
FORMAT_VERSION = 1
_REQUIRED = ("format", "version", "v_template", "faces", "weights", "J_regressor", "shapedirs", "parents",
             "joint_names")


@dataclass
class BodyModel:
    """A 35-joint skinned template with a linear shape space."""

    v_template: np.ndarray                       # (V, 3) float64, metres, Z up, facing −Y
    faces: np.ndarray                            # (F, 3) int64
    weights: np.ndarray                          # (V, 35) LBS weights, rows sum to 1
    J_regressor: np.ndarray                      # (35, V) rows sum to 1
    shapedirs: np.ndarray                        # (V, 3, S)
    shape_names: list[str] = field(default_factory=list)            # S names of the shape directions
    presets: dict[str, np.ndarray] = field(default_factory=dict)    # name → β (S,)
    keypoints: dict[str, np.ndarray] = field(default_factory=dict)  # name → vertex indices
    posedirs: np.ndarray | None = None           # (V, 3, 34·9) SMAL pose blend shapes, optional
    name: str = "body model"
    source: str = ""
    licence: str = ""

    # ---- sizes ------------------------------------------------------------------------------------------------
    @property
    def num_vertices(self) -> int:
        return int(self.v_template.shape[0])

    @property
    def num_shapes(self) -> int:
        return int(self.shapedirs.shape[2])

    # ---- evaluation -------------------------------------------------------------------------------------------
    def beta(self, beta: np.ndarray | str | None = None) -> np.ndarray:
        """A full-length β from a preset name, a (possibly shorter) vector, or None (zeros)."""
        if beta is None:
            return np.zeros(self.num_shapes)
        if isinstance(beta, str):
            return self.preset(beta)
        b = np.asarray(beta, dtype=np.float64)
        if b.shape[-1] > self.num_shapes:
            raise KirinError(f"A shape vector of {b.shape[-1]} values was given; this model has {self.num_shapes}.")
        if b.shape[-1] < self.num_shapes:
            b = np.concatenate([b, np.zeros(b.shape[:-1] + (self.num_shapes - b.shape[-1],))], axis=-1)
        return b

    def preset(self, name: str) -> np.ndarray:
        """The β of a named preset (case-insensitive)."""
        key = name.strip().lower()
        for k, v in self.presets.items():
            if k.lower() == key:
                return np.asarray(v, dtype=np.float64).copy()
        raise KirinError(f"Unknown shape preset {name!r}; known presets: {', '.join(sorted(self.presets))}.")

    def shaped_vertices(self, beta: np.ndarray | str | None = None) -> np.ndarray:
        """(..., V, 3) rest-pose vertices for shape β."""
        b = self.beta(beta)
        return self.v_template + np.einsum("vcs,...s->...vc", self.shapedirs.astype(np.float64), b)

    def rest_joints(self, beta: np.ndarray | str | None = None, vertices: np.ndarray | None = None) -> np.ndarray:
        """(..., 35, 3) rest joints regressed from the shaped vertices."""
        v = self.shaped_vertices(beta) if vertices is None else vertices
        return np.einsum("jv,...vc->...jc", self.J_regressor.astype(np.float64), v)

    def pose(self, rotmats: np.ndarray | None = None, beta: np.ndarray | str | None = None,
             root_translation: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Posed vertices (..., V, 3) and joints (..., 35, 3) for local rotations (..., 35, 3, 3) and one β."""
        v_shaped = self.shaped_vertices(beta)
        rest = self.rest_joints(vertices=v_shaped)
        if rotmats is None:
            rotmats = np.broadcast_to(np.eye(3), (NUM_JOINTS, 3, 3))
        rotmats = np.asarray(rotmats, dtype=np.float64)
        g_rot, g_pos = forward_kinematics(rotmats, rest, root_translation)
        if self.posedirs is not None:
            feat = (rotmats[..., 1:, :, :] - np.eye(3)).reshape(rotmats.shape[:-3] + (-1,))
            v_bind = v_shaped + np.einsum("vcp,...p->...vc", self.posedirs, feat)
            # Pose blend shapes differ per frame, so skin frame by frame.
            tr = skinning_transforms(g_rot, g_pos, rest)
            flat_v = v_bind.reshape((-1,) + v_bind.shape[-2:])
            flat_t = tr.reshape((-1,) + tr.shape[-3:])
            verts = np.stack([linear_blend_skinning(flat_v[i], self.weights, flat_t[i]) for i in range(len(flat_t))])
            verts = verts.reshape(tr.shape[:-3] + v_bind.shape[-2:])
        else:
            verts = linear_blend_skinning(v_shaped, self.weights, skinning_transforms(g_rot, g_pos, rest))
        return verts, g_pos

    def pose_axis_angle(self, axis_angle: np.ndarray, beta=None, root_translation=None):
        """:meth:`pose` with (..., 35, 3) axis-angle rotations (the SMAL-file convention)."""
        return self.pose(axis_angle_to_matrix(axis_angle), beta, root_translation)

    def keypoint_positions(self, vertices: np.ndarray) -> tuple[list[str], np.ndarray]:
        """Names and (..., K, 3) positions of the keypoints (mean of each keypoint's vertex set)."""
        names = list(self.keypoints)
        pos = np.stack([vertices[..., self.keypoints[n], :].mean(axis=-2) for n in names], axis=-2)
        return names, pos

    # ---- file format ------------------------------------------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The arrays of the ``.npz`` file format, version :data:`FORMAT_VERSION`."""
        kp_names = list(self.keypoints)
        kp_index = np.concatenate([np.asarray(self.keypoints[n], np.int64) for n in kp_names]) if kp_names \
            else np.zeros(0, np.int64)
        kp_offsets = np.cumsum([0] + [len(self.keypoints[n]) for n in kp_names]).astype(np.int64)
        preset_names = sorted(self.presets)
        arrays = {
            "format": np.array(FORMAT_NAME), "version": np.array(FORMAT_VERSION),
            "v_template": self.v_template.astype(np.float64), "faces": self.faces.astype(np.int64),
            "weights": self.weights.astype(np.float32), "J_regressor": self.J_regressor.astype(np.float32),
            "shapedirs": self.shapedirs.astype(np.float32), "parents": np.asarray(PARENTS, np.int64),
            "joint_names": np.array(JOINT_NAMES), "shape_names": np.array(self.shape_names, dtype=str),
            "preset_names": np.array(preset_names, dtype=str),
            "preset_betas": np.array([self.presets[n] for n in preset_names], np.float32).reshape(
                len(preset_names), self.num_shapes),
            "keypoint_names": np.array(kp_names, dtype=str), "keypoint_index": kp_index,
            "keypoint_offsets": kp_offsets,
            "name": np.array(self.name), "source": np.array(self.source), "licence": np.array(self.licence),
        }
        if self.posedirs is not None:
            arrays["posedirs"] = self.posedirs.astype(np.float32)
        return arrays

    def save(self, path: str | os.PathLike, overwrite: bool = False) -> Path:
        """Validate and write the model as a body-model ``.npz`` (atomically)."""
        validate(self, str(path))
        return save_npz(path, self.to_arrays(), overwrite=overwrite)


def validate(model: BodyModel, where: str = "body model") -> None:
    """Raise KirinError with one sentence if the model's arrays are inconsistent."""
    v = model.v_template
    if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 4:
        raise KirinError(f"{where}: v_template must be a (V, 3) array of at least 4 vertices, got {v.shape}.")
    n = v.shape[0]
    checks = [
        (model.faces.ndim == 2 and model.faces.shape[1] == 3, f"faces must be (F, 3), got {model.faces.shape}"),
        (model.weights.shape == (n, NUM_JOINTS),
         f"weights must be ({n}, {NUM_JOINTS}) for {NUM_JOINTS} joints, got {model.weights.shape}"),
        (model.J_regressor.shape == (NUM_JOINTS, n),
         f"J_regressor must be ({NUM_JOINTS}, {n}) for {NUM_JOINTS} joints, got {model.J_regressor.shape}"),
        (model.shapedirs.ndim == 3 and model.shapedirs.shape[:2] == (n, 3),
         f"shapedirs must be ({n}, 3, S), got {model.shapedirs.shape}"),
    ]
    for ok, msg in checks:
        if not ok:
            raise KirinError(f"{where}: {msg}.")
    if model.faces.size and (model.faces.min() < 0 or model.faces.max() >= n):
        raise KirinError(f"{where}: faces index vertices outside 0..{n - 1}.")
    for name, arr in (("v_template", v), ("weights", model.weights), ("J_regressor", model.J_regressor),
                      ("shapedirs", model.shapedirs)):
        if not np.all(np.isfinite(arr)):
            raise KirinError(f"{where}: {name} contains NaN or infinite values.")
    if len(model.shape_names) not in (0, model.num_shapes):
        raise KirinError(f"{where}: {len(model.shape_names)} shape names for {model.num_shapes} shape directions.")
    for pname, b in model.presets.items():
        if np.asarray(b).shape != (model.num_shapes,):
            raise KirinError(f"{where}: preset {pname!r} has {np.asarray(b).size} values, expected {model.num_shapes}.")
    for kname, idx in model.keypoints.items():
        idx = np.asarray(idx)
        if idx.size == 0 or idx.min() < 0 or idx.max() >= n:
            raise KirinError(f"{where}: keypoint {kname!r} names vertices outside the mesh.")
    if model.posedirs is not None and model.posedirs.shape != (n, 3, (NUM_JOINTS - 1) * 9):
        raise KirinError(f"{where}: posedirs must be ({n}, 3, {(NUM_JOINTS - 1) * 9}), got {model.posedirs.shape}.")


def _str(a: np.ndarray) -> str:
    return str(a.item()) if a.shape == () else str(a)


def load_body_model(path: str | os.PathLike) -> BodyModel:
    """Read a body-model ``.npz``; every problem is one KirinError sentence."""
    path = Path(path)
    if path.suffix.lower() == ".pkl":
        raise KirinError(f"{path} is a pickle; load a real SMAL model with kirin_core.body.smal.load_smal_pickle.")
    d = load_npz(path, "body-model")
    if "format" not in d or _str(d["format"]) != FORMAT_NAME:
        raise KirinError(f"{path} is not a Kirin body-model file (its 'format' field is missing or different).")
    try:
        version = int(d["version"]) if "version" in d else -1
    except (TypeError, ValueError):
        raise KirinError(f"{path} has an unreadable format version ({_str(d['version'])!r}).") from None
    if version != FORMAT_VERSION:
        raise KirinError(f"{path} is body-model format version {version}; this Kirin reads version {FORMAT_VERSION}.")
    missing = [k for k in _REQUIRED if k not in d]
    if missing:
        raise KirinError(f"{path} lacks the field(s) {', '.join(missing)} of a body-model file.")
    names = [str(x) for x in d["joint_names"]]
    if len(names) != NUM_JOINTS or list(d["parents"]) != list(PARENTS):
        raise KirinError(f"{path} has {len(names)} joints with another hierarchy; Kirin needs SMAL's {NUM_JOINTS} joints.")
    if names != list(JOINT_NAMES):
        bad = next(n for n, m in zip(names, JOINT_NAMES) if n != m)
        raise KirinError(f"{path} names a joint {bad!r} where SMAL's order expects {JOINT_NAMES[names.index(bad)]!r}.")
    offsets = d.get("keypoint_offsets", np.zeros(1, np.int64))
    kp_index = d.get("keypoint_index", np.zeros(0, np.int64))
    keypoints = {str(n): kp_index[offsets[i]:offsets[i + 1]].astype(np.int64)
                 for i, n in enumerate(d.get("keypoint_names", np.zeros(0, str)))}
    preset_betas = d.get("preset_betas", np.zeros((0, d["shapedirs"].shape[-1])))
    model = BodyModel(
        v_template=d["v_template"].astype(np.float64), faces=d["faces"].astype(np.int64),
        weights=d["weights"].astype(np.float64), J_regressor=d["J_regressor"].astype(np.float64),
        shapedirs=d["shapedirs"].astype(np.float64),
        shape_names=[str(x) for x in d.get("shape_names", [])],
        presets={str(n): preset_betas[i].astype(np.float64) for i, n in enumerate(d.get("preset_names", []))},
        keypoints=keypoints,
        posedirs=d["posedirs"].astype(np.float64) if "posedirs" in d else None,
        name=_str(d.get("name", np.array(path.stem))), source=_str(d.get("source", np.array(""))),
        licence=_str(d.get("licence", np.array(""))),
    )
    validate(model, str(path))
    return model


def default_model_path() -> Path:
    """The shipped template, ``models/kirin_quadruped.npz`` (overridable with $KIRIN_MODELS)."""
    root = os.environ.get("KIRIN_MODELS")
    base = Path(root) if root else Path(__file__).resolve().parents[2] / "models"
    return base / "kirin_quadruped.npz"


def load_default_model() -> BodyModel:
    """Load the shipped template (a clear error if it has not been built)."""
    path = default_model_path()
    if not path.exists():
        raise KirinError(f"The shipped template {path} is missing; build it with `python -m kirin_core.data.template`.")
    return load_body_model(path)


_REST_CACHE: dict[tuple, np.ndarray] = {}


def template_rest_joints(preset: str | None = None) -> np.ndarray:
    """(35, 3) rest joints of the shipped template (``preset`` None: its mean shape), a fresh copy each call.

    Why a cache: generating one motion asked the template for its rest joints seven times (the footfall, ease, body
    rhythm and decode stages each), and each read decompressed the whole 5 MB template — 0.09 s of a 1.7 s
    generation. Keyed by the file's path, size and modification time, so a rebuilt template is read again."""
    path = default_model_path()
    try:
        st = path.stat()
    except OSError:
        return load_default_model().rest_joints(preset)       # its one-sentence error
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns, preset)
    if key not in _REST_CACHE:
        if len(_REST_CACHE) > 64:
            _REST_CACHE.clear()
        _REST_CACHE[key] = np.asarray(load_body_model(path).rest_joints(preset), np.float64)
    return _REST_CACHE[key].copy()


def body_length(joints: np.ndarray) -> np.ndarray:
    """Body length used for every relative tolerance: distance from the jaw tip (Mouth) to the tail base (Tail1)."""
    return np.linalg.norm(joints[..., JOINT_INDEX["Mouth"], :] - joints[..., JOINT_INDEX["Tail1"], :], axis=-1)
