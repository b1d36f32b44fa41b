"""Mesh loading and checking outside Blender: frames at the file boundary and one-sentence bad-input errors."""
import numpy as np
import pytest
import trimesh

from kirin_core.errors import KirinError
from kirin_core.rig.mesh_io import check_mesh, load_mesh, sample_surface, vertex_normals, weld


def test_glb_comes_in_z_up(tmp_path):
    box = trimesh.creation.box(extents=(1.0, 3.0, 2.0))       # glTF: tallest along Y
    path = tmp_path / "box.glb"
    box.export(str(path))
    m = load_mesh(path)
    ext = m.vertices.max(0) - m.vertices.min(0)
    np.testing.assert_allclose(ext, [1.0, 2.0, 3.0], atol=1e-6)  # Y-up height becomes Z
    assert m.parts == 1 and len(m.vertices) == 8                 # seams welded


def test_multi_part_meshes_are_merged(tmp_path):
    a = trimesh.creation.icosphere(2)
    b = trimesh.creation.icosphere(2)
    b.apply_translation([2.5, 0, 0])             # near each other (half a radius apart): one object in two parts
    path = tmp_path / "two.obj"
    (a + b).export(str(path))
    assert load_mesh(path).parts == 2


@pytest.mark.parametrize("verts,faces,msg", [
    (np.zeros((0, 3)), np.zeros((0, 3)), "no vertices"),
    (np.random.default_rng(0).normal(size=(50, 3)), np.zeros((0, 3)), "point cloud"),
    (np.array([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0], [0, 0, 1.0]]), np.array([[0, 1, 2], [0, 1, 3]]), "NaN"),
    (np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0.0]]), np.array([[0, 1, 2], [1, 2, 3]]), "zero-area"),
    (np.eye(3), np.array([[0, 1, 5]]), "missing vertices"),
])
def test_bad_meshes_get_one_sentence(verts, faces, msg):
    with pytest.raises(KirinError, match=msg):
        check_mesh(verts, faces, "the mesh")


def test_bad_files(tmp_path):
    with pytest.raises(KirinError, match="does not exist"):
        load_mesh(tmp_path / "none.glb")
    txt = tmp_path / "notes.txt"
    txt.write_text("hello")
    with pytest.raises(KirinError, match="not a mesh file"):
        load_mesh(txt)
    broken = tmp_path / "broken.glb"
    broken.write_bytes(b"glTF\x02\x00\x00\x00garbage")
    with pytest.raises(KirinError, match="could not be read"):
        load_mesh(broken)
    cloud = tmp_path / "cloud.ply"
    trimesh.PointCloud(np.random.default_rng(1).normal(size=(30, 3))).export(str(cloud))
    with pytest.raises(KirinError, match="no"):
        load_mesh(cloud)


def test_weld_normals_and_sampling():
    box = trimesh.creation.box()
    v = np.repeat(box.vertices, 2, axis=0)                      # every vertex duplicated
    f = box.faces * 2
    v2, f2 = weld(v, f)
    assert len(v2) == 8
    n = vertex_normals(v2, f2)
    assert np.all(np.einsum("vc,vc->v", n, v2) > 0)             # outward on a centred box
    pts = sample_surface(v2, f2, 500, seed=3)
    assert np.allclose(np.abs(pts).max(1), 0.5)                 # on the surface
    np.testing.assert_array_equal(pts, sample_surface(v2, f2, 500, seed=3))


# ---- bad input on real files: NaN/inf, parts far apart, no volume (issue 18) -----------------------------------------
def _quadruped():
    """A real four-legged mesh: the shipped template under the horse preset (skip while it is not built)."""
    from kirin_core.body.model import default_model_path, load_default_model
    if not default_model_path().exists():
        pytest.skip("template not built")
    model = load_default_model()
    return model.shaped_vertices("horse"), model.faces


def _write(mesh: trimesh.Trimesh, path, **kw):
    mesh.export(str(path), **kw)
    return path


@pytest.mark.filterwarnings("ignore::RuntimeWarning")    # (trimesh computing normals of the NaN faces it writes)
@pytest.mark.parametrize("ext,kw", [("obj", {}), ("ply", {}), ("ply", {"encoding": "ascii"}), ("stl", {}),
                                    ("stl", {"file_type": "stl_ascii"}), ("off", {}), ("glb", {}), ("gltf", {})])
def test_nan_and_infinite_vertices_are_refused_from_the_raw_file(tmp_path, ext, kw):
    from kirin_core.rig.mesh_io import check_file_finite, nonfinite_vertices
    box = trimesh.creation.box()
    good = _write(box, tmp_path / f"good.{ext}", **kw)
    assert nonfinite_vertices(good) == 0
    check_file_finite(good)
    v = box.vertices.copy()
    v[2, 0], v[5, 2] = np.nan, np.inf
    bad = _write(trimesh.Trimesh(v, box.faces, process=False), tmp_path / f"bad.{ext}", **kw)
    assert nonfinite_vertices(bad) >= 2
    with pytest.raises(KirinError, match=r"^bad\.\w+ has NaN or infinite vertex coordinates \(.*export it again\.$"):
        check_file_finite(bad)


def test_unparsable_obj_coordinates_count_as_bad(tmp_path):
    from kirin_core.rig.mesh_io import nonfinite_vertices
    p = tmp_path / "msvc.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1.#QNAN 1 0\nv 0 -1.#IND 1\nv 1 1 1 # a comment\nf 1 2 3\nf 1 2 4\n")
    assert nonfinite_vertices(p) == 2


def test_two_animals_far_apart_are_refused_near_ones_are_not(tmp_path):
    v, f = _quadruped()
    size = float(np.ptp(v, 0).max())
    for gap, refused in ((0.1, False), (0.3, False), (0.8, True), (3.0, True)):
        other = v + [0.0, size * (1.0 + gap), 0.0]
        path = _write(trimesh.Trimesh(np.concatenate([v, other]), np.concatenate([f, f + len(v)]), process=False),
                      tmp_path / f"two_{gap}.obj")
        if refused:
            with pytest.raises(KirinError, match=r"is 2 separate pieces lying far apart .*rig one animal per mesh"):
                load_mesh(path)
        else:
            assert load_mesh(path).parts == 2


def test_attached_or_stray_geometry(tmp_path):
    v, f = _quadruped()
    size = float(np.ptp(v, 0).max())
    zmin = float(v[:, 2].min())
    # a base plate under the hooves, far larger than the animal: one object (not far apart, not flat by vertices)
    plate = trimesh.creation.box((10 * size, 10 * size, 0.01 * size))
    pv = plate.vertices + [v[:, 0].mean(), v[:, 1].mean(), zmin - 0.005 * size]
    m = check_mesh(np.concatenate([v, pv]), np.concatenate([f, plate.faces + len(v)]), "on a plate")
    assert m.parts == 2
    # a small stray piece three sizes away is not part of the animal
    speck = trimesh.creation.icosphere(1, radius=0.01 * size)
    sv = speck.vertices + [0.0, 3 * size, 0.0]
    with pytest.raises(KirinError, match="far apart"):
        check_mesh(np.concatenate([v, sv]), np.concatenate([f, speck.faces + len(v)]), "with a speck")


def test_a_sheet_with_no_volume_is_refused(tmp_path):
    box = trimesh.creation.box((2.0, 1.0, 1.0))
    plane = trimesh.Trimesh(*trimesh.remesh.subdivide_to_size(
        np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0.0]]), np.array([[0, 1, 2], [0, 2, 3]]), 0.05),
        process=False)
    for name, mesh in (("plane.obj", plane), ("plane.glb", plane)):
        with pytest.raises(KirinError, match=r"is flat, a single sheet with no volume .*not a plane"):
            load_mesh(_write(mesh, tmp_path / name))
    # gently wavy (1 % of its length) is still a sheet; a closed box of the same outline is not
    w = plane.vertices.copy()
    w[:, 2] = 0.01 * np.sin(8 * w[:, 0])
    with pytest.raises(KirinError, match="single sheet"):
        load_mesh(_write(trimesh.Trimesh(w, plane.faces, process=False), tmp_path / "wavy.ply"))
    assert load_mesh(_write(box, tmp_path / "box.obj")).parts == 1


def test_the_shared_meshes_pass_the_shape_checks():
    import glob
    from pathlib import Path
    root = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "quaternius"
    files = sorted(glob.glob(str(root / "*.glb")))
    if not files:
        pytest.skip("shared meshes missing")
    for p in files:
        load_mesh(p)                       # no refusal: one animal each, with volume
