"""The tiny input files of the bad-input corpus (issue 20), made once per session into one folder.

Every file is a few bytes to a few kilobytes: random bytes, text where a binary is expected, truncated archives,
folders where files are expected, a dataset whose index lacks a field, a video folder with a mask that is not a PNG,
meshes without faces or with NaN coordinates, jobs files. The corpus only reads them (a test checks the folder is
unchanged)."""
from __future__ import annotations

import io
import json
import os
import zipfile
from pathlib import Path

import numpy as np

JOBS_GOOD_MOTION = "walk.npz"


def _clip(path: Path) -> None:
    """A valid 6-frame clip on the procedural toy skeleton (no shipped files needed)."""
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from kirin_core.motion.clip import MotionClip
    from kirin_core.motion.walk_cycle import walk_cycle
    from toy_model import make_toy_model
    m = make_toy_model()
    j = m.rest_joints(None)
    r, t = walk_cycle(j, 1.0, 6)
    MotionClip.from_matrices(6, r, t, j, name="walk").save(path)


def make_inputs(d: Path) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(20)
    rand = rng.integers(0, 256, 4096, dtype=np.uint8).tobytes()
    (d / "rand.bin").write_bytes(rand)
    (d / "rand.npz").write_bytes(rand)
    (d / "rand.pkl").write_bytes(b"\x80\x04" + rand[:200])
    (d / "rand.png").write_bytes(rand[:512])
    (d / "rand.pt").write_bytes(rand[:512])
    (d / "rand.onnx").write_bytes(rand[:512])
    (d / "rand.glb").write_bytes(rand[:512])
    (d / "empty.npz").write_bytes(b"")
    (d / "empty.txt").write_bytes(b"")
    (d / "text.npz").write_text("hello, I am a text file\n")
    (d / "text.json").write_text("{not json at all\n")
    (d / "latin1.jsonl").write_bytes('{"id": "caf\xe9"}\n'.encode("latin-1"))
    np.savez(d / "other.npz", a=np.zeros(3))
    buf = io.BytesIO()
    np.savez(buf, v_template=np.zeros((10, 3)), faces=np.zeros((2, 3), np.int64))
    (d / "truncated.npz").write_bytes(buf.getvalue()[:300])
    with zipfile.ZipFile(d / "pickled.npz", "w") as z:           # an .npz whose array holds Python objects
        b = io.BytesIO()
        np.save(b, np.array([{"a": 1}], dtype=object), allow_pickle=True)
        z.writestr("a.npy", b.getvalue())
    for name in ("folder", "folder.npz", "folder.glb", "folder.png", "folder.onnx", "folder.pt", "folder.jsonl",
                 "folder.obj", "folder.json", "folder.bvh"):
        (d / name).mkdir(exist_ok=True)
    (d / "a_file").write_text("a file, not a folder\n")
    _clip(d / JOBS_GOOD_MOTION)
    (d / "jobs_ok.jsonl").write_text(json.dumps({"id": "ok", "preset": "dog", "motions": [str(d / JOBS_GOOD_MOTION)]})
                                     + "\n")
    (d / "walk.txt").write_text("not a motion\n")
    (d / "bad.bvh").write_text("HIERARCHY\nROOT Hips\n{\n")
    (d / "existing.npz").write_bytes(b"someone's file")
    # meshes
    (d / "not_a_mesh.obj").write_text("this is not a mesh\nf 9 9 9\n")
    (d / "no_faces.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    (d / "nan.obj").write_text("v 0 0 0\nv nan 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 2 4\nf 2 3 4\n")
    (d / "cube.obj").write_text("".join(f"v {x} {y} {z}\n" for x in (0, 1) for y in (0, 1) for z in (0, 1))
                                + "f 1 2 4 3\nf 5 7 8 6\nf 1 5 6 2\nf 3 4 8 7\nf 1 3 7 5\nf 2 6 8 4\n")
    (d / "mesh.txt").write_text("v 0 0 0\n")
    (d / "empty.glb").write_bytes(b"")
    # datasets (kirin data check / stats)
    for name, lines in {"ds_nofile": [{"id": "a", "seconds": 1.0}],
                        "ds_list": [[1, 2, 3]],
                        "ds_missingclip": [{"id": "a", "file": "clips/a.npz", "seconds": 1.0}],
                        "ds_randclip": [{"id": "a", "file": "rand.npz", "seconds": 1.0}]}.items():
        (d / name).mkdir(exist_ok=True)
        (d / name / "index.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    (d / "ds_randclip" / "rand.npz").write_bytes(rand)
    (d / "ds_badjson").mkdir(exist_ok=True)
    (d / "ds_badjson" / "index.jsonl").write_text('{"id": "a", "file": \n')
    (d / "ds_empty").mkdir(exist_ok=True)
    # recon video folders
    def video(name, meta=None, masks=None, keypoints=True):
        v = d / name
        v.mkdir(exist_ok=True)
        if meta is not False:
            (v / "meta.json").write_text(meta if isinstance(meta, str) else json.dumps(
                meta or {"format": "kirin-recon-video", "version": 1, "fps": 20, "frame_size": [64, 64]}))
        np.savez(v / "init.npz", betas=np.zeros((1, 4)), poses=np.zeros((1, 35, 3)), cam_t=np.zeros((1, 3)))
        if keypoints is True:
            np.save(v / "keypoints.npy", np.zeros((1, 17, 3)))
        elif keypoints is not None:
            (v / "keypoints.npy").write_bytes(keypoints)
        if masks == "notpng":
            (v / "masks").mkdir(exist_ok=True)
            (v / "masks" / "000000.png").write_bytes(rand[:300])
        elif masks == "jpeg":
            from PIL import Image
            (v / "masks").mkdir(exist_ok=True)
            Image.new("L", (8, 8)).save(v / "masks" / "000000.png", format="JPEG")
        elif masks == "npy_rand":
            (v / "masks.npy").write_bytes(rand[:300])
        return v
    video("vid_nometa", meta=False)
    video("vid_badmeta", meta="{not json")
    video("vid_wrongformat", meta={"format": "something-else", "version": 1})
    video("vid_notpng", masks="notpng")
    video("vid_jpeg", masks="jpeg")
    video("vid_masks_rand", masks="npy_rand")
    video("vid_kp_rand", keypoints=rand[:100])
    video("vid_ok")
    (d / "videos_missing.txt").write_text(str(d / "no_such_video") + "\n")
    (d / "captions.json").write_text(json.dumps({"vid_ok": ["a dog walks"]}))
    # a crafted checkpoint: unpickling it would call os.system (it must never run)
    (d / "evil.pt").write_bytes(_evil_pickle(d / "PWNED"))
    (d / "evil.pkl").write_bytes(_evil_pickle(d / "PWNED"))
    return d


def _evil_pickle(marker: Path) -> bytes:
    import pickle

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))
    return pickle.dumps({"model": Evil()})
