"""A chumpy-free loader for the real SMAL model pickle (``smal_CVPR2017.pkl``, Zuffi et al. 2017).

SMAL is distributed under a research licence and is never bundled with Kirin; users who hold it load it here::

    model = load_smal_pickle("smal_CVPR2017.pkl")                       # a kirin_core BodyModel, in Kirin's frame
    convert_smal_pickle("smal_CVPR2017.pkl", "smal.npz")                 # the same, saved as a body-model .npz

The pickle was written by Python 2 with chumpy objects (``chumpy.ch.Ch`` holding its array in the ``x`` entry of its
``__dict__``; derived expressions such as ``chumpy.reordering.Select``/``Reshape`` holding their operand in ``a``) and a
``scipy.sparse`` ``J_regressor``. :class:`_SMALUnpickler` never imports chumpy or runs code from the file: it maps
chumpy classes to an inert stand-in that records the pickled state and is then evaluated with numpy, rebuilds sparse
matrices from their stored ``data/indices/indptr``, and refuses every other class.

Frame. SMAL's canonical frame has the animal's head toward +X, its back up (+Z) and its left side +Y; its mesh is
mirror-symmetric about the plane y = 0. Sources: SMALify's ``smal_model/smal_basics.py``
(``align_smal_template_to_symmetry_axis`` mirrors vertices with ``[1, -1, 1]``, i.e. y is the lateral axis), and the
SMAL template exported by its authors (``silviazuffi/smalst``, ``smal_model/template_w_tex_uv.obj``, a Blender Y-up
OBJ export: tail at x ≈ −1.2, nose at x ≈ +0.88, paws at the bottom, and SMALify's "left ear tip" vertex 150 on the
+Y side). Kirin's frame (DESIGN.md §2) has the animal face −Y, Z up and its left +X. One constant rotation maps the
first to the second — a −90° turn about Z::

    SMAL_TO_KIRIN = [[0, 1, 0],      x_kirin =  y_smal   (left)
                     [-1, 0, 0],     y_kirin = -x_smal   (forward is −Y)
                     [0, 0, 1]]      z_kirin =  z_smal   (up)

Points map as ``p' = C p``; because SMAL's joint frames are world-aligned, local rotations map as ``R' = C R Cᵀ`` and
the pose-blend-shape features ``R − I`` map the same way, so ``posedirs`` is transformed as
``P'[v, e, k, c, d] = Σ C[e, i] C[c, a] C[d, b] P[v, i, k, a, b]`` (derivation in :func:`_convert_posedirs`); the
converted model then gives exactly ``C · SMAL(β, R)`` for every β and pose. No translation or scale is applied (SMAL's
units and origin are kept; the loaded model is not grounded at z = 0).
"""
from __future__ import annotations

import io
import os
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import KirinError
from ..fileio import read_bytes
from .model import BodyModel, validate
from .skeleton import JOINT_INDEX, NUM_JOINTS, PARENTS

# The one frame change SMAL → Kirin (see the module docstring for its source).
SMAL_TO_KIRIN = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])

SMAL_NUM_VERTICES = 3889
SMAL_NUM_FACES = 7774

# Keypoint vertices of the real SMAL mesh (3,889 vertices), as used by SMALify's smal_model/smal_torch.py.
SMAL_KEYPOINT_VERTICES: dict[str, tuple[int, ...]] = {
    "nose": (1863,), "chin": (26,), "right_ear_tip": (2124,), "left_ear_tip": (150,), "left_eye": (3055,),
    "right_eye": (1097,),
}

# Order of the shape-family means (``cluster_means``) in SMAL's ``smal_CVPR2017_data.pkl``.
SMAL_FAMILIES: tuple[str, ...] = ("cats", "dogs", "horses", "cows", "hippos")

_REQUIRED_KEYS = ("v_template", "f", "weights", "J_regressor", "shapedirs", "kintree_table")

_SAFE_BUILTINS = {"object", "set", "frozenset", "slice", "complex", "bytearray", "list", "dict", "tuple", "int",
                  "float", "bool", "str", "bytes"}
_SAFE_NUMPY = {"_reconstruct", "scalar", "ndarray", "dtype", "_frombuffer"}


# ---- stand-ins for pickled classes ------------------------------------------------------------------------------
class _Recorded:
    """Inert stand-in for a pickled object of a foreign class: it only records the pickled state."""

    _pickled_class = "?"

    def __new__(cls, *args: Any, **kwargs: Any):
        obj = object.__new__(cls)
        obj.__dict__["_args"] = args
        return obj

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        pass

    def __setstate__(self, state: Any) -> None:
        if isinstance(state, tuple) and len(state) == 2:   # (dict, slots) states
            merged = dict(state[0] or {})
            merged.update(state[1] or {})
            state = merged
        self.__dict__["_state"] = state if isinstance(state, dict) else {"_raw": state}

    @property
    def state(self) -> dict:
        return self.__dict__.get("_state", {})

    @property
    def kind(self) -> str:
        return self._pickled_class.rsplit(".", 1)[-1]


class _ChumpyStandIn(_Recorded):
    """A chumpy object (``chumpy.ch.Ch`` or a derived expression)."""


class _SparseStandIn(_Recorded):
    """A ``scipy.sparse`` matrix, rebuilt from its stored arrays (independent of the scipy version that wrote it)."""


_STAND_IN_CACHE: dict[tuple[str, str], type] = {}


def _stand_in(base: type, module: str, name: str) -> type:
    key = (module, name)
    if key not in _STAND_IN_CACHE:
        _STAND_IN_CACHE[key] = type(name, (base,), {"_pickled_class": f"{module}.{name}"})
    return _STAND_IN_CACHE[key]


def _numpy_attr(name: str):
    if name in ("ndarray", "dtype"):
        return getattr(np, name)
    modules = ("numpy._core.multiarray", "numpy._core.numeric", "numpy.core.multiarray", "numpy.core.numeric")
    import importlib
    import warnings
    for mod_name in modules:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                mod = importlib.import_module(mod_name)
        except ImportError:
            continue
        if hasattr(mod, name):
            return getattr(mod, name)
    raise AttributeError(name)


class _SMALUnpickler(pickle.Unpickler):
    """Unpickler for SMAL model files: chumpy → stand-ins, scipy.sparse → stand-ins, numpy arrays, nothing else."""

    def find_class(self, module: str, name: str):  # noqa: D401 - pickle API
        if module == "chumpy" or module.startswith("chumpy."):
            return _stand_in(_ChumpyStandIn, module, name)
        if module.startswith("scipy.sparse"):
            return _stand_in(_SparseStandIn, module, name)
        if module.split(".")[0] == "numpy" and name in _SAFE_NUMPY:
            try:
                return _numpy_attr(name)
            except AttributeError:
                pass
        if module in ("copy_reg", "copyreg") and name in ("_reconstructor", "__newobj__"):
            import copyreg
            return getattr(copyreg, name)
        if module == "_codecs" and name == "encode":   # how Python 3 protocol-0/1 pickles store bytes
            import codecs
            return codecs.encode
        if module in ("__builtin__", "builtins") and name in _SAFE_BUILTINS:
            import builtins
            return getattr(builtins, name)
        raise _ForeignClass(f"{module}.{name}")


class _ForeignClass(Exception):
    pass


class _Unsupported(Exception):
    pass


# ---- evaluation of recorded objects -----------------------------------------------------------------------------
def _to_array(obj: Any, depth: int = 0) -> Any:
    """A numpy array (or scipy.sparse matrix) from a stored value, chumpy stand-in or sparse stand-in."""
    if depth > 50:
        raise _Unsupported("a chumpy expression nested too deeply")
    if isinstance(obj, np.ndarray):
        return obj
    if isinstance(obj, _SparseStandIn):
        return _sparse(obj)
    if isinstance(obj, _ChumpyStandIn):
        return _chumpy_value(obj, depth)
    try:
        import scipy.sparse as sp
        if sp.issparse(obj):
            return obj
    except ImportError:  # pragma: no cover - scipy is a dependency
        pass
    if isinstance(obj, (list, tuple, int, float, np.generic)):
        return np.asarray(obj)
    raise _Unsupported(f"a value of type {type(obj).__name__}")


def _chumpy_value(obj: _ChumpyStandIn, depth: int) -> np.ndarray:
    d, kind = obj.state, obj.kind
    if kind in _CHUMPY_OPS:
        return np.asarray(_CHUMPY_OPS[kind](d, lambda v: np.asarray(_to_array(v, depth + 1))))
    if "x" in d:                       # chumpy.ch.Ch (or a subclass that only stores its value)
        return np.asarray(_to_array(d["x"], depth + 1))
    raise _Unsupported(f"a chumpy {kind} expression")


def _select(d, ev):
    r = ev(d["a"]).ravel()[np.asarray(d["idxs"], dtype=np.int64)].copy()
    return r.reshape(d["preferred_shape"]) if "preferred_shape" in d else r


_CHUMPY_OPS = {
    "Select": _select,
    "Reshape": lambda d, ev: ev(d["a"]).reshape(d["newshape"]),
    "transpose": lambda d, ev: np.transpose(ev(d["a"]), d.get("axes")),
    "swapaxes": lambda d, ev: np.swapaxes(ev(d["a"]), d["axis1"], d["axis2"]),
    "add": lambda d, ev: ev(d["a"]) + ev(d["b"]),
    "subtract": lambda d, ev: ev(d["a"]) - ev(d["b"]),
    "multiply": lambda d, ev: ev(d["a"]) * ev(d["b"]),
    "divide": lambda d, ev: ev(d["x1"] if "x1" in d else d["a"]) / ev(d["x2"] if "x2" in d else d["b"]),
    "negative": lambda d, ev: -ev(d["a"] if "a" in d else d["x"]),
}


def _sparse(obj: _SparseStandIn):
    import scipy.sparse as sp
    d, kind = obj.state, obj.kind
    shape = d.get("_shape", d.get("shape"))
    if shape is None:
        raise _Unsupported(f"a sparse {kind} without a shape")
    shape = tuple(int(s) for s in shape)
    fmt = kind.split("_")[0]
    if fmt in ("csc", "csr"):
        cls = sp.csc_matrix if fmt == "csc" else sp.csr_matrix
        return cls((np.asarray(d["data"]), np.asarray(d["indices"]), np.asarray(d["indptr"])), shape=shape)
    if fmt == "coo":
        row = d.get("row", d.get("coords", (None, None))[0] if "coords" in d else None)
        col = d.get("col", d.get("coords", (None, None))[1] if "coords" in d else None)
        return sp.coo_matrix((np.asarray(d["data"]), (np.asarray(row), np.asarray(col))), shape=shape).tocsc()
    raise _Unsupported(f"a sparse matrix of type {kind}")


def _dense(a) -> np.ndarray:
    try:
        import scipy.sparse as sp
        if sp.issparse(a):
            return np.asarray(a.toarray(), dtype=np.float64)
    except ImportError:  # pragma: no cover
        pass
    return np.asarray(a, dtype=np.float64)


# ---- reading --------------------------------------------------------------------------------------------------------
def read_smal_pickle(path: str | os.PathLike, what: str = "SMAL model") -> dict:
    """The raw dictionary of a SMAL pickle, chumpy objects still as stand-ins (never executes code from the file)."""
    path = Path(path)
    data = read_bytes(path, what)
    try:
        obj = _SMALUnpickler(io.BytesIO(data), encoding="latin1").load()
    except _ForeignClass as exc:
        raise KirinError(f"{path} is not a {what}: it contains a {exc} object, which a SMAL file never holds, "
                         f"so it was not loaded.") from None
    except RecursionError:
        raise KirinError(f"{path} is not a readable {what} pickle (it is nested too deeply).") from None
    except Exception as exc:  # pickle raises many types on garbage: UnpicklingError, EOFError, ValueError, …
        reason = "it is empty" if not data else f"{type(exc).__name__}: {exc}"
        raise KirinError(f"{path} is not a readable {what} pickle ({reason}).") from None
    if not isinstance(obj, dict):
        raise KirinError(f"{path} is a pickle but not a {what} (it holds a {type(obj).__name__}, not a dictionary "
                         f"of model arrays).")
    return obj


def _field(raw: dict, key: str, path: Path) -> Any:
    try:
        return _to_array(raw[key])
    except _Unsupported as exc:
        raise KirinError(f"{path}: its {key!r} entry is {exc}, which this loader cannot evaluate without chumpy.") \
            from None
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise KirinError(f"{path}: its {key!r} entry is malformed ({type(exc).__name__}: {exc}).") from None


def _parents_from_kintree(kintree: np.ndarray, path: Path) -> list[int]:
    kt = np.asarray(kintree)
    if kt.ndim != 2 or kt.shape[0] != 2:
        raise KirinError(f"{path}: kintree_table must be a 2×J table, got shape {kt.shape}.")
    if kt.shape[1] != NUM_JOINTS:
        raise KirinError(f"{path} has {kt.shape[1]} joints; Kirin needs SMAL's {NUM_JOINTS}-joint skeleton.")
    ids = [int(i) for i in kt[1]]
    col = {jid: c for c, jid in enumerate(ids)}
    if len(col) != len(ids):
        raise KirinError(f"{path}: kintree_table lists a joint id twice.")
    parents = []
    for c in range(kt.shape[1]):
        pid = int(np.int64(kt[0, c]))
        parents.append(col.get(pid, -1) if c > 0 else -1)
    return parents


def _convert_posedirs(posedirs: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Pose blend shapes in the new frame.

    SMAL adds ``P[v, i, k, a, b] · (R_k − I)[a, b]`` (summed over joint k ≥ 1 and a, b) to vertex coordinate i. In the
    new frame points are ``p' = C p`` and rotations ``R' = C R Cᵀ``, so ``R − I = Cᵀ (R' − I) C``, i.e.
    ``(R − I)[a, b] = Σ_cd C[c, a] (R' − I)[c, d] C[d, b]``. The offset in the new frame is ``C`` times the old one;
    collecting terms, ``P'[v, e, k, c, d] = Σ_{i,a,b} C[e, i] C[c, a] C[d, b] P[v, i, k, a, b]``.
    """
    n_v = posedirs.shape[0]
    p = posedirs.reshape(n_v, 3, -1, 3, 3)
    out = np.einsum("ei,ca,db,vikab->vekcd", c, c, c, p, optimize=True)
    return out.reshape(n_v, 3, -1)


def _check_frame(model: BodyModel, path: Path) -> None:
    """Refuse a pickle whose rest pose is not in SMAL's canonical frame (it would come out sideways or mirrored)."""
    j = model.rest_joints()
    ji = JOINT_INDEX
    forward = j[ji["Mouth"]] - j[ji["Tail1"]]
    left = j[ji["LLeg1"]] - j[ji["RLeg1"]]
    up = j[ji["Head"]] - 0.5 * (j[ji["LFoot"]] + j[ji["RFoot"]])
    ok = (-forward[1] > np.abs(forward[[0, 2]]).max() and left[0] > np.abs(left[[1, 2]]).max() and up[2] > 0)
    if not ok:
        raise KirinError(f"{path}: its rest pose is not in SMAL's canonical frame (head toward +X, up +Z, left +Y), "
                         f"so it cannot be converted to Kirin's frame reliably.")


def smal_to_body_model(raw: dict, path: str | os.PathLike = "SMAL model", *, check_frame: bool = True,
                       family_means: np.ndarray | None = None) -> BodyModel:
    """Convert the dictionary of a SMAL pickle (from :func:`read_smal_pickle`) to a Kirin BodyModel."""
    path = Path(path)
    missing = [k for k in _REQUIRED_KEYS if k not in raw]
    if missing:
        raise KirinError(f"{path} is a pickle but not a SMAL model: it lacks {', '.join(missing)}.")
    v = _dense(_field(raw, "v_template", path))
    if v.ndim != 2 or v.shape[1] != 3:
        raise KirinError(f"{path}: v_template must be a (V, 3) array, got shape {v.shape}.")
    n = v.shape[0]
    faces = np.asarray(_dense(_field(raw, "f", path)), dtype=np.int64)
    parents = _parents_from_kintree(_dense(_field(raw, "kintree_table", path)), path)
    if parents != list(PARENTS):
        raise KirinError(f"{path}: its kinematic tree differs from SMAL's 35-joint skeleton, so the joints cannot be "
                         f"named.")
    weights = _dense(_field(raw, "weights", path))
    if weights.ndim != 2 or weights.shape[0] != n:
        raise KirinError(f"{path}: weights must be a ({n}, {NUM_JOINTS}) array, got shape {weights.shape}.")
    if weights.shape[1] != NUM_JOINTS:
        raise KirinError(f"{path} has skinning weights for {weights.shape[1]} joints; Kirin needs SMAL's "
                         f"{NUM_JOINTS}.")
    jreg = _dense(_field(raw, "J_regressor", path))
    if jreg.shape != (NUM_JOINTS, n):
        raise KirinError(f"{path}: J_regressor must be ({NUM_JOINTS}, {n}), got shape {jreg.shape}.")
    shapedirs = _dense(_field(raw, "shapedirs", path))
    if shapedirs.ndim == 2 and shapedirs.shape[0] == 3 * n:
        shapedirs = shapedirs.reshape(n, 3, -1)
    if shapedirs.ndim != 3 or shapedirs.shape[:2] != (n, 3):
        raise KirinError(f"{path}: shapedirs must be a ({n}, 3, S) array, got shape {shapedirs.shape}.")
    posedirs = None
    if "posedirs" in raw:
        bs_type = raw.get("bs_type", "lrotmin")
        if str(bs_type) != "lrotmin":
            raise KirinError(f"{path} uses pose blend shapes of type {bs_type!r}; Kirin reads SMAL's 'lrotmin'.")
        posedirs = _dense(_field(raw, "posedirs", path))
        n_feat = (NUM_JOINTS - 1) * 9
        if posedirs.ndim == 2 and posedirs.shape == (3 * n, n_feat):
            posedirs = posedirs.reshape(n, 3, n_feat)
        if posedirs.shape != (n, 3, n_feat):
            raise KirinError(f"{path}: posedirs must be ({n}, 3, {n_feat}), got shape {posedirs.shape}.")
    bs_style = raw.get("bs_style", "lbs")
    if str(bs_style) != "lbs":
        raise KirinError(f"{path} uses skinning of type {bs_style!r}; Kirin reads SMAL's linear blend skinning.")

    c = SMAL_TO_KIRIN
    n_shapes = shapedirs.shape[2]
    presets: dict[str, np.ndarray] = {}
    if family_means is not None:
        fm = np.asarray(family_means, dtype=np.float64)
        if fm.ndim != 2 or fm.shape[0] != len(SMAL_FAMILIES):
            raise KirinError(f"SMAL's cluster_means must hold {len(SMAL_FAMILIES)} family β vectors, "
                             f"got shape {fm.shape}.")
        for name, b in zip(SMAL_FAMILIES, fm):
            full = np.zeros(n_shapes)
            k = min(n_shapes, b.shape[0])
            full[:k] = b[:k]
            presets[name] = full
    keypoints = {}
    if n == SMAL_NUM_VERTICES:
        keypoints = {k: np.asarray(ids, np.int64) for k, ids in SMAL_KEYPOINT_VERTICES.items()}
    model = BodyModel(
        v_template=v @ c.T,
        faces=faces,
        weights=weights,
        J_regressor=jreg,
        shapedirs=np.einsum("ei,vis->ves", c, shapedirs),
        shape_names=[f"smal_pc{i:02d}" for i in range(n_shapes)],
        presets=presets,
        keypoints=keypoints,
        posedirs=None if posedirs is None else _convert_posedirs(posedirs, c),
        name="SMAL",
        source=f"SMAL model pickle {path.name} (Zuffi et al. 2017), converted to Kirin's frame by "
               f"kirin_core.body.smal",
        licence="SMAL model licence (research only, not redistributable): https://smal.is.tue.mpg.de/license",
    )
    validate(model, str(path))
    if check_frame:
        _check_frame(model, path)
    return model


def load_smal_pickle(path: str | os.PathLike, data_path: str | os.PathLike | None = None, *,
                     check_frame: bool = True) -> BodyModel:
    """Load SMAL's model pickle as a Kirin :class:`BodyModel` (Kirin's frame, with SMAL's pose blend shapes).

    ``data_path`` optionally names SMAL's ``smal_CVPR2017_data.pkl``; its ``cluster_means`` become the presets
    ``cats dogs horses cows hippos``. Every problem is one KirinError sentence; chumpy is not needed.
    """
    raw = read_smal_pickle(path)
    means = None
    if data_path is not None:
        data = read_smal_pickle(data_path, what="SMAL data")
        if "cluster_means" not in data:
            raise KirinError(f"{data_path} is not SMAL's data file: it lacks cluster_means.")
        means = _dense(_field(data, "cluster_means", Path(data_path)))
    return smal_to_body_model(raw, path, check_frame=check_frame, family_means=means)


def convert_smal_pickle(src: str | os.PathLike, dst: str | os.PathLike, data_path: str | os.PathLike | None = None,
                        overwrite: bool = False) -> Path:
    """Load a SMAL pickle and save it as a Kirin body-model ``.npz`` (for your own use: SMAL's licence applies)."""
    from ..fileio import check_writable
    check_writable(dst, overwrite)
    return load_smal_pickle(src, data_path).save(dst, overwrite=overwrite)
