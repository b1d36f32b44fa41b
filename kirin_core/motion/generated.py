"""Decoding generated features into a skeleton motion: the skeleton the features imply (:func:`rest_from_features`),
the clip (:func:`decode_features`), and the run-time decoding ``kirin generate`` writes (:func:`generated_clip`:
decoded, carrying where :func:`generated_contacts` says a paw is planted and where :func:`generated_paws` puts the
paws, foot-locked with them unless asked not to be).

Generated features are the denoiser's output (:mod:`kirin_core.diffusion.sampler`), laid out as
:mod:`kirin_core.motion.features` describes, at :data:`FPS`. Nothing here depends on how they were sampled, so this
module imports nothing from :mod:`kirin_core.diffusion`. Why each setting has its value: ``models/MODEL_CARD.md``,
"Sampler and decoding settings: why".
"""
from __future__ import annotations

import numpy as np

from ..body.kinematics import forward_kinematics
from ..body.model import template_rest_joints
from ..body.rotations import sixd_to_matrix
from ..body.skeleton import FOOT_JOINTS, JOINT_INDEX, NUM_JOINTS, PARENTS
from .clip import MotionClip
from .features import DEFAULT_CONTACT_HEIGHT, SLICES, decode, foot_contacts, heading_yaw, rot_z
from .footlock import SLIDE_LOW, SWING_CLEARANCE, lock_carried

FPS = 20.0                # the frame rate of generated features (the denoiser's training data)
UP_FRACTION = 0.5         # frames that size the skeleton: root at least this fraction of its highest (not lying)
# Contacts of generated paws: the soft contact block above CONTACT_SURE, or above CONTACT_MAYBE while the paw moves
# over the ground at under CONTACT_STILL × the body's speed (at least 0.3 body lengths/s).
CONTACT_SURE, CONTACT_MAYBE, CONTACT_STILL = 0.5, 0.2, 0.8
# Body lengths above the paw's median planted height in the clip: no plant there (the dataset's own contact height).
CONTACT_HIGH = DEFAULT_CONTACT_HEIGHT


def rest_from_features(features: np.ndarray, template_rest: np.ndarray) -> np.ndarray:
    """Rest joints with the bones the generated motion implies — each bone's offset in its parent's frame under the
    generated rotations, scaled to the median length the joint-position block gives it, over the frames where the
    root is at least UP_FRACTION of its highest (a lying animal's block stretches its legs) — the skeleton the model
    generated (so an image of a long-legged animal gives long legs; a real clip's features give back its own
    skeleton). The template supplies a bone the block leaves at zero length, and the size the skeleton stands at.

    Then each leg is sized to stand where the generated motion puts it: with the generated rotations, the median drop
    from the root to the paw over the frames where the leg stands (planted and straight) must equal the drop the
    generated joint positions show there, relative to the root; a left/right pair gets one size (the mean), within
    0.5–1.25× the block's bone lengths. (The joint-position block of a generated motion is not a rigid skeleton;
    decoded with its bone lengths the paws can reach into the floor. A real clip's features give a scale of 1.)"""
    f = np.asarray(features, np.float64)
    pos = np.concatenate([np.zeros((f.shape[0], 1, 3)), f[:, SLICES["joint_positions"]].reshape(f.shape[0], -1, 3)],
                         axis=1)                                                      # root-relative, root = 0
    tmpl = np.asarray(template_rest, np.float64)
    rest = np.zeros_like(tmpl)
    lengths, tl = [], []
    # each bone's rest offset as the generated rotations see it: in FK, p_j − p_parent = G_parent · offset_j, so
    # offset_j = G_parentᵀ (p_j − p_parent) on every frame of a real clip (the heading-frame joint-position block and
    # the heading-relative rotations); the per-component median over the frames of a generated one.
    glob, _ = forward_kinematics(sixd_to_matrix(f[:, SLICES["rotations_6d"]].reshape(len(f), NUM_JOINTS, 6)), tmpl)
    height = f[:, SLICES["root_height"].start]
    up = height >= UP_FRACTION * height.max()
    if up.sum() < 3:
        up = np.ones(len(f), bool)
    for j, p in enumerate(PARENTS):
        if p < 0:
            continue
        offset = np.median(np.einsum("tba,tb->ta", glob[up, p], pos[up, j] - pos[up, p]), axis=0)
        length = float(np.median(np.linalg.norm(pos[up, j] - pos[up, p], axis=-1)))
        n = float(np.linalg.norm(offset))
        lengths.append(length)
        tl.append(float(np.linalg.norm(tmpl[j] - tmpl[p])))
        rest[j] = rest[p] + (offset / n * length if n > 1e-9 else tmpl[j] - tmpl[p])
    feet = [JOINT_INDEX[n] for n in FOOT_JOINTS]
    fk = decode(f, rest, FPS).joint_positions()
    fk = fk - fk[:, :1]
    contact = f[:, SLICES["foot_contacts"]] > 0.5
    ratio = []
    for i, foot in enumerate(feet):
        chain = [foot, PARENTS[foot], PARENTS[PARENTS[foot]]]   # paw and the two joints above it
        top = PARENTS[chain[-1]]                                 # the leg's top (shoulder / hip) stays in place
        below = -(fk[:, foot, 2] - fk[:, top, 2])                # FK drop of the paw below the leg's top, per frame
        # the frames that size a leg: where it stands — planted frames among its straightest quarter (that quarter
        # alone when fewer than 3 are planted); a jump's tucked or a sitting animal's folded legs would make noise
        straight = below >= np.quantile(below, 0.75)
        use = straight & contact[:, i] if (straight & contact[:, i]).sum() >= 3 else straight
        # per frame: the generated paw's drop below the leg's top (the top as FK puts it) against FK's own drop,
        # then the medians (a difference of two medians is not the median difference where the pose changes)
        drop_gen = float(np.median(fk[use, top, 2] - pos[use, foot, 2]))
        down = float(np.median(below[use]))
        ratio.append(drop_gen / down if down > 1e-6 and drop_gen > 0 else np.nan)
    for pair in ((0, 1), (2, 3)):            # left and right legs are one length: the pair's mean ratio
        r = np.array([ratio[i] for i in pair])
        if not np.isfinite(r).any():
            continue
        k = float(np.clip(np.nanmean(r), 0.5, 1.25))
        for foot in (feet[i] for i in pair):
            chain = [foot, PARENTS[foot], PARENTS[PARENTS[foot]]]
            # everything below the top scales by k in FK (local rotations do not depend on bone lengths)
            offsets = {j: rest[j] - rest[PARENTS[j]] for j in chain}
            for j in reversed(chain):                            # top-down
                rest[j] = rest[PARENTS[j]] + offsets[j] * k
    scale = float(np.sum(lengths) / max(np.sum(tl), 1e-9))
    # The chain was built from the origin; stand it on the floor like the template: its lowest paw at the template's
    # lowest paw height (scaled), not the root at the template's root height (legs differ in length from the rest).
    lift = float(np.min(tmpl[feet, 2])) * scale - float(np.min(rest[feet, 2]))
    return rest + np.array([tmpl[0, 0] * scale, tmpl[0, 1] * scale, lift])


def decode_features(features: np.ndarray, rest_joints: np.ndarray, **meta) -> MotionClip:
    """A clip (20 fps, starting at the origin facing −Y) from (T, D) denormalised features."""
    return decode(features, rest_joints, FPS, **meta)


def generated_clip(features: np.ndarray, rest_joints: np.ndarray | None = None, lock: bool = True,
                   fps: float | None = None, **meta) -> MotionClip:
    """The run-time decoding of one generated (T, D) feature array: on ``rest_joints`` (default the skeleton the
    features imply, :func:`rest_from_features`), carrying where :func:`generated_contacts` says each paw is planted
    and where the joint-position block puts the paws (:func:`generated_paws`) — what the one foot lock needs on
    whatever skeleton the clip goes (:func:`kirin_core.motion.retarget.lock_on`). With ``lock`` it is foot-locked
    here, on its own skeleton (``kirin generate``'s file): planted paws held, the paws following the block
    elsewhere, easing off and onto their plants and clearing the floor in their swings
    (:func:`kirin_core.motion.footlock.lock_carried`).

    ``fps`` (None: the model's :data:`FPS`) re-times the clip onto whole frames at that rate, with what it carries,
    before the lock, so the lock runs on the frames a player shows (as the add-on's bake does at the scene's rate):
    between two planted frames the root goes straight where the body vaults over the paw, and the paw sinks by the
    arc's sagitta — a gallop locked at 20 fps dipped up to 1.9 % of a body length under the floor between its frames,
    locked at 30 fps at most 0.75 % (MODEL_CARD, "Between the frames")."""
    if rest_joints is None:
        rest_joints = rest_from_features(features, template_rest_joints(None))
    clip = decode_features(features, rest_joints, **meta)
    paws = generated_paws(features, clip)
    clip = clip.copy(contacts=generated_contacts(features, clip, paws), paw_targets=paws)
    if fps is not None and abs(float(fps) - clip.fps) > 1e-9:
        from .resample import onto_whole_frames_clip
        clip = onto_whole_frames_clip(clip, fps)
    if not lock:
        return clip
    return lock_carried(clip, clip.contacts, clip.paw_targets).copy(contacts=clip.contacts,
                                                                     paw_targets=clip.paw_targets)


def generated_contacts(features: np.ndarray, clip: MotionClip, paws: np.ndarray | None = None) -> np.ndarray:
    """(T, 4) bool: where each paw of a generated motion is planted — by the model's contact block, by the block
    and the paw's stillness over the ground (see CONTACT_SURE), or because the decoded paw is low and slow (the
    dataset's own definition, :func:`kirin_core.motion.features.foot_contacts`) — but never where the paw is held more
    than CONTACT_HIGH above that paw's median planted height."""
    f = np.asarray(features, np.float64)
    paws = generated_paws(f, clip) if paws is None else paws
    block = f[:, SLICES["foot_contacts"]]
    bl, fps = clip.body_length(), clip.fps
    if len(f) > 1:
        body = np.linalg.norm(np.gradient(clip.root_positions()[:, :2], axis=0), axis=1) * fps / bl
        paw = np.linalg.norm(np.gradient(paws[..., :2], axis=0), axis=-1) * fps / bl
        still = paw < CONTACT_STILL * np.maximum(body, 0.3)[:, None]
    else:
        still = np.ones_like(block, bool)
    seen = foot_contacts(clip.joint_positions(), clip.rest_joints, fps) > 0.5
    planted = (block > CONTACT_SURE) | ((block > CONTACT_MAYBE) & still) | seen
    # not a plant: a paw held well above where that paw stands elsewhere in the clip (the block blurs over a jump's
    # flight, and a "plant" up there pulls the whole body down towards the floor)
    floor = np.array([np.median(paws[planted[:, j], j, 2]) if planted[:, j].any() else np.inf for j in range(4)])
    return planted & (paws[..., 2] < floor + CONTACT_HIGH * bl)


def generated_paws(features: np.ndarray, clip: MotionClip) -> np.ndarray:
    """(T, 4, 3) world paw positions the joint-position block of generated features puts around ``clip``'s decoded
    root (the block is root-relative in the heading frame; see :mod:`kirin_core.motion.features`)."""
    f = np.asarray(features, np.float64)
    rel = f[:, SLICES["joint_positions"]].reshape(len(f), -1, 3)[:, [JOINT_INDEX[n] - 1 for n in FOOT_JOINTS]]
    turn = rot_z(heading_yaw(clip.rotation_matrices()[:, 0]))                        # heading frame → world
    return clip.root_positions()[:, None, :] + np.einsum("tij,tfj->tfi", turn, rel)


__all__ = ["CONTACT_HIGH", "CONTACT_MAYBE", "CONTACT_STILL", "CONTACT_SURE", "FPS", "SLIDE_LOW", "SWING_CLEARANCE",
           "UP_FRACTION", "decode_features", "generated_clip", "generated_contacts", "generated_paws",
           "rest_from_features"]
