"""BVH import/export (pure numpy) and the Euler/shortest-arc helpers it uses."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from kirin_core.body.rotations import (euler_to_matrix, matrix_to_euler, quat_to_matrix, random_rotations,
                                       rotation_between)
from kirin_core.body.skeleton import JOINT_INDEX, JOINT_NAMES, MAIN_CHILD, NUM_JOINTS, PARENTS, children
from kirin_core.errors import KirinError
from kirin_core.motion import bvh as B
from motion_helpers import smooth_clip
from toy_model import toy_rest_joints

ORDERS = ["".join(p) for p in itertools.permutations("XYZ")]


@pytest.mark.parametrize("order", ORDERS)
def test_euler_round_trip(order):
    rng = np.random.default_rng(0)
    r = random_rotations((500,), rng)
    np.testing.assert_allclose(euler_to_matrix(matrix_to_euler(r, order), order), r, atol=1e-12)
    a = rng.uniform(-3, 3, (40, 3))
    a[:, 1] = np.pi / 2 * np.sign(rng.normal(size=40))                      # gimbal lock
    r = euler_to_matrix(a, order)
    np.testing.assert_allclose(euler_to_matrix(matrix_to_euler(r, order), order), r, atol=1e-12)


def test_euler_is_intrinsic_in_listed_order():
    a = np.array([0.3, -0.5, 1.1])
    rz, rx, ry = (euler_to_matrix(np.array(v), "XYZ") for v in ([0, 0, a[0]], [a[1], 0, 0], [0, a[2], 0]))
    np.testing.assert_allclose(euler_to_matrix(a, "ZXY"), rz @ rx @ ry, atol=1e-15)


def test_rotation_between():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    b[0] = -2 * a[0]
    r = rotation_between(a, b)
    got = np.einsum("nab,nb->na", r, a)
    np.testing.assert_allclose(got / np.linalg.norm(got, axis=1, keepdims=True),
                               b / np.linalg.norm(b, axis=1, keepdims=True), atol=1e-12)
    np.testing.assert_allclose(rotation_between(np.zeros(3), np.ones(3)), np.eye(3))


def _max_err(a, b) -> float:
    return float(np.linalg.norm(a.joint_positions() - b.joint_positions(), axis=-1).max())


@pytest.mark.parametrize("order, forward, up", [("ZXY", "-Z", "Y"), ("XYZ", "-Z", "Y"), ("YZX", "Y", "Z")])
def test_own_bvh_round_trip(tmp_path, order, forward, up):
    clip = smooth_clip(21, num_frames=80, joint_amp=0.9, turn_rate=1.5)
    path = B.write_bvh(clip, tmp_path / "c.bvh", euler_order=order, axis_forward=forward, axis_up=up)
    L = clip.body_length()
    for rest in (None, clip.rest_joints):
        back = B.import_bvh(path, rest_joints=rest, axis_forward=forward, axis_up=up)
        assert back.num_frames == clip.num_frames and back.fps == pytest.approx(clip.fps)
        assert _max_err(back, clip) < 1e-6 * L
        ang = np.linalg.norm(quat_to_matrix(back.rotations) - clip.rotation_matrices(), axis=(-2, -1))
        assert ang.max() < 1e-6
    with pytest.raises(KirinError, match="already exists"):
        B.write_bvh(clip, path)


def test_fps_survives_the_frame_time():
    for fps in (30.0, 24.0, 20.0, 60.0, 12.5):
        clip = smooth_clip(0, num_frames=3, fps=fps)
        assert B.bvh_to_clip(B.parse_bvh(B.clip_to_bvh_text(clip))).fps == fps


def test_export_layout():
    clip = smooth_clip(22, num_frames=3)
    bvh = B.parse_bvh(B.clip_to_bvh_text(clip))
    joints = [j for j in bvh.joints if not j.end_site]
    assert sorted(j.name for j in joints) == sorted(JOINT_NAMES)
    assert joints[0].name == "root" and joints[0].channels[:3] == ["Xposition", "Yposition", "Zposition"]
    assert all(j.channels == ["Zrotation", "Xrotation", "Yrotation"] for j in joints[1:])
    assert bvh.motion.shape == (3, 6 + 34 * 3)
    by_name = {j.name: j for j in joints}
    for j, p in enumerate(PARENTS[1:], start=1):
        assert bvh.joints[by_name[JOINT_NAMES[j]].parent].name == JOINT_NAMES[p]
    # Y up, the animal faces +Z in the file: the head is at +Z of the tail, the ears above the feet
    rest = bvh.rest_positions()
    idx = {n: k for k, n in enumerate(bvh.names)}
    assert rest[idx["Mouth"], 2] > rest[idx["Tail1"], 2] + 0.5
    assert rest[idx["LEar"], 1] > rest[idx["LFoot"], 1] + 0.5
    assert rest[idx["LFoot"], 0] > 0                       # the animal's left stays +X


def _foreign_bvh_text(seed: int = 0, frames: int = 30) -> tuple[str, dict[str, str]]:
    """A Y-up, centimetre BVH of another rig: other names, an extra joint inside each front shin, rest bones at other
    angles than ours, channels in mixed orders (root positions Z X Y), animated with random rotations."""
    rng = np.random.default_rng(seed)
    rest = toy_rest_joints() * np.array([1.1, 1.3, 0.9])        # other proportions
    to_file = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # Kirin → Y-up file
    kids = children()
    lines, columns = ["HIERARCHY"], []
    orders = ["XYZ", "ZYX", "YXZ"]

    def bent(v: np.ndarray) -> np.ndarray:                    # their rest bone directions differ from ours
        return euler_to_matrix(rng.uniform(-0.3, 0.3, 3), "XYZ") @ v

    def emit(name: str, off: np.ndarray, depth: int, root: bool, sub) -> None:
        pad = "  " * depth
        order = orders[len(columns) % 3]
        chans = [f"{a}rotation" for a in order]
        if root:
            chans = ["Zposition", "Xposition", "Yposition"] + chans
        columns.append((name, chans))
        lines.extend([f"{pad}{'ROOT' if root else 'JOINT'} Bip_{name}", f"{pad}{{",
                      f"{pad}  OFFSET {' '.join(f'{100 * v:.6f}' for v in to_file @ off)}",
                      f"{pad}  CHANNELS {len(chans)} {' '.join(chans)}"])
        sub(depth + 1)
        lines.append(f"{pad}}}")

    def joint(j: int, depth: int, off: np.ndarray) -> None:
        def sub(d: int) -> None:
            if not kids[j]:
                lines.extend([f"{'  ' * d}End Site", f"{'  ' * d}{{", f"{'  ' * d}  OFFSET 0 2 0", f"{'  ' * d}}}"])
            for c in kids[j]:
                o = bent(rest[c] - rest[j])
                if JOINT_NAMES[c] in ("LLeg3", "RLeg3"):      # split this bone with an extra joint
                    def extra(d2: int, c=c, o=o) -> None:
                        joint(c, d2, 0.5 * o)
                    emit(f"{JOINT_NAMES[c]}_twist", 0.5 * o, d, False, extra)
                else:
                    joint(c, d, o)
        emit(JOINT_NAMES[j], off, depth, j == 0, sub)

    joint(0, 0, np.zeros(3))
    n_ch = sum(len(c) for _, c in columns)
    motion = np.zeros((frames, n_ch))
    col = 0
    t = np.arange(frames) / 20.0
    for name, chans in columns:
        for ch in chans:
            if ch.endswith("position"):
                base = {"X": 10.0, "Y": 65.0, "Z": 0.0}[ch[0]]
                motion[:, col] = base + (150.0 * t if ch[0] == "Z" else 3.0 * np.sin(4 * t))
            else:
                motion[:, col] = rng.uniform(-40, 40) * np.sin(rng.uniform(1, 4) * t + rng.uniform(0, 6))
            col += 1
    lines += ["MOTION", f"Frames: {frames}", "Frame Time: 0.05"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in motion]
    bone_map = {n: f"Bip_{n}" for n in JOINT_NAMES}
    return "\n".join(lines) + "\n", bone_map


def test_retarget_foreign_rig_bones_follow_theirs():
    text, bone_map = _foreign_bvh_text()
    bvh = B.parse_bvh(text, "foreign.bvh")
    rest = toy_rest_joints()
    clip = B.bvh_to_clip(bvh, bone_map, rest_joints=rest)
    ours = clip.joint_positions()
    _, their = bvh.forward_kinematics()
    conv = B.axis_conversion()
    their = their @ conv.T
    idx = {n: k for k, n in enumerate(bvh.names)}
    # every mapped bone points where theirs points, at every frame
    for j in range(NUM_JOINTS):
        kids = children()[j]
        if not kids:
            continue
        c = JOINT_INDEX[MAIN_CHILD[JOINT_NAMES[j]]] if JOINT_NAMES[j] in MAIN_CHILD else kids[0]
        d_ours = ours[:, c] - ours[:, j]
        d_theirs = their[:, idx[bone_map[JOINT_NAMES[c]]]] - their[:, idx[bone_map[JOINT_NAMES[j]]]]
        cos = np.sum(d_ours * d_theirs, -1) / np.linalg.norm(d_ours, axis=-1) / np.linalg.norm(d_theirs, axis=-1)
        assert cos.min() > 1 - 1e-9, JOINT_NAMES[j]
    # root motion scaled by the leg-length ratio (cm → m and proportions)
    s = B.leg_length_ratio(rest, bvh.rest_positions() @ conv.T,
                           np.array([idx[bone_map[n]] for n in JOINT_NAMES]))
    assert 0.005 < s < 0.02
    np.testing.assert_allclose(clip.root_positions(), s * their[:, idx["Bip_root"]], atol=1e-9)
    # the root walks forward (file +Z → our −Y) at 1.5 m/s × s/0.01
    assert clip.root_positions()[-1, 1] < clip.root_positions()[0, 1] - 0.5


def test_unmapped_joints_inherit_identity():
    text, full = _foreign_bvh_text(1)
    part = {k: v for k, v in full.items() if k in ("root", "LLeg1", "LLeg2", "LLeg3", "LFoot", "Neck")}
    clip = B.bvh_to_clip(B.parse_bvh(text), part, rest_joints=toy_rest_joints())
    rot = clip.rotation_matrices()
    for name in JOINT_NAMES:
        if name not in part:
            np.testing.assert_allclose(rot[:, JOINT_INDEX[name]], np.broadcast_to(np.eye(3), rot[:, 0].shape),
                                       atol=1e-12)
    assert np.abs(rot[:, JOINT_INDEX["LLeg2"]] - np.eye(3)).max() > 0.05
    with pytest.raises(KirinError, match="unmapped"):
        B.bvh_to_clip(B.parse_bvh(text), part)


def _assert_one_sentence(err):
    msg = str(err.value)
    assert msg and "\n" not in msg and "Traceback" not in msg


def test_bad_bvh_input(tmp_path):
    good = B.clip_to_bvh_text(smooth_clip(23, num_frames=10))
    cases = {
        "truncated_motion.bvh": (good[: int(len(good) * 0.8)].rsplit("\n", 2)[0] + "\n", "truncated"),
        "truncated_hierarchy.bvh": (good[:1500], "corrupt or truncated"),
        "garbage.bvh": ("hello world\n", "not a valid BVH"),
        "empty.bvh": ("", "not a valid BVH"),
        "mismatch.bvh": (good.rstrip("\n") + " 1.0\n", "channel count mismatch"),
        "badchannel.bvh": (good.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 3 Zrot Xrot Yrot", 1),
                           "channel name"),
        "badnumber.bvh": (good.replace("Frame Time: 0.05", "Frame Time: fast"), "frame time"),
        "zeroframes.bvh": (good.replace("Frames: 10", "Frames: 0"), "0 frames"),
        "nan.bvh": (good.replace("OFFSET 0 0.02 0.08", "OFFSET 0 nan 0.08", 1), "OFFSET number"),
    }
    for name, (text, msg) in cases.items():
        p = tmp_path / name
        p.write_text(text)
        with pytest.raises(KirinError, match=msg) as err:
            B.import_bvh(p)
        _assert_one_sentence(err)
    (tmp_path / "bin.bvh").write_bytes(b"\x00\x01PK\x03\x04" * 10)
    with pytest.raises(KirinError, match="binary"):
        B.read_bvh(tmp_path / "bin.bvh")
    with pytest.raises(KirinError, match="does not exist"):
        B.read_bvh(tmp_path / "none.bvh")


def test_unknown_skeleton_and_bad_bone_maps():
    text, bone_map = _foreign_bvh_text(2, frames=3)
    bvh = B.parse_bvh(text, "foreign.bvh")
    assert B.bvh_to_clip(bvh).num_frames == 3       # another quadruped skeleton: the automatic bone map reads it
    snake = "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation " \
            "Yrotation\n" + "".join(f" JOINT j{k}\n {{\n OFFSET 0 0 10\n CHANNELS 3 Zrotation Xrotation Yrotation\n"
                                    for k in range(9)) + " End Site\n {\n OFFSET 0 0 10\n }\n" + " }\n" * 9 + \
            "}\nMOTION\nFrames: 1\nFrame Time: 0.05\n" + " ".join(["0"] * 33) + "\n"
    with pytest.raises(KirinError, match="legs cannot be found") as err:     # not a quadruped: one sentence
        B.bvh_to_clip(B.parse_bvh(snake, "snake.bvh"))
    _assert_one_sentence(err)
    with pytest.raises(KirinError, match="does not have"):
        B.bvh_to_clip(bvh, {**bone_map, "Head": "Bip_Nope"}, rest_joints=toy_rest_joints())
    with pytest.raises(KirinError, match="not one of Kirin"):
        B.bvh_to_clip(bvh, {**bone_map, "Hoof": "Bip_Head"}, rest_joints=toy_rest_joints())
    with pytest.raises(KirinError, match="'root'"):
        B.bvh_to_clip(bvh, {"Head": "Bip_Head"}, rest_joints=toy_rest_joints())
    with pytest.raises(KirinError, match="Euler order"):
        B.clip_to_bvh_text(smooth_clip(0, num_frames=2), euler_order="XXY")
