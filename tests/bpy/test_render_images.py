"""kirin data images renders non-blank 224×224 PNGs (Cycles CPU, few samples)."""
import numpy as np
from PIL import Image

from kirin_core.data import images


def test_render_two_images(tmp_path):
    from kirin_addon import render_images
    specs = [images.plan_image("dog", 0, seed=3), images.plan_image("cat", 0, seed=3)]
    paths = render_images.render_plan(specs, tmp_path, samples=2, progress=False)
    for p in paths:
        a = np.asarray(Image.open(p).convert("RGB")).astype(float)
        assert a.shape == (224, 224, 3)
        assert a.std() > 5          # not a flat background
    assert images.image_paths(tmp_path, "dog") == [paths[0]]
