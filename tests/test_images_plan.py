"""Reference-image plan: deterministic, varied, covering categories; image_paths layout."""
from kirin_core.data import images


def test_plan_deterministic_and_varied():
    a = images.plan_images(per_category=3, seed=7)
    b = images.plan_images(per_category=3, seed=7)
    assert a == b and len(a) == 3 * len(images.CATEGORIES)
    c = images.plan_images(per_category=3, seed=8)
    assert a != c
    assert len({round(s.azimuth) for s in a}) > 30
    assert {s.body for s in a} == {"template", "mesh"}
    assert all(s.species in images.MESHES[s.category] for s in a if s.body == "mesh")
    assert all(s.size == 224 for s in a)


def test_image_paths(tmp_path):
    spec = images.plan_image("horse", 0)
    p = tmp_path / spec.filename
    p.parent.mkdir(parents=True)
    p.write_bytes(b"")
    assert images.image_paths(tmp_path, "horse") == [p]
    assert images.image_paths(tmp_path, "cat") == []
    images.write_plan([spec], tmp_path / "plan.jsonl")
    assert (tmp_path / "plan.jsonl").read_text().count("\n") == 2
