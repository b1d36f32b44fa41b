"""Reconstruction inputs for one video: what they are, the ``--video-dir`` folder layout, loading and validation.

Per video of T frames (the crop frames the per-frame estimator saw: square crops of the original video, centred on
the animal, all resized to one crop size W × H):

- ``betas (T, S)`` per-frame shape coefficients (S ≤ the body model's shape count; shorter vectors are zero-padded),
  ``poses`` per-frame local joint rotations as axis-angle ``(T, 35, 3)`` (SMAL/AniMer) or 6D ``(T, 35, 6)``
  (first two matrix columns), the root's rotation expressed in the crop camera's frame (OpenCV axes),
  ``cam_t (T, 3)`` the weak-perspective camera translation E_t of the paper's crop camera
  (:mod:`.camera`: K = diag(1000, 1000, 1)).
- ``keypoints (T, K, 3)``: x, y in crop pixels (origin top-left) and a confidence in [0, 1] (0 = not detected), in
  the order of a named keypoint set (:mod:`.keypoints`: ``ap10k`` 17, ``animer26`` 26, ``kirin16`` 16).
- ``masks (T, H, W)`` bool instance masks in crop pixels (optional; without them visibility is 1 on the canvas and the
  silhouette IoU is not computed).
- ``tracks``: ``points (N, T, 3)`` + ``visibility (N, T)`` from a 3D point tracker in the first frame's camera frame
  (optional ``points_2d (N, T, 2)`` original-frame pixels, optional ``camera_rotations (T, 3, 3)`` world-from-camera),
  the tracker queried at :func:`kirin_core.recon.translation.tracker_queries` (the paper's 10×10 grid of the first
  frame, plus points inside the animal's mask where the grid leaves fewer than 4 on it) or more densely,
- ``crop_boxes (T, 4)`` x0, y0, w, h of each crop in original-frame pixels; ``focal (f_x, f_y)`` and ``principal
  (c_x, c_y)`` of the original camera (default: the frame centre), ``frame_size (W0, H0)``.

Folder layout (``kirin recon --video-dir DIR``)::

    DIR/meta.json        {"format": "kirin-recon-video", "version": 1, "fps": 20, "keypoint_set": "ap10k",
                          "frame_size": [W0, H0], "focal": [fx, fy], "principal": [cx, cy] (optional),
                          "category": "dog", "captions": [...], "name": "..."}   (category/captions/name optional)
    DIR/init.npz         betas (T, S), poses (T, 35, 3 | 6), cam_t (T, 3)          (AniMer's per-frame output)
    DIR/keypoints.npy    (T, K, 3)
    DIR/masks/           T PNGs named by frame number (000000.png …; any integer stem), or DIR/masks.npy (T, H, W)
    DIR/tracks.npz       points (N, T, 3), visibility (N, T), optional points_2d, camera_rotations
    DIR/crop_boxes.npy   (T, 4)

Bad input is one KirinError sentence: wrong keypoint count for the set, NaN/inf anywhere, masks of another
resolution or count, missing frames (a mask or estimate missing for some frame), tracks of another length.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..body.rotations import axis_angle_to_matrix, sixd_to_matrix
from ..body.skeleton import NUM_JOINTS
from ..errors import KirinError
from ..fileio import load_npz
from .keypoints import get_set

FORMAT_NAME = "kirin-recon-video"
FORMAT_VERSION = 1


@dataclass
class VideoInputs:
    betas: np.ndarray
    poses: np.ndarray                          # (T, 35, 3, 3) after validation
    cam_t: np.ndarray
    keypoints: np.ndarray
    keypoint_set: str = "ap10k"
    masks: np.ndarray | None = None
    crop_size: tuple[int, int] | None = None   # (W, H); from the masks when None
    tracks: np.ndarray | None = None
    track_visibility: np.ndarray | None = None
    tracks_2d: np.ndarray | None = None
    camera_rotations: np.ndarray | None = None
    crop_boxes: np.ndarray | None = None
    focal: tuple[float, float] = (1000.0, 1000.0)
    principal: tuple[float, float] | None = None
    frame_size: tuple[int, int] | None = None
    fps: float = 20.0
    category: str = ""
    captions: list[str] = field(default_factory=list)
    name: str = ""

    @property
    def num_frames(self) -> int:
        return int(self.poses.shape[0])


def _finite(name: str, a: np.ndarray, where: str) -> None:
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))[0]
        raise KirinError(f"{where}: the {name} contain NaN or infinite values (first at frame {int(bad[0])}); "
                         f"mark undetected keypoints with confidence 0 instead.")


def poses_to_matrices(poses: np.ndarray, where: str = "the video") -> np.ndarray:
    """(T, 35, 3) axis-angle, (T, 35, 6) 6D, (T, 105)/(T, 210) flat, or (T, 35, 3, 3) → (T, 35, 3, 3)."""
    p = np.asarray(poses, dtype=np.float64)
    if p.ndim == 2 and p.shape[1] in (NUM_JOINTS * 3, NUM_JOINTS * 6):
        p = p.reshape(p.shape[0], NUM_JOINTS, -1)
    if p.ndim == 4 and p.shape[1:] == (NUM_JOINTS, 3, 3):
        return p
    if p.ndim != 3 or p.shape[1] != NUM_JOINTS or p.shape[2] not in (3, 6):
        raise KirinError(f"{where}: poses have shape {p.shape}; Kirin needs (frames, {NUM_JOINTS}, 3) axis-angle or "
                         f"(frames, {NUM_JOINTS}, 6) 6D rotations on SMAL's {NUM_JOINTS} joints.")
    return axis_angle_to_matrix(p) if p.shape[2] == 3 else sixd_to_matrix(p)


def validate(inp: VideoInputs, num_shapes: int, where: str = "the video") -> VideoInputs:
    """Check shapes, counts and values; convert poses to matrices and masks to bool. Returns ``inp``."""
    _finite("poses", np.asarray(inp.poses, np.float64), where)
    inp.poses = poses_to_matrices(inp.poses, where)
    T = inp.poses.shape[0]
    if T < 1:
        raise KirinError(f"{where} has no frames.")
    b = np.asarray(inp.betas, np.float64)
    if b.ndim == 1:
        b = np.broadcast_to(b, (T, b.size)).copy()
    if b.ndim != 2 or b.shape[0] != T:
        raise KirinError(f"{where}: betas have shape {b.shape} for {T} frames of poses; every frame needs an estimate "
                         f"(frames missing?).")
    if b.shape[1] > num_shapes:
        raise KirinError(f"{where}: the betas have {b.shape[1]} coefficients but the body model has {num_shapes}; "
                         f"use the body model the estimator used (--model).")
    _finite("betas", b, where)
    inp.betas = np.pad(b, ((0, 0), (0, num_shapes - b.shape[1])))
    E = np.asarray(inp.cam_t, np.float64)
    if E.shape != (T, 3):
        raise KirinError(f"{where}: camera translations have shape {E.shape}; {T} frames need ({T}, 3).")
    _finite("camera translations", E, where)
    if np.any(E[:, 2] <= 0):
        raise KirinError(f"{where}: a camera translation puts the animal behind the camera (E_z ≤ 0 at frame "
                         f"{int(np.argmax(E[:, 2] <= 0))}).")
    inp.cam_t = E
    names = [n for n, _ in get_set(inp.keypoint_set)]
    k = np.asarray(inp.keypoints, np.float64)
    if k.ndim != 3 or k.shape[2] != 3:
        raise KirinError(f"{where}: keypoints have shape {k.shape}; Kirin needs (frames, keypoints, 3) = x, y, "
                         f"confidence.")
    if k.shape[1] != len(names):
        raise KirinError(f"{where}: the keypoints have {k.shape[1]} joints per frame but the {inp.keypoint_set!r} set "
                         f"has {len(names)}; name the right keypoint_set in meta.json.")
    if k.shape[0] != T:
        raise KirinError(f"{where}: keypoints cover {k.shape[0]} frames but the estimates cover {T}; frames are "
                         f"missing.")
    _finite("keypoints", k, where)
    if np.any(k[..., 2] < 0) or np.any(k[..., 2] > 1.0 + 1e-6):
        raise KirinError(f"{where}: keypoint confidences must lie in [0, 1].")
    inp.keypoints = k
    if inp.masks is not None:
        m = np.asarray(inp.masks)
        if m.ndim != 3 or m.shape[0] != T:
            raise KirinError(f"{where}: there are {m.shape[0] if m.ndim == 3 else '?'} masks for {T} frames; frames "
                             f"are missing.")
        size = (m.shape[2], m.shape[1])
        if inp.crop_size is not None and tuple(inp.crop_size) != size:
            raise KirinError(f"{where}: the masks are {size[0]}×{size[1]} but the crops are "
                             f"{inp.crop_size[0]}×{inp.crop_size[1]}; masks must be at the crop resolution.")
        inp.masks = m.astype(bool)
        inp.crop_size = size
    if inp.crop_size is None:
        raise KirinError(f"{where}: the crop size is unknown; give masks or crop_size.")
    if inp.tracks is not None:
        p = np.asarray(inp.tracks, np.float64)
        if p.ndim != 3 or p.shape[1:] != (T, 3) and p.shape[1] != T:
            raise KirinError(f"{where}: tracked points have shape {p.shape}; {T} frames need (N, {T}, 3).")
        if p.shape[1:] != (T, 3):
            raise KirinError(f"{where}: tracked points have shape {p.shape}; {T} frames need (N, {T}, 3).")
        vis = np.ones(p.shape[:2], bool) if inp.track_visibility is None else np.asarray(inp.track_visibility, bool)
        if vis.shape != p.shape[:2]:
            raise KirinError(f"{where}: track visibility has shape {vis.shape}; it must be {p.shape[:2]}.")
        finite = np.all(np.isfinite(p), axis=-1)          # a NaN sample: not visible, gap-filled later
        inp.tracks, inp.track_visibility = np.where(finite[..., None], p, np.nan), vis & finite
        if inp.tracks_2d is not None and np.asarray(inp.tracks_2d).shape != p.shape[:2] + (2,):
            raise KirinError(f"{where}: points_2d must have shape {p.shape[:2] + (2,)}.")
        if inp.crop_boxes is None:
            raise KirinError(f"{where}: tracked points need the crop boxes (crop_boxes.npy) to be related to the crops.")
    if inp.camera_rotations is not None and np.asarray(inp.camera_rotations).shape != (T, 3, 3):
        raise KirinError(f"{where}: camera_rotations must have shape ({T}, 3, 3).")
    if inp.crop_boxes is not None:
        cb = np.asarray(inp.crop_boxes, np.float64)
        if cb.shape != (T, 4):
            raise KirinError(f"{where}: crop boxes have shape {cb.shape}; {T} frames need ({T}, 4) = x0, y0, w, h.")
        _finite("crop boxes", cb, where)
        if np.any(cb[:, 2:] <= 0):
            raise KirinError(f"{where}: a crop box has zero or negative size.")
        inp.crop_boxes = cb
    if inp.fps <= 0 or not np.isfinite(inp.fps):
        raise KirinError(f"{where}: fps must be positive.")
    return inp


def _load_array(p: Path, what: str) -> np.ndarray:
    """An ``.npy`` array, or one KirinError sentence (a pickle, random bytes, a folder of that name)."""
    if p.is_dir():
        raise KirinError(f"{p} is a folder, not the {what} array (.npy).")
    try:
        return np.load(p, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        why = "it holds pickled objects" if "pickle" in str(exc) else "it is not a .npy array or is truncated"
        raise KirinError(f"{p} is not a readable {what} array ({why}).") from None


def _load_masks(d: Path, T: int) -> np.ndarray | None:
    if (d / "masks.npy").exists():
        return _load_array(d / "masks.npy", "mask")
    mdir = d / "masks"
    if not mdir.is_dir():
        return None
    from PIL import Image
    files = {}
    for f in mdir.iterdir():
        if f.suffix.lower() == ".png":
            try:
                files[int(f.stem)] = f
            except ValueError:
                raise KirinError(f"{f} is not named by a frame number (e.g. 000000.png).") from None
    frames = sorted(files)
    missing = sorted(set(range(frames[0] if frames else 0, (frames[0] if frames else 0) + T)) - set(frames))
    if missing or len(frames) != T:
        raise KirinError(f"{mdir} has {len(frames)} mask PNGs for {T} frames"
                         + (f"; frame {missing[0]} is missing." if missing else "."))
    out = []
    shape = None
    for i in frames:
        try:
            with Image.open(files[i]) as im:
                if im.format != "PNG":
                    raise KirinError(f"{files[i]} is a {im.format} image, not a PNG; masks must be PNG files.")
                a = np.asarray(im.convert("L")) > 127
        except KirinError:
            raise
        except (OSError, ValueError, SyntaxError) as exc:     # PIL.UnidentifiedImageError is an OSError
            kind = "a folder" if files[i].is_dir() else "not a readable PNG image"
            raise KirinError(f"The mask {files[i]} is {kind} ({type(exc).__name__}).") from None
        if shape is not None and a.shape != shape:
            raise KirinError(f"{files[i]} is {a.shape[1]}×{a.shape[0]}, the other masks {shape[1]}×{shape[0]}.")
        shape = a.shape
        out.append(a)
    return np.stack(out)


def load_video_dir(path: str | os.PathLike, num_shapes: int) -> VideoInputs:
    """Read and validate a ``--video-dir`` folder (layout in the module docstring)."""
    d = Path(path)
    if d.is_file():
        raise KirinError(f"{d} is a file; --video-dir takes a folder (see kirin_core.recon.inputs for the layout).")
    if not d.is_dir():
        raise KirinError(f"The video folder {d} does not exist.")
    try:
        meta = json.loads((d / "meta.json").read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise KirinError(f"{d} has no meta.json (see kirin_core.recon.inputs for the folder layout).") from None
    except ValueError as exc:
        raise KirinError(f"{d / 'meta.json'} is not valid JSON ({exc}).") from None
    if meta.get("format") != FORMAT_NAME or meta.get("version") != FORMAT_VERSION:
        raise KirinError(f"{d / 'meta.json'} is not a {FORMAT_NAME} version {FORMAT_VERSION} description.")
    init = load_npz(d / "init.npz", "per-frame estimate")
    for key in ("betas", "poses", "cam_t"):
        if key not in init:
            raise KirinError(f"{d / 'init.npz'} lacks {key!r} (it needs betas, poses, cam_t).")
    if not (d / "keypoints.npy").exists():
        raise KirinError(f"{d} has no keypoints.npy.")
    kp = _load_array(d / "keypoints.npy", "keypoint")
    T = int(np.asarray(init["poses"]).shape[0])
    masks = _load_masks(d, T)
    tracks = load_npz(d / "tracks.npz", "tracks") if (d / "tracks.npz").is_file() else {}
    boxes = _load_array(d / "crop_boxes.npy", "crop box") if (d / "crop_boxes.npy").exists() else None
    fs = meta.get("frame_size")
    inp = VideoInputs(
        betas=init["betas"], poses=init["poses"], cam_t=init["cam_t"], keypoints=kp,
        keypoint_set=str(meta.get("keypoint_set", "ap10k")), masks=masks,
        crop_size=tuple(meta["crop_size"]) if meta.get("crop_size") else None,
        tracks=tracks.get("points"), track_visibility=tracks.get("visibility"), tracks_2d=tracks.get("points_2d"),
        camera_rotations=tracks.get("camera_rotations"), crop_boxes=boxes,
        focal=tuple(float(x) for x in meta.get("focal", (1000.0, 1000.0))),
        principal=tuple(float(x) for x in meta["principal"]) if meta.get("principal") else None,
        frame_size=tuple(int(x) for x in fs) if fs else None, fps=float(meta.get("fps", 20.0)),
        category=str(meta.get("category", "")), captions=[str(c) for c in meta.get("captions", [])],
        name=str(meta.get("name", d.name)))
    return validate(inp, num_shapes, where=str(d))


def save_video_dir(inp: VideoInputs, path: str | os.PathLike) -> Path:
    """Write inputs in the ``--video-dir`` layout (used by the synthetic benchmark and the tests)."""
    from ..body.rotations import matrix_to_axis_angle
    from PIL import Image
    d = Path(path)
    d.mkdir(parents=True, exist_ok=True)
    meta = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "fps": inp.fps, "keypoint_set": inp.keypoint_set,
            "focal": list(inp.focal), "category": inp.category, "captions": list(inp.captions), "name": inp.name}
    if inp.frame_size:
        meta["frame_size"] = list(inp.frame_size)
    if inp.principal:
        meta["principal"] = list(inp.principal)
    if inp.crop_size:
        meta["crop_size"] = list(inp.crop_size)
    (d / "meta.json").write_text(json.dumps(meta), encoding="utf-8")
    np.savez(d / "init.npz", betas=inp.betas, poses=matrix_to_axis_angle(inp.poses), cam_t=inp.cam_t)
    np.save(d / "keypoints.npy", inp.keypoints)
    if inp.masks is not None:
        (d / "masks").mkdir(exist_ok=True)
        for i, m in enumerate(inp.masks):
            Image.fromarray((m * 255).astype(np.uint8)).save(d / "masks" / f"{i:06d}.png")
    if inp.tracks is not None:
        extra = {}
        if inp.tracks_2d is not None:
            extra["points_2d"] = inp.tracks_2d
        if inp.camera_rotations is not None:
            extra["camera_rotations"] = inp.camera_rotations
        np.savez(d / "tracks.npz", points=inp.tracks, visibility=inp.track_visibility, **extra)
    if inp.crop_boxes is not None:
        np.save(d / "crop_boxes.npy", inp.crop_boxes)
    return d
