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
    b.apply_translation([3.0, 0, 0])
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
