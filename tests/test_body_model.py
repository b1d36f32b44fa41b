"""The body-model .npz format: round trip, and one clear sentence for every bad file."""
from __future__ import annotations

import argparse

import numpy as np
import pytest

from kirin_core.body.info import cli_info, describe
from kirin_core.body.model import FORMAT_VERSION, BodyModel, body_length, load_body_model, validate
from kirin_core.cli import main as kirin_main
from kirin_core.errors import KirinError


def one_sentence(err: pytest.ExceptionInfo) -> str:
    msg = str(err.value)
    assert msg and "\n" not in msg and msg.rstrip().endswith(".") and "Traceback" not in msg
    return msg


def write_arrays(path, arrays) -> None:
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def test_round_trip(tmp_path, toy_model):
    path = toy_model.save(tmp_path / "toy.npz")
    m = load_body_model(path)
    assert np.array_equal(m.v_template, toy_model.v_template)
    assert np.array_equal(m.faces, toy_model.faces)
    assert np.allclose(m.weights, toy_model.weights, atol=1e-7)
    assert np.allclose(m.J_regressor, toy_model.J_regressor, atol=1e-7)
    assert np.allclose(m.shapedirs, toy_model.shapedirs, atol=1e-7)
    assert m.shape_names == toy_model.shape_names
    assert sorted(m.presets) == sorted(toy_model.presets)
    for k in toy_model.presets:
        assert np.allclose(m.presets[k], toy_model.presets[k], atol=1e-7)
    assert list(m.keypoints) == list(toy_model.keypoints)
    for k in toy_model.keypoints:
        assert np.array_equal(m.keypoints[k], toy_model.keypoints[k])
    assert (m.name, m.source, m.licence) == (toy_model.name, toy_model.source, toy_model.licence)
    assert m.posedirs is None
    # the loaded model poses like the original
    rots = np.broadcast_to(np.eye(3), (35, 3, 3)).copy()
    rots[9] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    a, _ = m.pose(rots, "horse")
    b, _ = toy_model.pose(rots, "horse")
    assert np.allclose(a, b, atol=1e-5)


def test_round_trip_with_posedirs(tmp_path, toy_model):
    toy_model.posedirs = np.random.default_rng(0).normal(scale=1e-3, size=(toy_model.num_vertices, 3, 34 * 9))
    m = load_body_model(toy_model.save(tmp_path / "pd.npz"))
    assert m.posedirs is not None and np.allclose(m.posedirs, toy_model.posedirs, atol=1e-7)


def test_no_silent_overwrite(tmp_path, toy_model):
    path = toy_model.save(tmp_path / "toy.npz")
    before = path.read_bytes()
    with pytest.raises(KirinError, match="already exists") as e:
        toy_model.save(path)
    one_sentence(e)
    assert path.read_bytes() == before
    toy_model.name = "renamed"
    toy_model.save(path, overwrite=True)
    assert load_body_model(path).name == "renamed"
    assert [p.name for p in tmp_path.iterdir()] == ["toy.npz"]  # no temporary left behind


def test_truncated_file(tmp_path, toy_model):
    data = toy_model.save(tmp_path / "toy.npz").read_bytes()
    for cut in (10, len(data) // 2, len(data) - 30):
        p = tmp_path / f"cut{cut}.npz"
        p.write_bytes(data[:cut])
        with pytest.raises(KirinError, match="truncated or corrupt") as e:
            load_body_model(p)
        one_sentence(e)


def test_not_an_npz(tmp_path):
    p = tmp_path / "model.npz"
    p.write_text("hello, I am a text file\n")
    with pytest.raises(KirinError, match="not a readable body-model file") as e:
        load_body_model(p)
    one_sentence(e)
    other = tmp_path / "other.npz"
    write_arrays(other, {"a": np.zeros(3)})
    with pytest.raises(KirinError, match="not a Kirin body-model file") as e:
        load_body_model(other)
    one_sentence(e)


def test_missing_file(tmp_path):
    with pytest.raises(KirinError, match="does not exist") as e:
        load_body_model(tmp_path / "missing.npz")
    one_sentence(e)


def test_unknown_version(tmp_path, toy_model):
    arrays = toy_model.to_arrays()
    arrays["version"] = np.array(FORMAT_VERSION + 1)
    p = tmp_path / "v2.npz"
    write_arrays(p, arrays)
    with pytest.raises(KirinError, match=f"version {FORMAT_VERSION + 1}; this Kirin reads version {FORMAT_VERSION}") \
            as e:
        load_body_model(p)
    one_sentence(e)


def test_garbled_version(tmp_path, toy_model):
    arrays = toy_model.to_arrays()
    arrays["version"] = np.array("one")
    p = tmp_path / "vx.npz"
    write_arrays(p, arrays)
    with pytest.raises(KirinError, match="unreadable format version") as e:
        load_body_model(p)
    one_sentence(e)


def test_wrong_joint_count(tmp_path, toy_model):
    arrays = toy_model.to_arrays()
    arrays["joint_names"] = arrays["joint_names"][:24]
    arrays["parents"] = arrays["parents"][:24]
    arrays["weights"] = arrays["weights"][:, :24]
    p = tmp_path / "j24.npz"
    write_arrays(p, arrays)
    with pytest.raises(KirinError, match="24 joints .*35 joints") as e:
        load_body_model(p)
    one_sentence(e)


def test_wrong_joint_names(tmp_path, toy_model):
    arrays = toy_model.to_arrays()
    names = list(arrays["joint_names"])
    names[7], names[11] = names[11], names[7]
    arrays["joint_names"] = np.array(names)
    p = tmp_path / "names.npz"
    write_arrays(p, arrays)
    with pytest.raises(KirinError, match="'RLeg1' where SMAL's order expects 'LLeg1'") as e:
        load_body_model(p)
    one_sentence(e)


def test_missing_field_and_bad_shapes(tmp_path, toy_model):
    arrays = toy_model.to_arrays()
    del arrays["J_regressor"]
    p = tmp_path / "nojr.npz"
    write_arrays(p, arrays)
    with pytest.raises(KirinError, match="lacks the field\\(s\\) J_regressor") as e:
        load_body_model(p)
    one_sentence(e)
    arrays = toy_model.to_arrays()
    arrays["weights"] = arrays["weights"][:-1]
    p2 = tmp_path / "w.npz"
    write_arrays(p2, arrays)
    with pytest.raises(KirinError, match="weights must be") as e:
        load_body_model(p2)
    one_sentence(e)


def test_pickle_is_pointed_to_smal_loader(tmp_path):
    with pytest.raises(KirinError, match="load_smal_pickle"):
        load_body_model(tmp_path / "smal_CVPR2017.pkl")


def test_validate_catches_nan_and_faces(toy_model):
    toy_model.faces = toy_model.faces.copy()
    toy_model.faces[0, 0] = toy_model.num_vertices
    with pytest.raises(KirinError, match="faces index vertices outside"):
        validate(toy_model)
    bad = BodyModel(v_template=np.full((4, 3), np.nan), faces=np.zeros((0, 3), np.int64),
                    weights=np.full((4, 35), 1 / 35), J_regressor=np.full((35, 4), 0.25),
                    shapedirs=np.zeros((4, 3, 1)))
    with pytest.raises(KirinError, match="NaN"):
        validate(bad)


def test_presets_and_beta(toy_model):
    assert np.allclose(toy_model.preset("HORSE"), toy_model.presets["horse"])
    with pytest.raises(KirinError, match="Unknown shape preset 'unicorn'") as e:
        toy_model.preset("unicorn")
    one_sentence(e)
    assert toy_model.beta([1.0]).shape == (toy_model.num_shapes,)
    with pytest.raises(KirinError, match="this model has 4"):
        toy_model.beta(np.zeros(9))


def test_body_length(toy_model):
    length = float(body_length(toy_model.rest_joints()))
    assert 0.9 < length < 1.2


def test_info(tmp_path, toy_model, capsys):
    path = toy_model.save(tmp_path / "toy.npz")
    assert cli_info(argparse.Namespace(path=str(path))) == 0
    out = capsys.readouterr().out
    assert "vertices      1400" in out and "presets       4" in out and "body length" in out
    assert "keypoints     10" in out
    assert "toy quadruped" in describe(toy_model)
    # through the CLI: bad input is one line on stderr and exit code 2
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"garbage")
    assert kirin_main(["model", "info", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("kirin: ") and "\n" not in err and "not a readable body-model file" in err
    assert kirin_main(["model", "info", str(tmp_path / "none.npz")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert kirin_main(["model", "info", str(path)]) == 0


def test_info_on_smal_pickle(tmp_path, capsys):
    import test_smal as ts
    arrays = {k: v for k, v in ts.make_synthetic_smal().items() if k != "posedirs"}
    p = tmp_path / "smal_CVPR2017.pkl"
    ts.write_pickle(p, arrays)
    assert kirin_main(["model", "info", str(p)]) == 0
    out = capsys.readouterr().out
    assert "vertices      3889" in out and "faces         7774" in out and "41 directions" in out
    notpkl = tmp_path / "fake.pkl"
    notpkl.write_bytes(b"nope")
    assert kirin_main(["model", "info", str(notpkl)]) == 2
    assert "not a readable SMAL model pickle" in capsys.readouterr().err


def test_template_rest_joints_cached_per_file(tmp_path, toy_model, monkeypatch):
    """The cached rest joints are the file's, a fresh copy each call, and read again when the file changes."""
    from kirin_core.body import model as bm
    toy_model.save(tmp_path / "kirin_quadruped.npz")
    monkeypatch.setenv("KIRIN_MODELS", str(tmp_path))
    saved = load_body_model(tmp_path / "kirin_quadruped.npz")
    want = saved.rest_joints(None)
    got = bm.template_rest_joints(None)
    np.testing.assert_allclose(got, want)
    got[:] = 0.0                                           # the caller's copy, not the cache
    np.testing.assert_allclose(bm.template_rest_joints(None), want)
    name = next(iter(toy_model.presets))
    np.testing.assert_allclose(bm.template_rest_joints(name), saved.rest_joints(name))
    toy_model.v_template = toy_model.v_template * 2.0        # a rebuilt template: another size, read again
    import os
    toy_model.save(tmp_path / "kirin_quadruped.npz", overwrite=True)
    st = (tmp_path / "kirin_quadruped.npz").stat()
    os.utime(tmp_path / "kirin_quadruped.npz", ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    np.testing.assert_allclose(bm.template_rest_joints(None), want * 2.0, atol=1e-6)
    monkeypatch.setenv("KIRIN_MODELS", str(tmp_path / "nowhere"))
    with pytest.raises(KirinError, match="missing"):
        bm.template_rest_joints(None)
