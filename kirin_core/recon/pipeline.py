"""One video → one motion clip: visibility weights, refinement, global translation, world frame, clip.

World frame of the clip (DESIGN.md §2: Z up, ground z = 0): the refined root rotation lives in the crop camera; it is
taken to the video camera by the inverse of the crop's aim rotation (the turn from the optical axis to the ray
through the crop-box centre), to the tracker's world by the tracker's camera rotations (smoothed; identity when
none are given: a static camera), and to Kirin's world by the rotation taking "up" to +Z and the animal's mean
heading over its first half second to −Y. "Up" is the normal of a plane fitted (RANSAC) to the ground tracks at the
first frame when at least 6 are inliers, else the animal's median body-up direction. The root path
(:func:`~.translation.root_path`: the tracked body points less their anchored vertices' offsets from the root,
scaled; ``translation=PAPER_TRANSLATION`` for the paper's plain mean and head-to-tail scale; which tracks were the
body and how they were chosen — the paper's 10×10 grid or denser queries, eroded mask or not, fewer than
:data:`~.translation.MIN_BODY_POINTS` — is in ``report["translation"]`` and, where it is not the paper's path, in
``report["warnings"]``) is put in that frame,
starting at the origin; the clip is stood on the ground (the 5th percentile of the
per-frame lowest paw height is z = 0).
"""
from __future__ import annotations

import time

import numpy as np

from ..body.kinematics import forward_kinematics
from ..body.rotations import matrix_to_6d, rotation_between, sixd_to_matrix
from ..errors import KirinError
from ..motion.clip import MotionClip
from .inputs import VideoInputs
from .refine import BodyPoints, RefineConfig, RefineResult, refine
from .translation import TranslationConfig, gaussian_smooth, root_path, tracker_translation


def keypoint_weights(keypoints: np.ndarray, masks: np.ndarray | None, size: tuple[int, int]) -> np.ndarray:
    """w_t = confidence × visibility; visibility = the mask sampled at the detected keypoint (1 without masks),
    0 for keypoints off the canvas."""
    W, H = size
    x, y = keypoints[..., 0], keypoints[..., 1]
    on = (x >= 0) & (x < W) & (y >= 0) & (y < H)
    vis = on.astype(np.float64)
    if masks is not None:
        xi = np.clip(np.floor(x).astype(np.int64), 0, W - 1)
        yi = np.clip(np.floor(y).astype(np.int64), 0, H - 1)
        t = np.broadcast_to(np.arange(len(keypoints))[:, None], x.shape)
        vis = vis * masks[t, yi, xi]
    return keypoints[..., 2] * vis


def _ransac_plane(p: np.ndarray, rng: np.random.Generator, tol: float) -> tuple[np.ndarray | None, int]:
    best, best_n = None, 0
    for _ in range(100):
        a, b, c = p[rng.choice(len(p), 3, replace=False)]
        n = np.cross(b - a, c - a)
        if np.linalg.norm(n) < 1e-12:
            continue
        n /= np.linalg.norm(n)
        k = int((np.abs((p - a) @ n) < tol).sum())
        if k > best_n:
            best, best_n = n, k
    return best, best_n


def _smooth_rotations(R: np.ndarray, sigma: float) -> np.ndarray:
    return sixd_to_matrix(gaussian_smooth(matrix_to_6d(R), sigma))


def _principal(inp: VideoInputs) -> tuple[float, float]:
    if inp.principal:
        return float(inp.principal[0]), float(inp.principal[1])
    if inp.frame_size:
        return 0.5 * inp.frame_size[0], 0.5 * inp.frame_size[1]
    raise KirinError("Crop boxes and tracks need the frame size or the principal point (meta.json).")


def reconstruct(inp: VideoInputs, model, config: RefineConfig | None = None, progress=None,
                translation: TranslationConfig | None = None, refined: RefineResult | None = None
                ) -> tuple[MotionClip, dict]:
    """Refine and place one (validated) video; returns the clip and a report (timings, losses, translation info).
    ``translation`` picks the root-path method (default: Kirin's anchored points and model-depth scale;
    :data:`~.translation.PAPER_TRANSLATION` is the paper's points' mean and head-to-tail scale); ``refined`` (a
    previous call's ``report["_refined"]`` for the same video) skips the refinement, to place it another way."""
    t0 = time.perf_counter()
    T = inp.num_frames
    points = BodyPoints(model, inp.keypoint_set)
    size = tuple(inp.crop_size)
    w = keypoint_weights(inp.keypoints, inp.masks, size)
    if not np.any(w > 0):
        raise KirinError(f"{inp.name or 'The video'} has no keypoint with a positive confidence inside its mask, so "
                         f"there is nothing to refine against.")
    res = refined or refine(points, inp.poses, inp.betas, inp.cam_t, inp.keypoints[..., :2], w, size, config,
                            progress, masks=inp.masks,
                            box_sides=None if inp.crop_boxes is None else np.asarray(inp.crop_boxes)[:, 2])
    rest = points.rest_joints(res.beta)
    report = {"frames": T, "refine_seconds": res.seconds, "iterations": res.iterations, "loss": res.loss,
              "loss_terms": res.loss_terms, "warnings": []}

    # ---- orientation: crop camera → video camera → tracker world ----
    R_track = np.broadcast_to(np.eye(3), (T, 3, 3)).copy()        # crop camera → tracker world, per frame
    R_aim = R_track.copy()
    if inp.crop_boxes is not None:
        cx, cy = _principal(inp)
        c = inp.crop_boxes[:, :2] + 0.5 * inp.crop_boxes[:, 2:]
        rays = np.concatenate([(c[:, :1] - cx) / inp.focal[0], (c[:, 1:] - cy) / inp.focal[1], np.ones((T, 1))], 1)
        R_aim = rotation_between(rays, np.broadcast_to([0.0, 0.0, 1.0], rays.shape))
        R_track = np.swapaxes(R_aim, -1, -2)
    if inp.camera_rotations is not None:
        R_track = _smooth_rotations(np.asarray(inp.camera_rotations, np.float64), 0.1 * inp.fps) @ R_track
    R_root = R_track @ res.rotmats[:, 0]

    # ---- translation in tracker world ----
    tcfg = translation or TranslationConfig()
    trans = None
    if inp.tracks is not None and inp.masks is not None:
        t_tr, info = tracker_translation(inp.tracks, inp.track_visibility, inp.masks[0], inp.crop_boxes[0],
                                         inp.focal, _principal(inp), inp.fps, inp.tracks_2d, tcfg.smooth_seconds,
                                         tcfg.smoother, frame_size=inp.frame_size)
        if t_tr is not None:
            cam0 = np.asarray((inp.cam_t if res.cam_t is None else res.cam_t)[0], np.float64)
            trans = root_path(t_tr, info, model, res.rotmats, res.beta, cam0, size, inp.crop_boxes[0], inp.focal,
                              R_aim[0], R_track, inp.fps, tcfg)
            for key in ("few_body_points", "selection_note", "queries_note", "scale_fallback", "anchor_fallback"):
                if key in info:
                    report["warnings"].append(info[key])
    else:
        info = {"fallback": "no tracked points (tracks.npz) or masks were given, so the clip has no global translation"}
    if "fallback" in info:
        report["warnings"].append(info["fallback"])
    report["translation"] = {k: v for k, v in info.items()
                             if k not in ("depths0", "body_points", "body_tracks", "body_uv0_crop")}

    # ---- up and heading → Kirin world ----
    up = None
    if inp.tracks is not None and info.get("ground_points", 0) >= 6:
        vis0 = inp.track_visibility[:, 0]
        body = set(info.get("body_points", []))
        cand = np.array([i for i in np.flatnonzero(vis0) if i not in body])
        if len(cand) >= 6:
            p = inp.tracks[cand, 0]
            n, k = _ransac_plane(p, np.random.default_rng(0), tol=0.02 * float(np.median(p[:, 2])))
            if n is not None and k >= 6 and k >= 0.5 * len(cand):
                up = n
    body_up = np.median(R_root @ np.array([0.0, 0.0, 1.0]), axis=0)
    if up is None:
        up = body_up
        report["up"] = "body"
    else:
        up = up if up @ body_up > 0 else -up
        report["up"] = "ground plane"
    R_up = rotation_between(up, np.array([0.0, 0.0, 1.0]))
    fwd = (R_up @ R_root[: max(1, int(round(0.5 * inp.fps)))] @ np.array([0.0, -1.0, 0.0])).mean(0)
    yaw = np.arctan2(fwd[1], fwd[0]) if np.linalg.norm(fwd[:2]) > 1e-9 else -np.pi / 2
    a = -np.pi / 2 - yaw
    R_yaw = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    R_align = R_yaw @ R_up
    rot = res.rotmats.copy()
    rot[:, 0] = R_align @ R_root
    root_tr = np.zeros((T, 3)) if trans is None else (trans - trans[:1]) @ R_align.T
    root_tr[:, :2] -= rest[0, :2]
    # stand on the ground: the lowest paw keypoints
    bank = points.bank_numpy(rot, res.beta)
    kp_names = list(model.keypoints)
    paws = [35 + kp_names.index(n) for n in kp_names if n.endswith("_paw")]
    low = (bank[:, paws, 2] if paws else forward_kinematics(rot, rest)[1][..., 2]).min(1) + root_tr[:, 2]
    root_tr[:, 2] -= np.percentile(low, 5)
    clip = MotionClip.from_matrices(inp.fps, rot, root_tr, rest, beta=res.beta, captions=inp.captions,
                                    category=inp.category, source="recon", name=inp.name)
    report["seconds"] = time.perf_counter() - t0
    report["seconds_per_frame"] = report["seconds"] / T
    report["_refined"] = res
    return clip, report
