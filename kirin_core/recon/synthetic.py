"""Synthetic videos with known ground truth for the reconstruction benchmark (``kirin bench recon``).

A scene: a clip from the procedural synthesiser on the template (a species preset with a random shape offset, as large
relative to the animal as on a dog: :func:`shape_offset`), seen by
a video camera (960×540, f = 900 px) that dollies along beside the animal following its smoothed path, with a hand-
held shake (rotation and position jitter). From it, everything the real pipeline gets:

- **crops**: per frame a tight square box around the animal's projection (side = the longer bounding-box side), seen
  by the paper's crop camera (K = diag(1000, 1000, 1) over a 256² crop); the crop camera is the video camera turned to
  the box centre (``R_aim``), and the true E_t is the root's position in it with the depth rescaled to the fixed focal
  (equal to the true crop projection to first order); ground-truth 2D keypoints, silhouette masks (the rasteriser);
- **detections**: keypoints with 1.5 px noise, confidences in [0.5, 1], 5 % dropped (confidence 0, random place) and
  3 % outliers (25 px off, low confidence);
- **initial estimate**, erring the way a feed-forward estimator does: every frame's joint rotations perturbed
  independently (σ 0.04 rad root … 0.15 rad legs/tail) plus a slowly varying per-joint bias; per-frame shape β_t =
  β + a shared offset + independent noise; E_t with ~1 px and 0.5 % depth error;
- **tracks**: the tracker is queried at :func:`~.translation.tracker_queries` (the paper's 10 × 10 grid of the first
  video frame, plus a grid over the animal's mask when the 10 × 10 grid leaves fewer than 4 points on it;
  ``queries="grid"``: the plain grid, the paper's setup); query points on the animal follow the visible mesh vertex
  they hit, the others the ground point they hit (above the horizon: no track); visibility from vertex normals and 5 %
  random dropouts; expressed in the first camera's frame at an unknown scale (0.43), with 5 mm noise and a drift of
  0.3 m over the clip common to all points (the tracker's camera-pose error), plus the tracker's camera rotations.

Everything is seeded; :func:`make_scene` returns the :class:`VideoInputs` and a ``truth`` dict (the clip, shape,
crop-camera pose, keypoints, masks, world root path, and the video camera ``eye``/``R_cw``, the tracks' scale and
drift, ``track_queries``: how the queries were chosen, ``track_query``: each track's query index, the first 100 being
the 10 × 10 grid's — what a diagnosis of the translation needs).
"""
from __future__ import annotations

import numpy as np

from ..body.rotations import axis_angle_to_matrix, rotation_between
from ..body.skeleton import JOINT_NAMES
from .camera import FOCAL, project
from .inputs import VideoInputs
from .raster import rasterize
from .refine import BodyPoints
from .translation import gaussian_smooth, grid_queries, tracker_queries

FRAME = (960, 540)
VIDEO_FOCAL = 900.0
CROP = 256
TRACK_SCALE = 0.43
SHAPE_NOISE = 0.3            # σ of the random offset of every shape coefficient, for an animal of ≥ SHAPE_NOISE_LENGTH
SHAPE_NOISE_LENGTH = 0.7     # m of body length (jaw tip to tail base; a dog's is ~0.8 m, a fox's ~0.75, a cat's ~0.35)


def _look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """World-from-camera rotations (OpenCV: x right, y down, z forward) for (T, 3) eyes and targets, world Z up."""
    z = target - eye
    z /= np.linalg.norm(z, axis=-1, keepdims=True)
    x = np.cross(z, np.array([0.0, 0.0, 1.0]))
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def _joint_sigma() -> np.ndarray:
    s = np.full(len(JOINT_NAMES), 0.08)
    for j, n in enumerate(JOINT_NAMES):
        if n == "root":
            s[j] = 0.04
        elif "Leg" in n or "Foot" in n:
            s[j] = 0.15
        elif n.startswith("Tail"):
            s[j] = 0.15
        elif n.startswith("spine") or n == "pelvis0":
            s[j] = 0.05
    return s


def shape_offset(model, beta0: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """The scene's shape: ``beta0`` (a preset) plus the offset ``SHAPE_NOISE · noise`` (noise ~ N(0, 1) per shape
    coefficient), scaled by ``min(1, body length / SHAPE_NOISE_LENGTH)``.

    The template's shape space is linear with directions in metres, the same on every species (0.3 on the first
    species component moves the shoulders by 7 cm and the body length by 18 cm, on a horse or on a cat). The
    absolute offset Kirin used first, a plausible individual variation on a dog (body length changed by 16 % in the
    median of 200 draws, at most 66 %), changed a cat's by 36 % (at most 140 %), a rabbit's by 40 % (204 %), and
    left 15 cat, 27 rabbit and 30 racoon shapes of the 200 with the shoulders or hips not above the paws —
    ``make_scene(2, category="cat")``'s stood with its shoulders 2 cm under the ground and its head 6 cm under it,
    which the synthesiser rightly refuses to walk. Scaled, a small animal varies about as much relative to its size
    as a dog does (cat, rabbit, racoon: 17–19 % median, none of the 200 fallen); animals of at least
    ``SHAPE_NOISE_LENGTH`` (dogs, foxes and larger) get exactly the offset as before. Should an offset still leave a
    leg not standing (a top joint not above its paw), it is halved until the legs stand."""
    from ..body.legs import LEG_CHAIN_INDEX
    from ..body.model import body_length
    beta0 = np.asarray(beta0, np.float64)
    f = min(1.0, float(body_length(model.rest_joints(beta0))) / SHAPE_NOISE_LENGTH)
    off = f * SHAPE_NOISE * np.asarray(noise, np.float64)
    for _ in range(8):
        rest = model.rest_joints(beta0 + off)
        if np.all(rest[LEG_CHAIN_INDEX[:, 0], 2] > rest[LEG_CHAIN_INDEX[:, 3], 2]):
            break
        off = 0.5 * off
    return beta0 + off


def make_scene(seed: int = 0, seconds: float = 5.0, category: str = "dog", model=None, keypoint_set: str = "ap10k",
               program=None, queries: str = "kirin", beta: np.ndarray | None = None, swaps: float = 0.0,
               init_noise: float = 1.0) -> tuple[VideoInputs, dict]:
    """A synthetic video and its truth (module docstring). ``queries``: ``"kirin"`` (the tracker queried at
    :func:`~.translation.tracker_queries`) or ``"grid"`` (the paper's plain 10 × 10 grid); ``beta``: the animal's
    shape instead of the preset with :func:`shape_offset` (the random draws are the same either way, so the rest of
    the scene is too); ``swaps``: the fraction of frames whose detections have the left and right labels of the fore
    or of the hind legs exchanged (a side-on detector's typical confusion; own random stream, ``truth["swapped"]``
    (T, 2) says which); ``init_noise`` scales the initial estimate's joint-rotation errors (the same draws)."""
    from ..body.model import load_default_model
    from ..data.synth import Segment, synthesize
    from ..errors import KirinError
    if queries not in ("kirin", "grid"):
        raise KirinError(f"Unknown tracker queries {queries!r}; use 'kirin' or 'grid'.")
    model = model or load_default_model()
    rng = np.random.default_rng([seed, 11])
    noise = rng.normal(0, 1.0, model.num_shapes)
    beta = shape_offset(model, model.preset(category), noise) if beta is None else np.asarray(beta, np.float64)
    rest = model.rest_joints(beta)
    if program is None:
        half = seconds / 2
        program = [Segment("walk", half, speed=0.6, turn=float(rng.uniform(-40, 40))),
                   Segment("trot", seconds - half, speed=0.4, turn=float(rng.choice([-1, 1]) * rng.uniform(30, 70)))]
    clip = synthesize(program, rest, category=category, seed=int(rng.integers(1 << 30)), beta=beta).clip
    T = clip.num_frames
    R_world = clip.rotation_matrices()
    verts, joints = model.pose(R_world, beta, clip.root_translation)
    root = joints[:, 0]
    bl = float(np.linalg.norm(rest[32] - rest[25]))

    # ---- video camera: a dolly beside the smoothed path, with shake ----
    target = gaussian_smooth(root, 1.0 * clip.fps)
    target[:, 2] = root[:, 2].mean()
    heading0 = root[min(T - 1, 10)] - root[0]
    heading0[2] = 0
    heading0 = heading0 / max(np.linalg.norm(heading0), 1e-9) if np.linalg.norm(heading0) > 1e-6 else np.array([0, -1.0, 0])
    side = np.cross(np.array([0.0, 0.0, 1.0]), heading0)
    dist = 6.0 * bl
    eye = target + dist * side + np.array([0.0, 0.0, 0.35 * bl])
    eye = eye + gaussian_smooth(rng.normal(0, 0.01, (T, 3)), 1.0)          # hand-held position jitter
    R_wc = _look_at(eye, target)
    shake = gaussian_smooth(rng.normal(0, np.deg2rad(0.6), (T, 3)), 1.5)   # rotation shake
    R_wc = R_wc @ axis_angle_to_matrix(shake)
    R_cw = np.swapaxes(R_wc, -1, -2)
    cx, cy = FRAME[0] / 2, FRAME[1] / 2

    def to_video(p):  # (T, N, 3) world → camera
        return np.einsum("tab,tnb->tna", R_cw, p - eye[:, None])

    vc = to_video(verts)
    uv = VIDEO_FOCAL * vc[..., :2] / vc[..., 2:3] + np.array([cx, cy])
    lo, hi = uv.min(1), uv.max(1)
    centre = 0.5 * (lo + hi)
    side_px = (hi - lo).max(1)
    boxes = np.concatenate([centre - side_px[:, None] / 2, side_px[:, None], side_px[:, None]], 1)

    # ---- crop camera (the paper's): aimed at the box centre, focal 1000 over the crop ----
    rays = np.concatenate([(centre - [cx, cy]) / VIDEO_FOCAL, np.ones((T, 1))], 1)
    R_aim = rotation_between(rays, np.broadcast_to([0.0, 0.0, 1.0], rays.shape))
    R_cc = R_aim @ R_cw
    R_cam = R_world.copy()
    R_cam[:, 0] = R_cc @ R_world[:, 0]
    tau = np.einsum("tab,tb->ta", R_cc, root - eye)
    k = FOCAL / (VIDEO_FOCAL * CROP / side_px)
    E = np.stack([tau[:, 0], tau[:, 1], k * tau[:, 2]], 1) - rest[0]

    points = BodyPoints(model, keypoint_set)
    kp3_gt = points.numpy(R_cam, beta, E)
    kp2_gt = project(kp3_gt, (CROP, CROP))
    v_cam, _ = model.pose(R_cam, beta)
    v_cam = v_cam + E[:, None]
    uv_c = project(v_cam, (CROP, CROP))
    masks = np.stack([rasterize(uv_c[t], model.faces, (CROP, CROP)) for t in range(T)])

    # ---- detections ----
    K = kp2_gt.shape[1]
    det = kp2_gt + rng.normal(0, 1.5, kp2_gt.shape)
    conf = rng.uniform(0.5, 1.0, (T, K))
    drop = rng.random((T, K)) < 0.05
    det[drop] = rng.uniform(0, CROP, (int(drop.sum()), 2))
    conf[drop] = 0.0
    out = (~drop) & (rng.random((T, K)) < 0.03)
    det[out] += rng.normal(0, 25.0, (int(out.sum()), 2))
    conf[out] = rng.uniform(0.2, 0.5, int(out.sum()))
    keypoints = np.concatenate([det, conf[..., None]], -1)
    swapped = np.zeros((T, 2), bool)
    if swaps > 0:
        from .keypoints import leg_pairs
        rs = np.random.default_rng([seed, 13])
        pairs = leg_pairs(keypoint_set)
        for t in np.flatnonzero(rs.random(T) < swaps):
            k = int(rs.random() < 0.5)
            pr = pairs[("fore", "hind")[k]]
            keypoints[t, pr.ravel()] = keypoints[t, pr[:, ::-1].ravel()]
            swapped[t, k] = True

    # ---- initial estimate ----
    sig = _joint_sigma() * float(init_noise)
    t_axis = np.arange(T) / clip.fps
    bias = np.zeros((T, len(sig), 3))
    for _ in range(2):
        f = rng.uniform(0.1, 0.5, (1, len(sig), 3))
        ph = rng.uniform(0, 2 * np.pi, (1, len(sig), 3))
        bias += 0.35 * sig[None, :, None] * np.sin(2 * np.pi * f * t_axis[:, None, None] + ph)
    noise = rng.normal(0, 1, (T, len(sig), 3)) * sig[None, :, None] / np.sqrt(3) + bias
    R_init = R_cam @ axis_angle_to_matrix(noise)
    betas = beta + rng.normal(0, 0.15, model.num_shapes) + rng.normal(0, 0.3, (T, model.num_shapes))
    E_init = E.copy()
    E_init[:, :2] += rng.normal(0, 1.0, (T, 2)) * E[:, 2:3] / FOCAL
    E_init[:, 2] *= 1 + rng.normal(0, 0.005, T)

    # ---- tracks: queried on the 10×10 grid of the first video frame (and the mask's box where it misses) ----
    if queries == "grid":
        grid, q_info = grid_queries(*FRAME), {"queries": "grid"}
    else:
        grid, q_info = tracker_queries(FRAME, masks[0], boxes[0])
    m0, z0 = rasterize(uv[0], model.faces, FRAME, depth=vc[0, :, 2])
    tri_n = np.cross(verts[:, model.faces[:, 1]] - verts[:, model.faces[:, 0]],
                     verts[:, model.faces[:, 2]] - verts[:, model.faces[:, 0]])
    vn = np.zeros_like(verts)
    for c in range(3):
        np.add.at(vn, (slice(None), model.faces[:, c]), tri_n)
    tracks, vis, is_body, query = [], [], [], []
    for qi, g in enumerate(grid):
        x, y = int(g[0]), int(g[1])
        if m0[y, x]:
            near = np.linalg.norm(uv[0] - g, axis=1) < 6.0
            front = near & (vc[0, :, 2] < z0[y, x] + 0.03 * bl)
            if not front.any():
                continue
            cand = np.flatnonzero(front)
            v = cand[np.argmin(np.linalg.norm(uv[0, cand] - g, axis=1))]
            p = verts[:, v]
            facing = np.einsum("tc,tc->t", vn[:, v], eye - p) > 0
            tracks.append(p)
            vis.append(facing)
            is_body.append(True)
            query.append(qi)
        else:
            ray = R_wc[0] @ np.array([(g[0] - cx) / VIDEO_FOCAL, (g[1] - cy) / VIDEO_FOCAL, 1.0])
            if ray[2] >= -1e-3:
                continue
            p = eye[0] + ray * (-eye[0, 2] / ray[2])
            pc = np.einsum("tab,tb->ta", R_cw, p - eye)
            u2 = VIDEO_FOCAL * pc[:, :2] / np.maximum(pc[:, 2:3], 1e-6) + [cx, cy]
            onscreen = (pc[:, 2] > 0) & np.all((u2 >= 0) & (u2 < FRAME), axis=1)
            tracks.append(np.broadcast_to(p, (T, 3)))
            vis.append(onscreen)
            is_body.append(False)
            query.append(qi)
    tracks = np.stack(tracks)
    vis = np.stack(vis) & (rng.random((len(tracks), T)) < 0.95)
    vis[:, 0] = np.stack([True] * len(tracks))
    drift_dir = rng.normal(size=3)
    drift = 0.3 * drift_dir / np.linalg.norm(drift_dir) * (np.arange(T) / max(T - 1, 1))[:, None]
    tr_world = np.einsum("ab,ntb->nta", R_cw[0], tracks - eye[0])
    tr_obs = TRACK_SCALE * (tr_world + drift[None] + rng.normal(0, 0.005, tr_world.shape))
    noise_rot = axis_angle_to_matrix(gaussian_smooth(rng.normal(0, np.deg2rad(0.3), (T, 3)), 1.0))
    cam_rot = (R_cw[0] @ R_wc) @ noise_rot            # tracker's world-from-camera rotations

    inputs = VideoInputs(betas=betas, poses=R_init, cam_t=E_init, keypoints=keypoints, keypoint_set=keypoint_set,
                         masks=masks, crop_size=(CROP, CROP), tracks=tr_obs, track_visibility=vis,
                         camera_rotations=cam_rot, crop_boxes=boxes, focal=(VIDEO_FOCAL, VIDEO_FOCAL),
                         principal=(cx, cy), frame_size=FRAME, fps=clip.fps, category=category,
                         name=f"synthetic-{category}-{seed}")
    truth = {"clip": clip, "beta": beta, "rotmats_cam": R_cam, "cam_t": E, "kp2d": kp2_gt, "kp3d": kp3_gt,
             "masks": masks, "root": root, "joints_world": joints, "body_length": bl,
             "track_is_body": np.array(is_body), "eye": eye, "R_cw": R_cw, "track_scale": TRACK_SCALE,
             "track_drift": drift, "track_queries": q_info, "track_query": np.array(query),
             "swapped": swapped}
    return inputs, truth
