"""The one retargeter: global motion of any source skeleton → local rotations on Kirin's 35 joints.

BVH import (:mod:`kirin_core.motion.bvh`) and the Quaternius glTF clips (:mod:`kirin_core.data.quaternius_clips`) both
call :func:`retarget_global_motion`. The source is given as global rotations and positions of its joints over time
(already in Kirin's axes) plus their rest values; ``theirs[j]`` says which source joint drives our joint j (−1: none).
For each mapped joint j the global rotation is

    ``G_j(t) = S_j(t) · A_b(t) · A_b(rest)ᵀ · Q_j``

where ``A_b`` is the source joint's global rotation, ``Q_j`` the shortest arc turning our rest bone direction (j → the
first mapped joint down our main chain) onto theirs, and ``S_j(t)`` a shortest-arc correction making our bone point
where theirs points at frame t. Unmapped joints inherit their parent's global rotation. Local rotations are
``R_j = G_parentᵀ · G_j``; the root's world position is the mapped source root's position times ``scale`` (default:
the leg-length ratio, our mean hip-to-foot distance over theirs).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..body.legs import LEG_CHAIN_INDEX, LEG_CHAINS, LEG_TOPS, PAWS, leg_reaches
from ..body.rotations import rotation_between
from ..body.skeleton import JOINT_INDEX, JOINT_NAMES, MAIN_CHILD, NUM_JOINTS, PARENTS, children
from ..errors import KirinError
from .bone_map import (LEG_JOINTS, BoneMap, RigSkeleton, auto_bone_map, bone_aims, bone_drivers, check_covers_legs,
                       rest_joints_from_rig, topological_order)
from .features import contact_runs, foot_contacts
from .footlock import CARRIED_OFFSETS, FOOT_IDS, REACH, lock_carried, lock_feet, lock_offsets

# The legs used for the leg-length scale: (hip, foot) of our skeleton (:mod:`kirin_core.body.legs`).
LEGS = tuple((chain[0], chain[-1]) for chain in LEG_CHAINS)


def main_chain_target(j: int, mapped: np.ndarray) -> int | None:
    """The first mapped joint down our main chain from j (the joint j's bone points at), or None."""
    kids = children()
    c = j
    while True:
        ks = kids[c]
        if not ks:
            return None
        name = JOINT_NAMES[c]
        c = JOINT_INDEX[MAIN_CHILD[name]] if name in MAIN_CHILD else ks[0]
        if mapped[c]:
            return c


def hip_to_paw_length(rest_joints: np.ndarray) -> float:
    """The mean hip-to-foot distance of the four legs of a 35-joint rest skeleton: the leg length every retarget
    measures by (:func:`leg_length_ratio`, foot-contact errors in % of leg length)."""
    return float(np.mean(leg_reaches(rest_joints)))


def leg_length_ratio(rest_joints: np.ndarray, their_rest: np.ndarray, theirs: np.ndarray) -> float:
    """Our mean hip-to-foot distance over theirs, over legs whose hip and foot are both mapped (1 if none is)."""
    theirs = np.asarray(theirs)
    both = (theirs[LEG_TOPS] >= 0) & (theirs[PAWS] >= 0)
    if not both.any():
        return 1.0
    r = np.asarray(their_rest, np.float64)
    theirs_l = np.linalg.norm(r[theirs[LEG_TOPS[both]]] - r[theirs[PAWS[both]]], axis=-1).sum()
    if theirs_l < 1e-12:
        return 1.0
    return float(leg_reaches(rest_joints)[both].sum() / theirs_l)


def retarget_tree(g_rot: np.ndarray, g_pos: np.ndarray, r_rot: np.ndarray, r_pos: np.ndarray, theirs: np.ndarray,
                  rest: np.ndarray, parents: np.ndarray, aim: np.ndarray, s: float = 1.0,
                  track: list[int] | tuple[int, ...] = ()) -> tuple[np.ndarray, np.ndarray]:
    """The retargeting loop on any target tree (the method of the module docstring): global rotations (F, J, 3, 3)
    and FK positions (F, J, 3) of the target's J joints.

    theirs (J,): source joint per target joint (−1: inherit the parent's rotation); rest (J, 3): the target's rest
    joints; parents (J,): the target's tree (any order; −1 marks a root, which is put at its source joint's scaled
    position); aim (J,): the target joint each joint's bone points at (−1: none; need not be a child — an IK foot
    control at the end of a leg counts), which must be mapped; track: target joints whose bone aims at the source's
    scaled position of its aim from where FK put the joint (instead of parallel to the source bone)."""
    theirs = np.asarray(theirs, dtype=np.int64)
    n_f, n_j = g_rot.shape[0], len(theirs)
    glob = np.empty((n_f, n_j, 3, 3))
    pos = np.empty((n_f, n_j, 3))
    track = set(int(k) for k in track)
    for j in topological_order(np.asarray(parents)):
        p = int(parents[j])
        b = theirs[j]
        if p >= 0:
            pos[:, j] = pos[:, p] + np.einsum("fab,b->fa", glob[:, p], rest[j] - rest[p])
        else:
            pos[:, j] = s * g_pos[:, b] if b >= 0 else rest[j]
        if b < 0:
            glob[:, j] = np.eye(3) if p < 0 else glob[:, p]
            continue
        g = g_rot[:, b] @ np.swapaxes(r_rot[b], -1, -2)
        c = int(aim[j])
        if c >= 0 and theirs[c] >= 0:
            ours_dir = rest[c] - rest[j]
            their_rest_dir = r_pos[theirs[c]] - r_pos[b]
            g = g @ rotation_between(ours_dir, their_rest_dir)
            now = np.einsum("fab,b->fa", g, ours_dir)
            target = (s * g_pos[:, theirs[c]] - pos[:, j]) if j in track else g_pos[:, theirs[c]] - g_pos[:, b]
            g = rotation_between(now, target) @ g
        glob[:, j] = g
    return glob, pos


def retarget_global_motion(g_rot: np.ndarray, g_pos: np.ndarray, r_rot: np.ndarray, r_pos: np.ndarray,
                           theirs: np.ndarray, rest_joints: np.ndarray | None = None, scale: float | None = None,
                           where: str = "the source", track_positions: tuple[str, ...] | list[str] = ()
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Retarget source global motion onto the 35 joints (method in the module docstring).

    g_rot (F, B, 3, 3), g_pos (F, B, 3): the source joints' global rotations and positions over F frames;
    r_rot (B, 3, 3), r_pos (B, 3): their rest values; theirs (35,): source joint index per our joint, −1 = unmapped.
    rest_joints: the skeleton to put the motion on; None takes ``scale · r_pos[theirs]`` (needs every joint mapped).
    track_positions: our joints whose bone aims at the source child's scaled *position* from where our FK put the
    joint (instead of parallel to the source bone): on a skeleton with the source's proportions this makes a chain
    (a leg) end where the source's ends even when its first joint sits elsewhere in our coarser tree.
    Returns (local rotations (F, 35, 3, 3), root translation (F, 3), rest joints (35, 3), the scale used).
    """
    theirs = np.asarray(theirs, dtype=np.int64)
    mapped = theirs >= 0
    if not mapped[0]:
        raise KirinError("The bone map must map Kirin's 'root' joint to the source's hip or root joint.")
    unit = 1.0 if scale is None else float(scale)
    if rest_joints is None:
        if not mapped.all():
            lacking = JOINT_NAMES[int(np.argmin(mapped))]
            raise KirinError(f"The bone map leaves {lacking!r} unmapped, so the skeleton cannot be taken from "
                             f"{where}; pass rest joints (e.g. the template's) to retarget onto.")
        rest = unit * r_pos[theirs]
        s = unit
    else:
        rest = np.asarray(rest_joints, dtype=np.float64)
        if rest.shape != (NUM_JOINTS, 3) or not np.all(np.isfinite(rest)):
            raise KirinError(f"The rest joints to retarget onto must be a finite ({NUM_JOINTS}, 3) array.")
        s = leg_length_ratio(rest, r_pos, theirs) if scale is None else unit

    aim = np.array([-1 if (c := main_chain_target(j, mapped)) is None else c for j in range(NUM_JOINTS)])
    glob, _ = retarget_tree(g_rot, g_pos, r_rot, r_pos, theirs, rest, np.asarray(PARENTS), aim, s,
                            [JOINT_INDEX[n] for n in track_positions])
    local = glob.copy()
    for j in range(1, NUM_JOINTS):
        local[:, j] = np.swapaxes(glob[:, PARENTS[j]], -1, -2) @ glob[:, j]
    root_world = s * g_pos[:, theirs[0]]
    return local, root_world - rest[0], rest, s


def lock_contacts(clip, target) -> np.ndarray:
    """(T, 4) bool: where a clip put on another skeleton (``target``, same frames) keeps each paw planted — the
    contacts the clip carries (a generated motion's, :attr:`~kirin_core.motion.clip.MotionClip.contacts`), else
    where it is planted in the source (where the motion was made) or low and slow on the target."""
    if clip.contacts is not None:
        return np.asarray(clip.contacts, bool)
    said = foot_contacts(clip.joint_positions(), clip.rest_joints, clip.fps) > 0.5
    seen = foot_contacts(target.joint_positions(), target.rest_joints, clip.fps) > 0.5
    return said | seen


def lock_on(clip, target, scale: float = 1.0):
    """The one foot lock of ``clip`` put on another skeleton (``target``: the same frames, the root travel scaled
    by ``scale``): with the contacts and paw targets the clip carries (a generated motion), by
    :func:`~kirin_core.motion.footlock.lock_carried` — the paw targets moved onto the target as its own paws plus the
    scaled offsets the network put between its paws and its decoded ones, so the target keeps its own stance
    width; otherwise with :func:`lock_contacts` measured from both."""
    if clip.contacts is None:
        return lock_feet(target, lock_contacts(clip, target))
    paws = None
    if clip.paw_targets is not None:
        own = clip.joint_positions()[:, list(FOOT_IDS)]
        paws = target.joint_positions()[:, list(FOOT_IDS)] + float(scale) * (clip.paw_targets - own)
    return lock_carried(target, clip.contacts, paws)


def clip_onto_skeleton(clip, rest_joints: np.ndarray, in_place: bool = False,
                       lock: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """A clip on the 35 joints → (local rotations (T, 35, 3, 3), root translation (T, 3)) for another 35-joint
    skeleton (an auto-rigged asset, a template preset): the same local rotations, the root motion scaled by the
    leg-length ratio (DESIGN.md §7.5). ``lock`` foot-locks the result on the target skeleton itself
    (:func:`lock_on`: other proportions put the paws elsewhere, so a clip locked on its own skeleton can slide or
    sink on the target's — a generated clip is decoded unlocked and locked once, here). ``in_place`` then removes
    the planar (x, y) root travel, keeping the height."""
    rest = np.asarray(rest_joints, dtype=np.float64)
    if rest.shape != (NUM_JOINTS, 3):
        raise KirinError(f"The target skeleton must have {NUM_JOINTS} joints; got shape {rest.shape}.")
    s = leg_length_ratio(rest, clip.rest_joints, np.arange(NUM_JOINTS))
    root = clip.root_translation * s
    rot = clip.rotation_matrices()
    if lock and clip.num_frames > 1:
        from .clip import MotionClip
        locked = lock_on(clip, MotionClip.from_matrices(clip.fps, rot, root, rest), s)
        rot, root = locked.rotation_matrices(), locked.root_translation
    if in_place:
        root = root.copy()
        root[:, :2] = root[:1, :2]
    return rot, root




# ---- any rig: a Kirin take onto the user's bones, and a foreign rig's animation into a Kirin take ---------------
@dataclass
class RigMotion:
    """A take on a user's rig: each bone's world rotation relative to its rest (identity at rest) and its world head
    position per frame, plus the foot-locked Kirin take on the rig's proportions that the bones follow."""

    fps: float
    names: list[str]
    rotations: np.ndarray          # (T, B, 3, 3)
    heads: np.ndarray              # (T, B, 3)
    kirin: "MotionClip"            # noqa: F821  (the 35-joint take on rest_joints_from_rig(rig, map))
    bone_map: BoneMap
    contacts: np.ndarray | None = None   # (T, 4) where the paws are planted (FOOT_JOINTS order)

    def paw_tips(self, rig: RigSkeleton) -> np.ndarray:
        """(T, 4, 3) the tip (tail) of each leg's last bone: where the rig's paw meets the floor."""
        idx = rig.index
        b = [idx[self.bone_map.chains[k][-1]] for k in LEG_JOINTS]
        return self.heads[:, b] + np.einsum("tkab,kb->tka", self.rotations[:, b], rig.tails[b] - rig.heads[b])

    def contact_runs(self) -> int:
        """How many paw contacts (runs of at least 2 frames) the take carries."""
        return sum(1 for f in range(4) for a, e in contact_runs(self.contacts[:, f]) if e - a >= 2)

    def foot_slip(self, rig: RigSkeleton) -> tuple[float, float]:
        """(mean, max) over contact runs of the paw tips' slip (farthest from the run's mean place), in metres — or
        the rig's units."""
        tips = self.paw_tips(rig)
        slips = [float(np.linalg.norm(tips[a:e, f] - tips[a:e, f].mean(0), axis=1).max())
                 for f in range(4) for a, e in contact_runs(self.contacts[:, f]) if e - a >= 2]
        return (float(np.mean(slips)), float(np.max(slips))) if slips else (0.0, 0.0)

    def pose_errors(self, rig: RigSkeleton) -> np.ndarray:
        """(T, M) distance of every mapped bone's head from its Kirin joint (M mapped joints, ``root`` excluded:
        it sits between the hips, not at a bone head)."""
        idx = rig.index
        pos = self.kirin.joint_positions()
        pairs = [(JOINT_INDEX[j], idx[b]) for j, b in self.bone_map.joints.items() if b and j != "root"]
        return np.linalg.norm(self.heads[:, [b for _, b in pairs]] - pos[:, [j for j, _ in pairs]], axis=-1)


# A bind pose counts as standing when each paw is within this fraction of its leg's reach of its mirror partner's
# height and each leg bone's direction within STANDING_MIRROR_DEG of its partner's. The Quaternius alpaca is bound
# mid-stride (a forefoot 0.84 leg lengths ahead of its shoulder, the other forefoot and a hind hoof lifted): Kirin's
# take on that bind pose planted each lifted hoof where it hung and the forward forefoot out of reach (paw slip 1.0 %
# of leg length on average, 4.9 % at worst).
STANDING_LIFT = 0.05
STANDING_MIRROR_DEG = 20.0
_MIRROR = np.array([-1.0, 1.0, 1.0])


def bind_stance(rest_bind: np.ndarray, reference: np.ndarray, tips: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray] | None:
    """How to stand a 35-joint skeleton bound in another pose (mid-stride, a hoof lifted): (stance (35, 3, 3)
    global rotations from the bind pose, stood (35, 3) joints), or None when the bind pose already stands
    (:data:`STANDING_LIFT`, :data:`STANDING_MIRROR_DEG`; a rig's own standing legs are kept as they are).

    Each leg bone turns onto the ``reference`` skeleton's standing direction of that bone (the take's own rest), and
    the top bone is then pitched (its heading kept, the bones below moved with it unturned) so that the paw stands at
    the height of the planted paw of its pair — the one whose tip is lower; fore and hind paw joints stand at
    different heights. ``tips`` (4, 3): where each leg's last bone ends (a hoof's tip); the lifted paw is then
    turned so that its tip hangs as the planted one's does, mirrored. A leg too short to reach stands straight down
    from its top joint. A rig's chain need not be rigid between poses (the alpaca's mapped wrist is an IK bone, 0.59
    or 0.82 from the elbow by side), which is why the paws are stood by height and not by directions alone."""
    from ..body.kinematics import forward_kinematics
    rest = np.asarray(rest_bind, np.float64)
    ref = np.asarray(reference, np.float64)
    chains = LEG_CHAIN_INDEX                                                          # (4, 4) LF RF LH RH
    reach = np.maximum(leg_reaches(rest), 1e-9)
    paw_z = rest[chains[:, 3], 2]
    lift = np.abs(paw_z[[0, 2]] - paw_z[[1, 3]]) / np.minimum(reach[[0, 2]], reach[[1, 3]])
    bones = rest[chains[:, 1:]] - rest[chains[:, :-1]]                                # (4, 3, 3)
    unit = bones / np.maximum(np.linalg.norm(bones, axis=-1, keepdims=True), 1e-12)
    cos = np.clip(np.sum(unit[[0, 2]] * (unit[[1, 3]] * _MIRROR), axis=-1), -1.0, 1.0)
    if lift.max() <= STANDING_LIFT and np.degrees(np.arccos(cos)).max() <= STANDING_MIRROR_DEG:
        return None
    stance = np.broadcast_to(np.eye(3), (NUM_JOINTS, 3, 3)).copy()
    stance[chains[:, :-1]] = rotation_between(bones, ref[chains[:, 1:]] - ref[chains[:, :-1]])
    tip_z = paw_z if tips is None else np.asarray(tips, np.float64)[:, 2]
    planted = np.where(tip_z[[0, 0, 2, 2]] <= tip_z[[1, 1, 3, 3]], [0, 0, 2, 2], [1, 1, 3, 3])
    if tips is not None:
        foot = np.asarray(tips, np.float64) - rest[chains[:, 3]]
        lifted = planted != np.arange(4)
        stance[chains[lifted, 3]] = rotation_between(foot[lifted], foot[planted[lifted]] * _MIRROR)

    parents = np.asarray(PARENTS)
    child = parents >= 0

    def stood(glob: np.ndarray) -> np.ndarray:       # the joints under global turns from the bind pose (the one FK)
        local = glob.copy()
        local[child] = np.swapaxes(glob[parents[child]], -1, -2) @ glob[child]
        return forward_kinematics(local, rest)[1]

    out = stood(stance)
    top, knee, paw = chains[:, 0], chains[:, 1], chains[:, 3]
    length = np.linalg.norm(rest[knee] - rest[top], axis=-1)                          # (4,)
    d = (out[knee] - out[top]) / np.maximum(length, 1e-12)[:, None]
    dz = np.clip((paw_z[planted] - out[top, 2] - (out[paw, 2] - out[knee, 2])) / np.maximum(length, 1e-12), -1, 1)
    flat = np.linalg.norm(d[:, :2], axis=-1, keepdims=True)
    heading = np.where(flat > 1e-9, d[:, :2] / np.maximum(flat, 1e-12), 0.0)
    d_new = np.concatenate([heading * np.sqrt(np.maximum(1.0 - dz ** 2, 0.0))[:, None], dz[:, None]], axis=-1)
    ok = length > 1e-12
    stance[top[ok]] = rotation_between(d[ok], d_new[ok]) @ stance[top[ok]]
    return stance, stood(stance)


def clip_onto_rig(clip, rig: RigSkeleton, bmap: BoneMap | None = None, lock: bool = True,
                  in_place: bool = False) -> RigMotion:
    """Bake a Kirin clip onto any rig (its bones, names and rest pose kept): Kirin's skeleton is placed on the rig
    (:func:`~kirin_core.motion.bone_map.rest_joints_from_rig`), the clip put on it with the leg-length scale and foot
    locking on the rig's own legs (:func:`clip_onto_skeleton`), every bone is carried by the Kirin joint that drives
    it (:func:`~kirin_core.motion.bone_map.bone_drivers`) — these "virtual source joints" share the rig's rest pose
    — and :func:`retarget_tree` turns the rig's bones, each aiming at the next bone down its chain, so chains of
    other bone counts than Kirin's follow it and the legs end where Kirin's locked paws are."""
    from .clip import MotionClip
    from ..body.kinematics import forward_kinematics
    bmap = auto_bone_map(rig) if bmap is None else bmap
    check_covers_legs(bmap, f"The bone map of {rig.where}")
    rest_b = rest_joints_from_rig(rig, bmap)
    # a rig bound in another pose than standing: the take goes on the skeleton stood up, and every bone is turned
    # from its bind pose by the stance rotation as well as the take's
    last = [rig.index[bmap.chains[k][-1]] for k in LEG_JOINTS]
    stood = bind_stance(rest_b, clip.rest_joints, rig.tails[last])
    stance, rest_k = (None, rest_b) if stood is None else stood
    rot0, root0 = clip_onto_skeleton(clip, rest_k)
    contacts = lock_contacts(clip, MotionClip.from_matrices(clip.fps, rot0, root0, rest_k))
    rot, root = clip_onto_skeleton(clip, rest_k, in_place=in_place, lock=lock)
    kirin = MotionClip.from_matrices(clip.fps, rot, root, rest_k, captions=clip.captions, category=clip.category,
                                     source=clip.source, licence=clip.licence, name=clip.name)
    k_rot, k_pos = forward_kinematics(rot, rest_k, root)
    if stance is not None:
        k_rot = k_rot @ stance
    drivers = bone_drivers(rig, bmap)
    aims = bone_aims(rig, bmap, drivers)
    v_rot = k_rot[:, drivers]
    v_pos = k_pos[:, drivers] + np.einsum("tbxy,by->tbx", v_rot, rig.heads - rest_b[drivers])
    n_b = len(rig.names)
    eye = np.broadcast_to(np.eye(3), (n_b, 3, 3))
    glob, pos = retarget_tree(v_rot, v_pos, eye, rig.heads, np.arange(n_b), rig.heads, rig.parents, aims, 1.0,
                              range(n_b))
    if lock and not in_place and clip.num_frames > 1:
        # the toes planted like the paws: with a carried lock's settings and re-planting distance
        settings = {} if clip.contacts is None else dict(CARRIED_OFFSETS, reach=REACH * kirin.body_length())
        ground = None
        if stance is not None:            # a tip stands where the stood paw holds it
            foot = np.einsum("kab,kb->ka", stance[list(PAWS)], rig.tails[last] - rest_b[list(PAWS)])
            ground = rest_k[list(PAWS), 2] + foot[:, 2]
        glob, pos = _plant_toes(glob, pos, rig, bmap, contacts, ground=ground, **settings)
    if clip.contacts is not None:         # reported (foot_slip) where the result's paws are down, not where the
        # network said so (a lock re-plants a paw it carried too far)
        contacts = foot_contacts(kirin.joint_positions(), rest_k, clip.fps) > 0.5
    return RigMotion(fps=clip.fps, names=list(rig.names), rotations=glob, heads=pos, kirin=kirin, bone_map=bmap,
                     contacts=contacts)


def _plant_toes(glob: np.ndarray, pos: np.ndarray, rig: RigSkeleton, bmap: BoneMap,
                contacts: np.ndarray, ground: np.ndarray | None = None, **settings) -> tuple[np.ndarray, np.ndarray]:
    """Foot locking of the rig's own paws: Kirin's lock plants its paw joints; a rig's last leg bone (a hoof, a toe)
    reaches beyond them and would sweep the floor as the leg turns over a planted paw. Its tip is planted too, with
    the same contacts and fades (:func:`kirin_core.motion.footlock.lock_offsets` with ``settings``, at its rest
    height or ``ground`` (4,)), by turning the bone at Kirin's paw joint (and what hangs from it) about its head,
    which Kirin's lock has planted."""
    idx = rig.index
    kids: list[list[int]] = [[] for _ in rig.names]
    for i, p in enumerate(rig.parents):
        if p >= 0:
            kids[p].append(i)
    glob, pos = glob.copy(), pos.copy()
    last = [idx[bmap.chains[k][-1]] for k in LEG_JOINTS]
    tips = pos[:, last] + np.einsum("tkab,kb->tka", glob[:, last], rig.tails[last] - rig.heads[last])
    offset, planted = lock_offsets(tips, contacts, rig.tails[last, 2] if ground is None else ground, **settings)
    for f, (key, b) in enumerate(zip(LEG_JOINTS, last)):
        if not planted[:, f].any():
            continue
        # turn about the head of the bone at Kirin's paw joint (planted by Kirin's lock), so the tip stays put
        paw = bmap.joints.get(LEG_JOINTS[key][3])
        b = idx[paw] if paw in bmap.chains[key] else b
        turn = rotation_between(tips[:, f] - pos[:, b], tips[:, f] + offset[:, f] - pos[:, b])   # (T, 3, 3)
        sub, stack = [], [b]
        while stack:
            k = stack.pop()
            sub.append(k)
            stack.extend(kids[k])
        head = pos[:, b].copy()
        glob[:, sub] = turn[:, None] @ glob[:, sub]
        pos[:, sub] = head[:, None] + np.einsum("tab,tkb->tka", turn, pos[:, sub] - head[:, None])
    return glob, pos


def rig_pose_basis(motion: RigMotion, rest_local: np.ndarray, parents: np.ndarray,
                   object_matrix: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Blender pose values of a :class:`RigMotion`: (location (T, B, 3), quaternion w, x, y, z (T, B, 4)) per bone.

    rest_local (B, 4, 4): each bone's rest matrix in armature space (``bone.matrix_local``); parents (B,); the
    armature object's world matrix (None: identity; it may carry a rotation and uniform scale). The bone's posed
    world matrix is ``Δ_b · W · L_b`` with ``Δ_b = [G_b | h_b(t) − G_b h_b]`` (its world turn about its head and the
    head's travel), so in armature space ``X_b = W⁻¹ Δ_b W L_b``, and Blender's ``matrix_basis`` is
    ``L_b⁻¹ L_p X_p⁻¹ X_b`` (``L_b⁻¹ X_b`` for a bone without parent) — the inverse of what Blender evaluates."""
    from ..body.rotations import matrix_to_quat
    W = np.eye(4) if object_matrix is None else np.asarray(object_matrix, dtype=np.float64)
    L = np.asarray(rest_local, dtype=np.float64)
    n_t, n_b = motion.rotations.shape[:2]
    rest_heads = (L[:, :3, 3] @ W[:3, :3].T) + W[:3, 3]                       # world rest heads
    delta = np.zeros((n_t, n_b, 4, 4))
    delta[..., :3, :3] = motion.rotations
    delta[..., :3, 3] = motion.heads - np.einsum("tbxy,by->tbx", motion.rotations, rest_heads)
    delta[..., 3, 3] = 1.0
    X = np.linalg.inv(W) @ delta @ (W @ L)                                     # (T, B, 4, 4) armature space
    Linv = np.linalg.inv(L)
    basis = np.empty_like(X)
    par = np.asarray(parents)
    roots = par < 0
    basis[:, roots] = Linv[roots] @ X[:, roots]
    kids = np.nonzero(~roots)[0]
    if len(kids):
        p = par[kids]
        basis[:, kids] = Linv[kids] @ L[p] @ np.linalg.inv(X[:, p]) @ X[:, kids]
    rot = basis[..., :3, :3]
    u, _, vt = np.linalg.svd(rot)                                              # (rigid up to round-off)
    return basis[..., :3, 3], matrix_to_quat(u @ vt)


def rig_motion_to_clip(rig: RigSkeleton, g_rot: np.ndarray, g_pos: np.ndarray, fps: float,
                       bmap: BoneMap | None = None, r_rot: np.ndarray | None = None, where: str | None = None,
                       **meta):
    """A foreign rig's animation → a Kirin clip on the rig's own proportions (and units).

    g_rot (T, B, 3, 3) / g_pos (T, B, 3): every bone's world rotation and head position per frame (Kirin's frame);
    r_rot (B, 3, 3): the bones' rest world rotations (None: identity, a BVH's zero-channel pose). Each mapped Kirin
    joint becomes a virtual source joint at its rest place on the rig (:func:`rest_joints_from_rig`) carried by its
    bone, and :func:`retarget_global_motion` (legs tracking positions) turns Kirin's joints to follow them; joints
    without a bone inherit their parent's rotation."""
    from .clip import MotionClip
    where = where or rig.where
    bmap = auto_bone_map(rig) if bmap is None else bmap
    check_covers_legs(bmap, f"The bone map of {where}")
    g_rot = np.asarray(g_rot, dtype=np.float64)
    g_pos = np.asarray(g_pos, dtype=np.float64)
    n_b = len(rig.names)
    if g_rot.ndim != 4 or g_rot.shape[1:] != (n_b, 3, 3) or g_pos.shape != g_rot.shape[:2] + (3,):
        raise KirinError(f"{where}'s animation must give (frames, {n_b}, 3, 3) rotations and (frames, {n_b}, 3) "
                         f"positions.")
    if len(g_rot) < 1:
        raise KirinError(f"{where} has no animation frames.")
    r_rot = np.broadcast_to(np.eye(3), (n_b, 3, 3)) if r_rot is None else np.asarray(r_rot, dtype=np.float64)
    rest_k = rest_joints_from_rig(rig, bmap)
    idx = rig.index
    carrier = np.zeros(NUM_JOINTS, dtype=np.int64)
    theirs = np.full(NUM_JOINTS, -1, dtype=np.int64)
    for j, name in enumerate(JOINT_NAMES):
        b = bmap.joints.get(name)
        if b:
            carrier[j] = idx[b]
            theirs[j] = j
        else:
            carrier[j] = carrier[PARENTS[j]] if PARENTS[j] >= 0 else 0
    delta = g_rot[:, carrier] @ np.swapaxes(r_rot[carrier], -1, -2)          # (T, 35, 3, 3) carrier turns
    v_pos = g_pos[:, carrier] + np.einsum("tjxy,jy->tjx", delta, rest_k - rig.heads[carrier])
    leg_joints = [n for js in LEG_JOINTS.values() for n in js[:3]]
    local, root_t, rest, _ = retarget_global_motion(g_rot[:, carrier], v_pos, r_rot[carrier], rest_k, theirs,
                                                    rest_k, 1.0, where, track_positions=leg_joints)
    meta.setdefault("source", where)
    return MotionClip.from_matrices(fps, local, root_t, rest, **meta)


def bvh_rig(bvh, axis_forward: str = "-Z", axis_up: str = "Y") -> tuple[RigSkeleton, np.ndarray, np.ndarray]:
    """A parsed BVH as a rig (its joints as bones: head at the joint, tail at its child or End Site) and its
    animation in Kirin's axes: (rig, global rotations (T, B, 3, 3), positions (T, B, 3)); End Sites are dropped."""
    from .bvh import axis_conversion
    conv = axis_conversion(axis_forward, axis_up)
    keep = [k for k, j in enumerate(bvh.joints) if not j.end_site]
    new = {k: i for i, k in enumerate(keep)}
    rest = bvh.rest_positions() @ conv.T
    kids: dict[int, list[int]] = {k: [] for k in range(len(bvh.joints))}
    for k, j in enumerate(bvh.joints):
        if j.parent >= 0:
            kids[j.parent].append(k)
    tails = []
    for k in keep:
        c = kids[k]
        if c:
            tails.append(rest[c].mean(0) if len(c) > 1 else rest[c[0]])
        else:
            p = bvh.joints[k].parent
            tails.append(rest[k] + 0.5 * (rest[k] - rest[p]) if p >= 0 else rest[k])
    parents = [new.get(bvh.joints[k].parent, -1) for k in keep]
    rig = RigSkeleton([bvh.joints[k].name for k in keep], parents, rest[keep], np.array(tails), where=bvh.source)
    g_rot, g_pos = bvh.forward_kinematics()
    g_rot = conv @ g_rot[:, keep] @ conv.T
    g_pos = g_pos[:, keep] @ conv.T
    return rig, g_rot, g_pos


__all__ = ["LEGS", "RigMotion", "bvh_rig", "clip_onto_rig", "clip_onto_skeleton", "hip_to_paw_length",
           "leg_length_ratio", "lock_contacts", "lock_on", "main_chain_target", "retarget_global_motion",
           "retarget_tree", "rig_motion_to_clip", "rig_pose_basis"]
