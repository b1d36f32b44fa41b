"""kirin data render: the software renderer makes non-blank GIFs and contact sheets."""
import numpy as np
import pytest
from PIL import Image

from kirin_core.body.model import load_default_model
from kirin_core.cli import main
from kirin_core.motion import picture as pic
from kirin_core.motion.clip import MotionClip


def _clip(frames=12):
    m = load_default_model()
    beta = m.preset("dog")
    c = MotionClip.rest(m.rest_joints(beta), num_frames=frames, fps=20.0, beta=beta, name="test", category="dog",
                        captions=["a dog stands", "the dog stands still"])
    c.root_translation[:, 1] = -np.linspace(0, 0.5, frames)
    return c


@pytest.mark.parametrize("mode", ["mesh", "skeleton"])
def test_contact_sheet_not_blank(tmp_path, mode):
    out = pic.contact_sheet(_clip(), tmp_path / "s.png", n=3, tile=(96, 72), mode=mode)
    a = np.asarray(Image.open(out).convert("RGB")).astype(float)
    assert a.shape == (72 + 18, 3 * 96, 3)
    tile = a[:72, :96]
    # the animal (or skeleton) differs strongly from the sky/ground colours somewhere in the tile
    assert (np.abs(tile - np.array(pic._GROUND)).sum(-1) > 120).mean() > 0.005
    assert tile.std() > 10


def test_gif_frames_and_cli(tmp_path):
    c = _clip()
    p = tmp_path / "c.npz"
    c.save(p)
    assert main(["data", "render", str(p), "--out", str(tmp_path / "c.gif"), "--size", "80x60", "--fps", "10"]) == 0
    im = Image.open(tmp_path / "c.gif")
    assert im.n_frames == 6
    # an existing output is not overwritten silently
    assert main(["data", "render", str(p), "--out", str(tmp_path / "c.gif"), "--size", "80x60"]) == 2
    assert main(["data", "render", str(p), "--out", str(tmp_path / "c.txt")]) == 2
