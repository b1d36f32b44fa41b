"""The automatic bone map (kirin_core.motion.bone_map) and Kirin motion on other rigs (motion.retarget.clip_onto_rig,
rig_motion_to_clip, BVH of any skeleton): the seven Quaternius rigs with their own skeletons, Kirin's own skeleton, a
hand-built rig with other bone counts per chain (and meaningless names, shuffled, turned to face +X), and bad input."""
from __future__ import annotations

import json

import numpy as np
import pytest

from kirin_core.body.rotations import axis_angle_to_matrix, matrix_to_euler
from kirin_core.body.skeleton import JOINT_INDEX, JOINT_NAMES
from kirin_core.data.quaternius import data_dir
from kirin_core.errors import KirinError
from kirin_core.motion import bone_map as BM
from kirin_core.motion import bvh as B
from kirin_core.motion.clip import MotionClip
from kirin_core.motion.retarget import bvh_rig, clip_onto_rig, rig_motion_to_clip
from kirin_core.motion.walk_cycle import walk_cycle
from toy_model import toy_rest_joints

QUATERNIUS = ("Alpaca", "Cow", "Deer", "Horse", "Husky", "ShibaInu", "Wolf")
needs_quaternius = pytest.mark.skipif(not (data_dir() / "Horse.glb").is_file(), reason="shared Quaternius data missing")


def quaternius_expected(species: str) -> dict[str, set]:
    """The right bone(s) for each Kirin joint on a Quaternius rig (THE hand-made map of kirin_core.data.quaternius,
    read per joint: a set where two bones are both right — e.g. the withers bone or the front legs' parent as
    ``spine3``; None where the rig has no counterpart)."""
    exp: dict[str, set] = {"root": {"Back", "Body"}, "spine3": {"Torso2", "Torso3"}, "Neck": {"Torso3", "Neck1"},
                           "Head": {"Head"}, "Mouth": {None}}
    for s in "LR":
        exp |= {f"{s}Leg1": {f"FrontUpperLeg.{s}"}, f"{s}Leg2": {f"FrontLowerLeg.{s}"},
                f"{s}Leg3": {f"IKFrontLeg.{s}"}, f"{s}Foot": {f"FF.{s}"},
                f"{s}LegBack1": {f"BackLeg.{s}"}, f"{s}LegBack2": {f"BackUpperLeg.{s}"},
                f"{s}LegBack3": {f"BackLowerLeg.{s}"}, f"{s}FootBack": {f"IKBackLeg.{s}", f"FFB.{s}"},
                f"{s}Ear": {None} if species == "Cow" else {f"Ear1.{s}"}}
    return exp


def walk_clip(seconds: float = 4.0) -> MotionClip:
    from kirin_core.body.model import load_default_model
    model = load_default_model()
    rest = model.rest_joints(model.preset("horse"))
    return MotionClip.from_matrices(20.0, *walk_cycle(rest, seconds), rest, name="walk")


def leg_length(rest_joints: np.ndarray) -> float:
    from kirin_core.motion.retarget import hip_to_paw_length
    return hip_to_paw_length(rest_joints)


# ---- the hand-built rig ----------------------------------------------------------------------------------------
HAND_BONES = [  # name, parent, head, tail (Z up, facing −Y): 4 spine bones, 4 neck bones, a jaw, 2-bone ears,
    # 5-bone front legs (scapula … toe), 3-bone hind legs (femur, tibia, foot), a 2-bone tail
    ("pelvis", None, (0, 0.40, 1.00), (0, 0.20, 1.02)),
    ("back1", "pelvis", (0, 0.20, 1.02), (0, -0.10, 1.05)),
    ("back2", "back1", (0, -0.10, 1.05), (0, -0.40, 1.06)),
    ("chest", "back2", (0, -0.40, 1.06), (0, -0.60, 1.10)),
    ("neck1", "chest", (0, -0.60, 1.10), (0, -0.70, 1.30)),
    ("neck2", "neck1", (0, -0.70, 1.30), (0, -0.80, 1.45)),
    ("neck3", "neck2", (0, -0.80, 1.45), (0, -0.90, 1.55)),
    ("neck4", "neck3", (0, -0.90, 1.55), (0, -0.95, 1.60)),
    ("skull", "neck4", (0, -0.95, 1.60), (0, -1.25, 1.50)),
    ("jaw", "skull", (0, -1.05, 1.50), (0, -1.25, 1.42)),
    ("tail1", "pelvis", (0, 0.45, 1.00), (0, 0.65, 0.90)),
    ("tail2", "tail1", (0, 0.65, 0.90), (0, 0.80, 0.70)),
]
for _s, _x in (("L", 1.0), ("R", -1.0)):
    HAND_BONES += [
        (f"ear_a{_s}", "skull", (_x * 0.08, -1.00, 1.65), (_x * 0.10, -1.02, 1.78)),
        (f"ear_b{_s}", f"ear_a{_s}", (_x * 0.10, -1.02, 1.78), (_x * 0.11, -1.03, 1.88)),
        (f"scap{_s}", "chest", (_x * 0.12, -0.55, 1.10), (_x * 0.15, -0.60, 0.90)),
        (f"hum{_s}", f"scap{_s}", (_x * 0.15, -0.60, 0.90), (_x * 0.15, -0.52, 0.60)),
        (f"rad{_s}", f"hum{_s}", (_x * 0.15, -0.52, 0.60), (_x * 0.15, -0.55, 0.30)),
        (f"meta{_s}", f"rad{_s}", (_x * 0.15, -0.55, 0.30), (_x * 0.15, -0.58, 0.08)),
        (f"toe{_s}", f"meta{_s}", (_x * 0.15, -0.58, 0.08), (_x * 0.15, -0.66, 0.00)),
        (f"fem{_s}", "pelvis", (_x * 0.14, 0.35, 0.98), (_x * 0.15, 0.25, 0.55)),
        (f"tib{_s}", f"fem{_s}", (_x * 0.15, 0.25, 0.55), (_x * 0.15, 0.45, 0.30)),
        (f"foot{_s}", f"tib{_s}", (_x * 0.15, 0.45, 0.30), (_x * 0.15, 0.38, 0.00)),
    ]
HAND_EXPECTED = {
    "root": "pelvis", "spine3": "chest", "Neck": "neck1", "Head": "skull", "Mouth": "jaw", "LEar": "ear_aL",
    "REar": "ear_aR", "Tail1": "tail1", "Tail7": "tail2",
    **{f"{s}Leg{k}": f"{b}{s}" for s in "LR" for k, b in ((1, "hum"), (2, "rad"), (3, "meta"))},
    **{f"{s}Foot": f"toe{s}" for s in "LR"},
    **{f"{s}LegBack{k}": f"{b}{s}" for s in "LR" for k, b in ((1, "fem"), (2, "tib"), (3, "foot"))},
    **{f"{s}FootBack": None for s in "LR"},
}


def hand_rig(turn: float = 0.0, seed: int = 0) -> tuple[BM.RigSkeleton, dict[str, str]]:
    """The hand-built rig with its bones renamed ``b00 …`` in a shuffled order and turned ``turn`` radians about Z;
    returns it and the name of each original bone."""
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(HAND_BONES))
    names = {HAND_BONES[k][0]: f"b{i:02d}" for i, k in enumerate(order)}
    rot = axis_angle_to_matrix(np.array([0.0, 0.0, turn]))
    rows = [HAND_BONES[k] for k in order]
    index = {r[0]: i for i, r in enumerate(rows)}
    parents = [index[r[1]] if r[1] else -1 for r in rows]
    heads = np.array([r[2] for r in rows], dtype=float) @ rot.T
    tails = np.array([r[3] for r in rows], dtype=float) @ rot.T
    return BM.RigSkeleton([names[r[0]] for r in rows], parents, heads, tails, where="the hand-built rig"), names


def _check_hand_map(bmap: BM.BoneMap, names: dict[str, str]) -> None:
    for joint, bone in HAND_EXPECTED.items():
        assert bmap.joints[joint] == (names[bone] if bone else None), joint
    # the 4 spine bones spread over Kirin's 7; every hand bone that has a Kirin counterpart is used
    spine = [bmap.joints[j] for j in BM.SPINE_JOINTS]
    assert [b for b in spine if b] == [names[n] for n in ("pelvis", "back1", "back2", "chest")]


# ---- tests -----------------------------------------------------------------------------------------------------
@needs_quaternius
@pytest.mark.parametrize("species", QUATERNIUS)
def test_quaternius_rigs_map_right(species):
    rig = BM.rig_from_gltf(data_dir() / f"{species}.glb")
    bmap = BM.auto_bone_map(rig)
    for joint, ok in quaternius_expected(species).items():
        assert bmap.joints[joint] in ok, (joint, bmap.joints[joint])
    tails = [b for b in (bmap.joints[t] for t in BM.TAIL_JOINTS) if b]
    assert tails[0] == "Tail1" and tails == sorted(tails, key=lambda n: int(n[4:]))   # the tail, in order
    n_tail = sum(1 for n in rig.names if n.startswith("Tail"))
    assert len(tails) == min(7, n_tail) and tails[-1] == f"Tail{n_tail}"
    assert np.allclose(bmap.forward, [0, -1, 0], atol=0.05)


def test_kirin_skeleton_maps_to_itself():
    bmap = BM.auto_bone_map(BM.kirin_rig(toy_rest_joints()))
    assert bmap.joints == {j: j for j in JOINT_NAMES}


@pytest.mark.parametrize("turn", [0.0, np.pi / 2])
def test_hand_built_rig_other_bone_counts(turn):
    rig, names = hand_rig(turn)
    bmap = BM.auto_bone_map(rig)
    _check_hand_map(bmap, names)
    rest = BM.rest_joints_from_rig(rig, bmap)
    # Kirin's hind paw (no bone of its own) sits at the tip of the 3-bone leg; root between the hips
    tip = rig.tails[rig.index[names["footL"]]]
    assert np.allclose(rest[JOINT_INDEX["LFootBack"]], tip)
    hips = 0.5 * (rig.heads[rig.index[names["femL"]]] + rig.heads[rig.index[names["femR"]]])
    assert np.allclose(rest[0], hips)
    drivers = BM.bone_drivers(rig, bmap)
    assert JOINT_NAMES[drivers[rig.index[names["scapL"]]]] == "spine3"       # the scapula rides on the withers
    assert JOINT_NAMES[drivers[rig.index[names["neck3"]]]] == "Neck"
    assert JOINT_NAMES[drivers[rig.index[names["ear_bL"]]]] == "LEar"


def test_deform_flags_and_detached_ik_feet():
    """Non-deforming helpers are left out; an IK foot control hanging from the armature joins the leg it ends."""
    rig, names = hand_rig()
    n = len(rig.names)
    extra_names = rig.names + ["ctrl", "ikL"]
    toe = rig.index[names["toeL"]]
    parents = np.r_[rig.parents, -1, -1]
    heads = np.vstack([rig.heads, [0, 0, 3.0], rig.heads[toe]])
    tails = np.vstack([rig.tails, [0, 0, 3.5], rig.tails[toe]])
    # the toe moves under the IK control, which is a second root (like the Quaternius IKFrontLeg/FF bones)
    parents[toe] = n + 1
    deform = np.r_[np.ones(n, bool), False, True]
    rig2 = BM.RigSkeleton(extra_names, parents, heads, tails, deform=deform)
    bmap = BM.auto_bone_map(rig2)
    assert bmap.joints["LFoot"] in ("ikL", names["toeL"]) and bmap.joints["LLeg3"] == names["metaL"]
    assert "ctrl" not in bmap.joints.values()


def test_refusals_one_sentence():
    rig, names = hand_rig()
    keep = [i for i, n in enumerate(rig.names) if not any(n == names[f"{b}{s}"] for b in ("scap", "hum", "rad",
                                                                                           "meta", "toe")
                                                               for s in "LR")]
    biped = _subset(rig, keep)
    with pytest.raises(KirinError, match="biped") as err:
        BM.auto_bone_map(biped)
    assert str(err.value).count(". ") == 0 and str(err.value).endswith(".")
    three = _subset(rig, [i for i, n in enumerate(rig.names) if n not in (names["scapL"], names["humL"], names["radL"],
                                                                         names["metaL"], names["toeL"])])
    with pytest.raises(KirinError, match="legs cannot be found"):
        BM.auto_bone_map(three)
    chain = BM.RigSkeleton([f"s{k}" for k in range(10)], np.arange(-1, 9), np.c_[np.zeros((10, 2)), np.arange(10)],
                           np.c_[np.zeros((10, 2)), np.arange(1, 11)])
    with pytest.raises(KirinError, match="legs cannot be found"):
        BM.auto_bone_map(chain)
    with pytest.raises(KirinError, match="cycle"):
        BM.RigSkeleton(["a", "b"], [1, 0], np.zeros((2, 3)), np.ones((2, 3)))
    bmap = BM.auto_bone_map(rig)
    bad = BM.BoneMap(joints={**bmap.joints, "RLeg1": None})
    with pytest.raises(KirinError, match="does not cover the legs"):
        BM.check_covers_legs(bad)
    with pytest.raises(KirinError, match="does not cover the legs"):
        clip_onto_rig(walk_clip(1.0), rig, bad)


def _subset(rig: BM.RigSkeleton, keep: list[int]) -> BM.RigSkeleton:
    new = {k: i for i, k in enumerate(keep)}
    return BM.RigSkeleton([rig.names[k] for k in keep], [new.get(int(rig.parents[k]), -1) for k in keep],
                          rig.heads[keep], rig.tails[keep])


def test_bone_map_json_round_trip_and_edits(tmp_path):
    rig, names = hand_rig()
    bmap = BM.auto_bone_map(rig)
    path = BM.write_bone_map(bmap, tmp_path / "m.json")
    back = BM.read_bone_map(path, rig)
    assert back.joints == bmap.joints and back.chains == bmap.chains
    data = json.loads(path.read_text())
    data["joints"]["Tail7"] = None                         # an artist's edit
    path.write_text(json.dumps(data))
    assert BM.read_bone_map(path, rig).joints["Tail7"] is None
    with pytest.raises(KirinError, match="does not have"):
        BM.bone_map_from_json({"root": "nope"}, rig)
    with pytest.raises(KirinError, match="not one of Kirin"):
        BM.bone_map_from_json({"hoof": names["toeL"]}, rig)
    with pytest.raises(KirinError, match="version"):
        BM.bone_map_from_json({"format": BM.FORMAT_NAME, "version": 99, "joints": {}}, rig)
    (tmp_path / "bad.json").write_text("{nope")
    with pytest.raises(KirinError, match="not readable JSON"):
        BM.read_bone_map(tmp_path / "bad.json", rig)
    plain = BM.bone_map_from_json({j: b for j, b in bmap.joints.items() if b}, rig)   # a plain {joint: bone} object
    assert plain.joints == bmap.joints
    named = {"skeleton": "SMAL-35", "bones": {j: b for j, b in bmap.joints.items() if b}}   # an export's naming map
    assert BM.bone_map_from_json(named, rig).joints == bmap.joints


@pytest.mark.parametrize("turn", [0.0, np.pi / 2])
def test_clip_onto_hand_built_rig(turn):
    rig, _ = hand_rig(turn)
    clip = walk_clip()
    if turn:                                               # the walk turned with the rig (it walks along +X)
        R = axis_angle_to_matrix(np.array([0.0, 0.0, turn]))
        rot = clip.rotation_matrices()
        rot[:, 0] = R @ rot[:, 0]
        clip = MotionClip.from_matrices(clip.fps, rot, clip.root_translation @ R.T, clip.rest_joints @ R.T)
    motion = clip_onto_rig(clip, rig)
    leg = leg_length(motion.kirin.rest_joints)
    slip_mean, slip_max = motion.foot_slip(rig)
    err = motion.pose_errors(rig)
    assert slip_mean / leg < 0.01 and err.max() / leg < 0.02, (slip_mean / leg, err.max() / leg)
    # bone lengths are the rig's own in every frame
    for b, p in enumerate(rig.parents):
        if p >= 0:
            d = np.linalg.norm(motion.heads[:, b] - motion.heads[:, p], axis=-1)
            assert np.allclose(d, np.linalg.norm(rig.heads[b] - rig.heads[p]), atol=1e-9)


def _rig_bvh_text(rig: BM.RigSkeleton, g_rot: np.ndarray, heads: np.ndarray, fps: float) -> str:
    """A BVH of any rig from world rotations (identity at rest) and head positions: the rig's own joints and
    names, Y-up file axes, ZXY Euler channels."""
    to_file = B.axis_conversion().T
    kids = [[] for _ in rig.names]
    for i, p in enumerate(rig.parents):
        if p >= 0:
            kids[p].append(i)
    root = int(np.nonzero(rig.parents < 0)[0][0])
    local = g_rot.copy()
    for i, p in enumerate(rig.parents):
        if p >= 0:
            local[:, i] = np.swapaxes(g_rot[:, p], -1, -2) @ g_rot[:, i]
    ang = np.rad2deg(np.unwrap(matrix_to_euler(to_file @ local @ to_file.T, "ZXY"), axis=0))
    lines, order = ["HIERARCHY"], []

    def emit(i: int, depth: int) -> None:
        pad = "  " * depth
        p = rig.parents[i]
        off = to_file @ (rig.heads[i] - (rig.heads[p] if p >= 0 else 0))
        lines.append(f"{pad}{'ROOT' if p < 0 else 'JOINT'} {rig.names[i]}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {off[0]:.9g} {off[1]:.9g} {off[2]:.9g}")
        chans = "Xposition Yposition Zposition " if p < 0 else ""
        lines.append(f"{pad}  CHANNELS {6 if p < 0 else 3} {chans}Zrotation Xrotation Yrotation")
        order.append(i)
        for c in kids[i]:
            emit(c, depth + 1)
        if not kids[i]:
            tip = to_file @ (rig.tails[i] - rig.heads[i])
            lines.extend([f"{pad}  End Site", f"{pad}  {{",
                          f"{pad}    OFFSET {tip[0]:.9g} {tip[1]:.9g} {tip[2]:.9g}", f"{pad}  }}"])
        lines.append(f"{pad}}}")

    emit(root, 0)
    lines += ["MOTION", f"Frames: {len(g_rot)}", f"Frame Time: {1.0 / fps:.9g}"]
    pos = heads[:, root] @ to_file.T
    for t in range(len(g_rot)):
        vals = list(pos[t]) + [v for i in order for v in ang[t, i]]
        lines.append(" ".join(f"{v:.9g}" for v in vals))
    return "\n".join(lines) + "\n"


def test_bvh_of_any_skeleton_through_the_automatic_map():
    """A take baked on the hand-built rig, written as a BVH of that rig (its names, its bone counts), reads back into
    a Kirin clip with the automatic map that poses Kirin's joints where the rig's mapped bones are."""
    rig, names = hand_rig()
    motion = clip_onto_rig(walk_clip(), rig)
    text = _rig_bvh_text(rig, motion.rotations, motion.heads, motion.fps)
    bvh = B.parse_bvh(text, "hand.bvh")
    clip = B.bvh_to_clip(bvh)
    assert clip.num_frames == motion.rotations.shape[0] and clip.fps == 20.0
    pos = clip.joint_positions()
    leg = leg_length(clip.rest_joints)
    idx = rig.index
    worst = 0.0
    for j, b in motion.bone_map.joints.items():
        if b and j != "root":
            worst = max(worst, float(np.linalg.norm(pos[:, JOINT_INDEX[j]] - motion.heads[:, idx[b]], axis=-1).max()))
    assert worst / leg < 0.03, worst / leg
    # the BVH's own rig maps like the rig it came from
    bvh_map = BM.auto_bone_map(bvh_rig(bvh)[0])
    assert {j: b for j, b in bvh_map.joints.items() if b} == {j: b for j, b in motion.bone_map.joints.items() if b}


@needs_quaternius
@pytest.mark.parametrize("species", ["Horse", "Wolf"])
def test_quaternius_rig_takes_kirin_walk(species):
    rig = BM.rig_from_gltf(data_dir() / f"{species}.glb")
    motion = clip_onto_rig(walk_clip(), rig)
    leg = leg_length(motion.kirin.rest_joints)
    slip_mean, _ = motion.foot_slip(rig)
    assert slip_mean / leg < 0.01
    assert motion.pose_errors(rig).max() / leg < 0.01


def test_rig_motion_back_to_a_kirin_clip():
    """A rig's animation read back into a Kirin clip (the GLB/FBX source path) poses Kirin's joints on the rig."""
    rig, _ = hand_rig()
    motion = clip_onto_rig(walk_clip(), rig)
    clip = rig_motion_to_clip(rig, motion.rotations, motion.heads, motion.fps, motion.bone_map)
    leg = leg_length(clip.rest_joints)
    err = np.linalg.norm(clip.joint_positions() - motion.kirin.joint_positions(), axis=-1)
    assert err.mean() / leg < 0.01 and err.max() / leg < 0.03
    with pytest.raises(KirinError, match="animation"):
        rig_motion_to_clip(rig, motion.rotations[:, :3], motion.heads, 20.0)


def _planted_tip_heights(motion, rig) -> np.ndarray:
    """Median height of each leg's tip over the frames its paw is planted (4,)."""
    tips = motion.paw_tips(rig)
    return np.array([np.median(tips[motion.contacts[:, f], f, 2]) for f in range(4)])


def test_rig_bound_mid_stride_stands_its_paws_on_one_floor():
    """A rig bound in a stride (one foreleg swung forward, a hind hoof lifted) takes a walk on its legs stood up:
    before, each paw's floor was where the bind pose held it, so the lifted hoof walked in the air."""
    from kirin_core.body.kinematics import forward_kinematics
    from kirin_core.body.model import load_default_model
    from kirin_core.motion.retarget import bind_stance
    model = load_default_model()
    rest = model.rest_joints(model.preset("horse"))
    pose = np.broadcast_to(np.eye(3), (35, 3, 3)).copy()
    pose[JOINT_INDEX["LLeg1"]] = axis_angle_to_matrix(np.radians([-30.0, 0.0, 0.0]))      # swung forward
    pose[JOINT_INDEX["LLegBack2"]] = axis_angle_to_matrix(np.radians([-50.0, 0.0, 0.0]))  # hock folded, hoof up
    bound = forward_kinematics(pose, rest)[1]
    assert bind_stance(rest, rest) is None and bind_stance(bound, rest) is not None
    standing, striding = BM.kirin_rig(rest), BM.kirin_rig(bound)
    clip = walk_clip()
    ref = clip_onto_rig(clip, standing)
    got = clip_onto_rig(clip, striding)
    leg = leg_length(ref.kirin.rest_joints)
    floor = _planted_tip_heights(ref, standing)
    heights = _planted_tip_heights(got, striding)
    assert np.abs(heights - floor).max() / leg < 0.01                  # each planted tip where the standing rig's is
    slip_mean, _ = got.foot_slip(striding)
    assert slip_mean / leg < 0.01


@needs_quaternius
def test_alpaca_bound_mid_stride_trots_without_slipping():
    """The Quaternius alpaca is bound mid-stride (a forefoot 0.84 leg lengths ahead of its shoulder, a hind hoof
    lifted): its trot slipped 1.0 % of leg length on average and 4.9 % at worst, the lifted hoof planted in the air."""
    from kirin_core.body.model import load_default_model
    from kirin_core.data.synth.engine import synthesize
    model = load_default_model()
    rest = model.rest_joints(model.preset("horse"))
    trot = synthesize([("trot", 4.0)], rest, category="horse", seed=0).clip
    rig = BM.rig_from_gltf(data_dir() / "Alpaca.glb")
    motion = clip_onto_rig(trot, rig)
    leg = leg_length(motion.kirin.rest_joints)
    slip_mean, slip_max = motion.foot_slip(rig)
    assert slip_mean / leg < 0.01 and slip_max / leg < 0.02
    heights = _planted_tip_heights(motion, rig)
    assert np.abs(heights - heights.min()).max() / leg < 0.01          # its hooves' tips on one floor
