"""The chumpy-free SMAL loader on a synthetic pickle in SMAL's layout (built here; SMAL itself is never bundled)."""
from __future__ import annotations

import pickle
import sys
import types

import numpy as np
import pytest
import scipy.sparse as sp

from kirin_core.body.model import load_body_model
from kirin_core.body.skeleton import JOINT_INDEX, NUM_JOINTS, PARENTS
from kirin_core.body.smal import SMAL_TO_KIRIN, convert_smal_pickle, load_smal_pickle
from kirin_core.errors import KirinError
from toy_model import toy_rest_joints

V, F, S, P = 3889, 7774, 41, 306


# ---- a fake chumpy, present only while pickling ----------------------------------------------------------------
def _fake_chumpy() -> dict[str, types.ModuleType]:
    ch = types.ModuleType("chumpy.ch")
    reordering = types.ModuleType("chumpy.reordering")

    class Ch:  # the real class keeps its array in __dict__['x'] plus private bookkeeping
        pass

    class Select:
        pass

    Ch.__module__, Ch.__qualname__ = "chumpy.ch", "Ch"
    Select.__module__, Select.__qualname__ = "chumpy.reordering", "Select"
    ch.Ch, reordering.Select = Ch, Select
    root = types.ModuleType("chumpy")
    root.ch, root.reordering, root.Ch = ch, reordering, Ch
    return {"chumpy": root, "chumpy.ch": ch, "chumpy.reordering": reordering}


def _ch(mods, arr):
    obj = mods["chumpy.ch"].Ch.__new__(mods["chumpy.ch"].Ch)
    obj.__dict__.update({"x": np.asarray(arr), "_dirty_vars": set(), "_itr": None, "_make_dense": False,
                         "_make_sparse": False, "_depends_on_deps": {}})
    return obj


def _select(mods, arr):
    """A chumpy.reordering.Select over a Ch, as chumpy writes slices of model arrays."""
    obj = mods["chumpy.reordering"].Select.__new__(mods["chumpy.reordering"].Select)
    flat = np.asarray(arr).ravel()
    obj.__dict__.update({"a": _ch(mods, flat), "idxs": np.arange(flat.size), "preferred_shape": arr.shape,
                         "_dirty_vars": set()})
    return obj


def smal_frame_joints() -> np.ndarray:
    """Plausible rest joints in SMAL's frame (head +X, up +Z, left +Y): Kirin's toy joints mapped back."""
    return toy_rest_joints() @ SMAL_TO_KIRIN  # row-wise Cᵀ p


def make_synthetic_smal(seed: int = 0) -> dict[str, np.ndarray]:
    """Random but plausible arrays in SMAL's layout and frame (plain numpy; chumpy wrapping happens later)."""
    rng = np.random.default_rng(seed)
    joints = smal_frame_joints()
    owner = np.arange(V) % NUM_JOINTS
    v = joints[owner] + rng.normal(scale=0.04, size=(V, 3))
    base, o1 = rng.integers(0, V, F), rng.integers(1, 100, F)
    o2 = o1 + rng.integers(1, 100, F)
    faces = np.stack([base, (base + o1) % V, (base + o2) % V], 1).astype(np.uint32)
    # Sparse regressor: each joint averages 12 of its own vertices.
    rows, cols, vals = [], [], []
    for j in range(NUM_JOINTS):
        ids = np.nonzero(owner == j)[0][:12]
        rows += [j] * len(ids)
        cols += list(ids)
        vals += [1.0 / len(ids)] * len(ids)
    jreg = sp.csc_matrix((vals, (rows, cols)), shape=(NUM_JOINTS, V))
    w = np.zeros((V, NUM_JOINTS))
    w[np.arange(V), owner] = rng.uniform(0.5, 1.0, V)
    par = np.asarray(PARENTS)[owner]
    has_par = par >= 0
    w[np.nonzero(has_par)[0], par[has_par]] += rng.uniform(0.0, 0.5, has_par.sum())
    w /= w.sum(1, keepdims=True)
    kintree = np.stack([np.asarray(PARENTS, np.int64), np.arange(NUM_JOINTS)]).astype(np.uint32)
    kintree[0, 0] = 4294967295  # SMAL's root has parent id 2**32 - 1
    return {
        "v_template": v, "f": faces, "weights": w, "J_regressor": jreg,
        "shapedirs": rng.normal(scale=0.01, size=(V, 3, S)), "posedirs": rng.normal(scale=0.002, size=(V, 3, P)),
        "kintree_table": kintree, "J": np.asarray(jreg @ v), "bs_style": "lbs", "bs_type": "lrotmin",
    }


def write_pickle(path, arrays: dict, protocol: int = 2, transform=None) -> None:
    """Pickle ``arrays`` in SMAL's style (chumpy objects for the dense model arrays) with a fake chumpy module that is
    registered only while pickling."""
    mods = _fake_chumpy()
    saved = {k: sys.modules.get(k) for k in mods}
    sys.modules.update(mods)
    try:
        d = dict(arrays)
        for k in ("v_template", "shapedirs", "posedirs", "J"):
            if k in d:
                d[k] = _ch(mods, d[k])
        if "weights" in d:
            d["weights"] = _select(mods, d["weights"])
        if transform is not None:
            d = transform(d)
        with open(path, "wb") as fh:
            pickle.dump(d, fh, protocol=protocol)
    finally:
        for k, m in saved.items():
            if m is None:
                sys.modules.pop(k, None)
            else:
                sys.modules[k] = m
    assert "chumpy" not in sys.modules


# ---- an independent SMAL evaluation, in SMAL's frame ------------------------------------------------------------
def _rodrigues(aa: np.ndarray) -> np.ndarray:
    out = np.empty(aa.shape[:-1] + (3, 3))
    for idx in np.ndindex(aa.shape[:-1]):
        r = aa[idx]
        t = np.linalg.norm(r)
        if t < 1e-12:
            out[idx] = np.eye(3)
            continue
        k = r / t
        kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        out[idx] = np.eye(3) + np.sin(t) * kx + (1 - np.cos(t)) * kx @ kx
    return out


def smal_reference(arr: dict, beta: np.ndarray, rots: np.ndarray, trans: np.ndarray) -> np.ndarray:
    """SMAL's forward pass (as in SMPL/SMAL's own code): shape, joints, pose blend shapes, 4×4 chain, LBS, trans."""
    v_shaped = arr["v_template"] + arr["shapedirs"].reshape(-1, S).dot(beta).reshape(V, 3)
    jreg = arr["J_regressor"].toarray()
    J = jreg @ v_shaped
    feat = (rots[1:] - np.eye(3)).ravel()
    v_posed = v_shaped + arr["posedirs"].reshape(-1, P).dot(feat).reshape(V, 3)
    G = np.zeros((NUM_JOINTS, 4, 4))
    for i in range(NUM_JOINTS):
        local = np.eye(4)
        local[:3, :3] = rots[i]
        local[:3, 3] = J[i] if PARENTS[i] < 0 else J[i] - J[PARENTS[i]]
        G[i] = local if PARENTS[i] < 0 else G[PARENTS[i]] @ local
    A = G.copy()
    for i in range(NUM_JOINTS):
        A[i, :3, 3] -= G[i, :3, :3] @ J[i]
    T = np.einsum("vj,jab->vab", arr["weights"], A)
    hom = np.concatenate([v_posed, np.ones((V, 1))], 1)
    return np.einsum("vab,vb->va", T, hom)[:, :3] + trans


@pytest.fixture(scope="module")
def synthetic():
    return make_synthetic_smal()


@pytest.fixture(scope="module")
def smal_file(tmp_path_factory, synthetic):
    path = tmp_path_factory.mktemp("smal") / "smal_CVPR2017.pkl"
    write_pickle(path, synthetic)
    return path


@pytest.fixture(scope="module")
def loaded(smal_file):
    return load_smal_pickle(smal_file)


def test_loads_without_chumpy(loaded, smal_file):
    assert "chumpy" not in sys.modules
    with open(smal_file, "rb") as fh:  # the file really needs chumpy for plain pickle
        with pytest.raises(ModuleNotFoundError):
            pickle.load(fh, encoding="latin1")
    assert loaded.num_vertices == V and loaded.faces.shape == (F, 3) and loaded.num_shapes == S
    assert loaded.posedirs is not None and loaded.posedirs.shape == (V, 3, P)


def test_vertices_match_direct_evaluation(loaded, synthetic):
    rng = np.random.default_rng(1)
    C = SMAL_TO_KIRIN
    for _ in range(2):
        beta = rng.normal(size=S)
        aa = rng.normal(scale=0.4, size=(NUM_JOINTS, 3))
        trans = rng.normal(size=3)
        rots = _rodrigues(aa)
        ref = smal_reference(synthetic, beta, rots, trans) @ C.T          # SMAL frame, then frame-converted
        verts, _ = loaded.pose(C @ rots @ C.T, beta, C @ trans)
        scale = np.abs(ref).max()
        assert np.abs(verts - ref).max() < 1e-9 * scale


def test_zero_pose_is_rotated_template(loaded, synthetic):
    verts, joints = loaded.pose(None, None)
    assert np.allclose(verts, synthetic["v_template"] @ SMAL_TO_KIRIN.T, atol=1e-12)
    # Kirin's frame: the animal faces −Y, its left (LLeg1) is +X, Z up.
    assert joints[JOINT_INDEX["Mouth"], 1] < joints[JOINT_INDEX["Tail1"], 1]
    assert joints[JOINT_INDEX["LLeg1"], 0] > joints[JOINT_INDEX["RLeg1"], 0]
    assert joints[JOINT_INDEX["Head"], 2] > joints[JOINT_INDEX["LFoot"], 2]


def test_frame_constant_is_a_rotation():
    C = SMAL_TO_KIRIN
    assert np.allclose(C @ C.T, np.eye(3)) and np.isclose(np.linalg.det(C), 1.0)
    assert np.allclose(C @ [1, 0, 0], [0, -1, 0])   # SMAL forward +X → Kirin forward −Y
    assert np.allclose(C @ [0, 1, 0], [1, 0, 0])    # SMAL left +Y → Kirin left +X
    assert np.allclose(C @ [0, 0, 1], [0, 0, 1])    # up stays +Z


def test_posedirs_conversion_alone(loaded, synthetic):
    """The pose-blend-shape offset of the converted model equals C · (SMAL's offset) for the conjugated rotations."""
    rng = np.random.default_rng(5)
    rots = _rodrigues(rng.normal(scale=0.5, size=(NUM_JOINTS, 3)))
    C = SMAL_TO_KIRIN
    off_smal = synthetic["posedirs"].reshape(-1, P).dot((rots[1:] - np.eye(3)).ravel()).reshape(V, 3)
    feat = (C @ rots[1:] @ C.T - np.eye(3)).ravel()
    off_kirin = np.einsum("vcp,p->vc", loaded.posedirs, feat)
    assert np.allclose(off_kirin, off_smal @ C.T, atol=1e-12)


def test_parents_and_regressor(loaded, synthetic):
    assert np.allclose(loaded.J_regressor, synthetic["J_regressor"].toarray())
    joints = loaded.rest_joints()
    assert np.allclose(joints, np.asarray(synthetic["J"]) @ SMAL_TO_KIRIN.T)


def test_protocol0_and_plain_arrays(tmp_path, synthetic):
    path = tmp_path / "p0.pkl"
    write_pickle(path, _small(synthetic), protocol=0)
    m = load_smal_pickle(path)
    assert np.allclose(m.v_template, synthetic["v_template"] @ SMAL_TO_KIRIN.T)
    plain = tmp_path / "plain.pkl"  # a chumpy-free conversion (like SMALify's smal_CVPR2017_np.pkl)
    with open(plain, "wb") as fh:
        pickle.dump(dict(synthetic), fh, protocol=4)
    m2 = load_smal_pickle(plain)
    assert np.allclose(m2.weights, m.weights) and m2.posedirs is not None and m.posedirs is None


def test_family_presets_and_save(tmp_path, smal_file):
    data = tmp_path / "smal_CVPR2017_data.pkl"
    means = np.random.default_rng(2).normal(size=(5, S))
    with open(data, "wb") as fh:
        pickle.dump({"cluster_means": [m for m in means], "cluster_cov": np.zeros((5, S, S))}, fh, protocol=2)
    out = convert_smal_pickle(smal_file, tmp_path / "smal.npz", data_path=data)
    m = load_body_model(out)
    assert sorted(m.presets) == sorted(["cats", "dogs", "horses", "cows", "hippos"])
    assert np.allclose(m.presets["dogs"], means[1], atol=1e-6)
    assert m.posedirs is not None and "nose" in m.keypoints
    with pytest.raises(KirinError, match="already exists"):
        convert_smal_pickle(smal_file, out)


# ---- bad input ----------------------------------------------------------------------------------------------------
def _one_sentence(msg: str) -> None:
    assert msg and "\n" not in msg and msg.rstrip().endswith(".") and "Traceback" not in msg


def test_not_a_pickle(tmp_path):
    p = tmp_path / "smal_CVPR2017.pkl"
    p.write_bytes(b"this is not a pickle at all")
    with pytest.raises(KirinError, match="not a readable SMAL model pickle") as e:
        load_smal_pickle(p)
    _one_sentence(str(e.value))
    empty = tmp_path / "empty.pkl"
    empty.write_bytes(b"")
    with pytest.raises(KirinError, match="empty"):
        load_smal_pickle(empty)


def test_truncated_pickle(tmp_path, smal_file):
    p = tmp_path / "cut.pkl"
    p.write_bytes(smal_file.read_bytes()[:100_000])
    with pytest.raises(KirinError, match="not a readable") as e:
        load_smal_pickle(p)
    _one_sentence(str(e.value))


def test_missing_file(tmp_path):
    with pytest.raises(KirinError, match="does not exist"):
        load_smal_pickle(tmp_path / "nope.pkl")


def test_pickle_that_is_not_smal(tmp_path):
    p = tmp_path / "other.pkl"
    with open(p, "wb") as fh:
        pickle.dump({"v_template": np.zeros((4, 3)), "hello": 1}, fh)
    with pytest.raises(KirinError, match="not a SMAL model: it lacks f, weights, J_regressor") as e:
        load_smal_pickle(p)
    _one_sentence(str(e.value))
    lst = tmp_path / "list.pkl"
    with open(lst, "wb") as fh:
        pickle.dump([1, 2, 3], fh)
    with pytest.raises(KirinError, match="holds a list"):
        load_smal_pickle(lst)


def test_foreign_classes_are_refused(tmp_path):
    p = tmp_path / "evil.pkl"
    with open(p, "wb") as fh:
        pickle.dump({"v_template": types.SimpleNamespace(a=1)}, fh)
    with pytest.raises(KirinError, match="types.SimpleNamespace") as e:
        load_smal_pickle(p)
    _one_sentence(str(e.value))


def _small(synthetic) -> dict:
    """The synthetic model without its (large, optional) pose blend shapes, for quick bad-input files."""
    return {k: v for k, v in synthetic.items() if k != "posedirs"}


def test_wrong_joint_count(tmp_path, synthetic):
    bad = _small(synthetic)
    bad["kintree_table"] = synthetic["kintree_table"][:, :33]
    p = tmp_path / "j33.pkl"
    write_pickle(p, bad)
    with pytest.raises(KirinError, match="33 joints; Kirin needs SMAL's 35") as e:
        load_smal_pickle(p)
    _one_sentence(str(e.value))
    bad2 = _small(synthetic)
    bad2["weights"] = synthetic["weights"][:, :24]
    p2 = tmp_path / "w24.pkl"
    write_pickle(p2, bad2)
    with pytest.raises(KirinError, match="24 joints"):
        load_smal_pickle(p2)


def test_wrong_hierarchy(tmp_path, synthetic):
    bad = _small(synthetic)
    kt = synthetic["kintree_table"].copy()
    kt[0, 7] = 3
    bad["kintree_table"] = kt
    p = tmp_path / "tree.pkl"
    write_pickle(p, bad)
    with pytest.raises(KirinError, match="kinematic tree differs"):
        load_smal_pickle(p)


def test_wrong_frame_is_refused(tmp_path, synthetic):
    bad = _small(synthetic)
    bad["v_template"] = synthetic["v_template"] @ SMAL_TO_KIRIN.T  # already in Kirin's frame: wrong for SMAL
    bad["J"] = np.asarray(synthetic["J_regressor"] @ bad["v_template"])
    p = tmp_path / "frame.pkl"
    write_pickle(p, bad)
    with pytest.raises(KirinError, match="canonical frame"):
        load_smal_pickle(p)
    assert load_smal_pickle(p, check_frame=False).num_vertices == V
