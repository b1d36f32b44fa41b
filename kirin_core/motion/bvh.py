"""BVH import and export (DESIGN.md §4: studios and engines take BVH).

BVH semantics used here (those of Blender's importer and of most tools):

* A joint's global transform is ``G_j = G_parent · [R_j | t_j]``: ``t_j`` is its OFFSET, or — when the joint has
  position channels — the channel values (they *replace* the offset, as Blender and most readers do; for a root with
  OFFSET 0 0 0 both readings agree). ``R_j`` is the product of the rotation channels *in the order they are listed*
  (``Zrotation Xrotation Yrotation`` → ``Rz · Rx · Ry``, degrees). In the rest pose (all channels zero) every joint
  frame is aligned with the file's axes — the same convention as Kirin's SMAL joints, so a Kirin local rotation is a
  BVH local rotation up to the change of axes.
* Axes: a BVH file is read and written with Blender's importer defaults, ``axis_forward='-Z', axis_up='Y'``: the
  file's Y is our Z (up) and the file's −Z is our +Y, i.e. ``ours = (x, −z, y)``. Our animal faces −Y, so in the file
  it faces +Z with Y up — the usual BVH convention — and Blender's ``bpy.ops.import_anim.bvh`` with its defaults puts
  every joint exactly where Kirin's FK puts it (tested in ``tests/bpy/test_bvh_blender.py``). ``axis_up='Z'``
  (with ``axis_forward='Y'``) reads/writes Z-up files without conversion.

Export (:func:`write_bvh`): our 35 joint names and hierarchy; OFFSETs from the clip's rest joints; the root has 6
channels (``Xposition Yposition Zposition`` then the rotations) and OFFSET 0 0 0 (its channels hold its absolute
position, so additive and replacing readers agree); every other joint has 3 rotation channels; Euler order
``ZXY`` by default (``Zrotation Xrotation Yrotation``, any permutation of XYZ may be asked for), angles unwrapped
over time; leaves get an End Site half their parent bone long.

Import (:func:`read_bvh` parses any BVH: hierarchy, offsets, channels in any order and number, End Sites;
:func:`bvh_to_clip` retargets it onto the 35 joints with :func:`kirin_core.motion.retarget.retarget_global_motion`,
the one retargeter, shared with the glTF clips). FK runs in the file's own skeleton; then, for each of our
joints j mapped to their joint b by the bone map (``{our_joint: their_joint}``), the global rotation is

    ``G_j(t) = S_j(t) · A_b(t) · A_b(rest)ᵀ · Q_j``

where ``A_b`` is their global rotation (axes converted), ``A_b(rest)`` its value in their rest pose (identity for
the zero-channel pose, or the pose of ``rest_frame``), ``Q_j`` the shortest-arc rotation that turns our rest bone
direction (j → the first mapped joint down our main chain) onto theirs (b → that joint's partner) — so rest poses
that differ (their bones at other angles than ours) still make our bones follow theirs — and ``S_j(t)`` a
shortest-arc correction of the bone direction at frame t (the identity when their bone is a single segment; it
matters when they have extra joints in between). Joints without a mapped bone inherit their parent's global rotation
(identity local rotation). Local rotations are ``R_j = G_parentᵀ · G_j``. The root's world position is their mapped
root's position times ``scale`` — by default the leg-length ratio (our mean hip-to-foot distance over theirs, over
the legs whose hip and foot are both mapped), or the file's own units when the rest joints come from the file.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..body.rotations import axis_angle_to_matrix, matrix_to_euler
from ..body.skeleton import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS, PARENTS, children
from ..errors import KirinError
from ..fileio import atomic_path, read_bytes
from .clip import MotionClip
from .retarget import LEGS, leg_length_ratio, retarget_global_motion  # noqa: F401  (LEGS, leg_length_ratio: re-exported)

_POS = ("xposition", "yposition", "zposition")
_ROT = ("xrotation", "yrotation", "zrotation")
_CANON = {c.lower(): c for c in ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")}
_AXES = {"X": np.array([1.0, 0, 0]), "Y": np.array([0, 1.0, 0]), "Z": np.array([0, 0, 1.0])}

# ---- the parsed file ----------------------------------------------------------------------------------------
@dataclass
class BvhJoint:
    name: str
    parent: int                       # index into Bvh.joints, -1 for a root
    offset: np.ndarray                # (3,) in the file's axes and units
    channels: list[str] = field(default_factory=list)   # canonical names, in file order
    channel_start: int = 0            # column of the first channel in the MOTION block
    end_site: bool = False


@dataclass
class Bvh:
    joints: list[BvhJoint]
    frame_time: float
    motion: np.ndarray                # (F, C) channel values, degrees for rotations
    source: str = "BVH"

    @property
    def names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def parents(self) -> np.ndarray:
        return np.array([j.parent for j in self.joints], dtype=np.int64)

    @property
    def num_frames(self) -> int:
        return int(self.motion.shape[0])

    @property
    def fps(self) -> float:
        """Frames per second (snapped to a whole number when the frame time is a rounded 1/n)."""
        fps = 1.0 / self.frame_time
        return float(round(fps)) if abs(fps - round(fps)) < 1e-6 * fps else fps

    def local_transforms(self, frames: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Local rotations (F, J, 3, 3) and translations (F, J, 3) of every joint (End Sites included)."""
        m = self.motion if frames is None else self.motion[frames]
        n_f, n_j = m.shape[0], len(self.joints)
        rot = np.broadcast_to(np.eye(3), (n_f, n_j, 3, 3)).copy()
        trans = np.broadcast_to(np.stack([j.offset for j in self.joints]), (n_f, n_j, 3)).copy()
        for k, joint in enumerate(self.joints):
            has_pos = False
            for c, name in enumerate(joint.channels):
                col = m[:, joint.channel_start + c]
                low = name.lower()
                if low in _POS:
                    if not has_pos:
                        trans[:, k] = 0.0          # position channels replace the offset (Blender's reading)
                        has_pos = True
                    trans[:, k, _POS.index(low)] = col
                else:
                    axis = _AXES[name[0].upper()] * np.deg2rad(col)[:, None]
                    rot[:, k] = rot[:, k] @ axis_angle_to_matrix(axis)
        return rot, trans

    def forward_kinematics(self, frames: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Global rotations (F, J, 3, 3) and positions (F, J, 3) in the file's own axes and units."""
        rot, trans = self.local_transforms(frames)
        g_rot = np.empty_like(rot)
        g_pos = np.empty_like(trans)
        for k, joint in enumerate(self.joints):
            p = joint.parent
            if p < 0:
                g_rot[:, k], g_pos[:, k] = rot[:, k], trans[:, k]
            else:
                g_rot[:, k] = g_rot[:, p] @ rot[:, k]
                g_pos[:, k] = g_pos[:, p] + np.einsum("fab,fb->fa", g_rot[:, p], trans[:, k])
        return g_rot, g_pos

    def rest_positions(self) -> np.ndarray:
        """(J, 3) joint positions in the zero-channel rest pose (offsets only)."""
        pos = np.zeros((len(self.joints), 3))
        for k, joint in enumerate(self.joints):
            pos[k] = joint.offset if joint.parent < 0 else pos[joint.parent] + joint.offset
        return pos


# ---- parsing ------------------------------------------------------------------------------------------------
_TOKEN = re.compile(r"\{|\}|[^\s{}]+")


class _Tokens:
    def __init__(self, text: str, where: str):
        self.toks = _TOKEN.findall(text)
        self.i = 0
        self.where = where

    def fail(self, what: str) -> KirinError:
        got = self.toks[self.i] if self.i < len(self.toks) else "the end of the file"
        return KirinError(f"{self.where} is not a valid BVH file: expected {what} but found {got!r} "
                          f"(the file is corrupt or truncated).")

    def next(self, what: str) -> str:
        if self.i >= len(self.toks):
            raise self.fail(what)
        tok = self.toks[self.i]
        self.i += 1
        return tok

    def expect(self, word: str) -> None:
        tok = self.next(repr(word))
        if tok.upper() != word.upper():
            self.i -= 1
            raise self.fail(repr(word))

    def number(self, what: str) -> float:
        tok = self.next(what)
        try:
            val = float(tok)
        except ValueError:
            self.i -= 1
            raise self.fail(what) from None
        if not np.isfinite(val):
            self.i -= 1
            raise self.fail(what)
        return val

    def name_until_brace(self) -> str:
        parts = []
        while self.i < len(self.toks) and self.toks[self.i] != "{":
            parts.append(self.toks[self.i])
            self.i += 1
        if not parts:
            raise self.fail("a joint name")
        return " ".join(parts)


def parse_bvh(text: str, where: str = "The BVH") -> Bvh:
    """Parse BVH text; every problem is one KirinError sentence."""
    parts = re.split(r"\b(MOTION)\b", text, maxsplit=1)
    head, sep, tail = parts if len(parts) == 3 else (text, "", "")
    tk = _Tokens(head, where)
    tk.expect("HIERARCHY")
    joints: list[BvhJoint] = []
    n_channels = 0

    def parse_joint(parent: int) -> None:
        nonlocal n_channels
        name = tk.name_until_brace()
        tk.expect("{")
        tk.expect("OFFSET")
        offset = np.array([tk.number("an OFFSET number") for _ in range(3)])
        joint = BvhJoint(name=name, parent=parent, offset=offset, channel_start=n_channels)
        idx = len(joints)
        joints.append(joint)
        if tk.i < len(tk.toks) and tk.toks[tk.i].upper() == "CHANNELS":
            tk.i += 1
            count = tk.number("a channel count")
            if count != int(count) or not 0 <= count <= 6:
                tk.i -= 1
                raise tk.fail("a channel count from 0 to 6")
            for _ in range(int(count)):
                ch = tk.next("a channel name")
                if ch.lower() not in _CANON:
                    tk.i -= 1
                    raise tk.fail("a channel name (Xposition … Zrotation)")
                joint.channels.append(_CANON[ch.lower()])
            if len({c.lower() for c in joint.channels}) != len(joint.channels):
                raise KirinError(f"{where} is not a valid BVH file: joint {name!r} lists a channel twice.")
            n_channels += len(joint.channels)
        while True:
            tok = tk.next("JOINT, End Site or '}'")
            up = tok.upper()
            if up == "JOINT":
                parse_joint(idx)
            elif up == "END":
                tk.expect("Site")
                tk.expect("{")
                tk.expect("OFFSET")
                end_off = np.array([tk.number("an OFFSET number") for _ in range(3)])
                tk.expect("}")
                joints.append(BvhJoint(name=f"{name}_end", parent=idx, offset=end_off, channel_start=n_channels,
                                       end_site=True))
            elif tok == "}":
                return
            else:
                tk.i -= 1
                raise tk.fail("JOINT, End Site or '}'")

    tk.expect("ROOT")
    parse_joint(-1)
    if tk.i < len(tk.toks):
        if tk.toks[tk.i].upper() == "ROOT":
            raise KirinError(f"{where} has several ROOT skeletons; Kirin reads BVH files with one skeleton.")
        raise tk.fail("MOTION")
    if not sep:
        raise KirinError(f"{where} is not a valid BVH file: it has no MOTION section (the file is corrupt or "
                         f"truncated).")
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise KirinError(f"{where} names two joints {dup!r}; BVH joint names must be unique.")

    # MOTION: "Frames: N", "Frame Time: dt", then N lines of n_channels numbers.
    lines = tail.splitlines()
    n_frames, frame_time, body_start = None, None, len(lines)
    content = [(k, ln.strip()) for k, ln in enumerate(lines) if ln.strip()]
    if len(content) >= 2:
        mf = re.match(r"(?i)^frames\s*:\s*(\S+)$", content[0][1])
        mt = re.match(r"(?i)^frame\s+time\s*:\s*(\S+)$", content[1][1])
        if mf and mt:
            try:
                n_frames = int(mf.group(1))
            except ValueError:
                raise KirinError(f"{where} has a frame count {mf.group(1)!r} that is not a whole number.") from None
            try:
                frame_time = float(mt.group(1))
            except ValueError:
                raise KirinError(f"{where} has a frame time {mt.group(1)!r} that is not a number.") from None
            body_start = content[1][0] + 1
    if n_frames is None or frame_time is None:
        raise KirinError(f"{where} is not a valid BVH file: its MOTION section lacks 'Frames:' or 'Frame Time:'.")
    if n_frames < 1:
        raise KirinError(f"{where} has {n_frames} frames; a motion needs at least one.")
    if not np.isfinite(frame_time) or frame_time <= 0:
        raise KirinError(f"{where} has a frame time of {frame_time}; it must be a positive number of seconds.")
    rows = [ln.split() for ln in lines[body_start:] if ln.strip()]
    if len(rows) < n_frames:
        raise KirinError(f"{where} declares {n_frames} frames but holds {len(rows)} (the file is truncated).")
    if len(rows) > n_frames:
        raise KirinError(f"{where} declares {n_frames} frames but holds {len(rows)} lines of motion.")
    for k, row in enumerate(rows):
        if len(row) != n_channels:
            raise KirinError(f"{where} has {len(row)} values on motion line {k + 1} but its hierarchy declares "
                             f"{n_channels} channels (channel count mismatch).")
    try:
        motion = np.array(rows, dtype=np.float64).reshape(n_frames, n_channels)
    except ValueError:
        raise KirinError(f"{where} has motion values that are not numbers (the file is corrupt).") from None
    if not np.all(np.isfinite(motion)):
        raise KirinError(f"{where} has NaN or infinite motion values.")
    return Bvh(joints=joints, frame_time=frame_time, motion=motion, source=where)


def read_bvh(path: str | os.PathLike) -> Bvh:
    """Read and parse a BVH file."""
    path = Path(path)
    raw = read_bytes(path, "BVH")
    if b"\x00" in raw[:4096]:
        raise KirinError(f"{path} is not a BVH file (it is binary).")
    return parse_bvh(raw.decode("utf-8", errors="replace"), where=str(path))


# ---- axes ---------------------------------------------------------------------------------------------------
def _axis_vector(label: str) -> np.ndarray:
    s = label.strip().upper()
    sign = -1.0 if s.startswith("-") else 1.0
    key = s.lstrip("+-")
    if key not in _AXES:
        raise KirinError(f"{label!r} is not an axis; use X, Y, Z, -X, -Y or -Z.")
    return sign * _AXES[key]


def axis_conversion(axis_forward: str = "-Z", axis_up: str = "Y") -> np.ndarray:
    """(3, 3) matrix taking file coordinates to Kirin's, with Blender's meaning: the file's ``axis_forward`` becomes
    +Y and its ``axis_up`` becomes +Z (Blender's ``axis_conversion(from_forward, from_up)``)."""
    f, u = _axis_vector(axis_forward), _axis_vector(axis_up)
    if abs(float(f @ u)) > 0.5:
        raise KirinError(f"The forward axis {axis_forward!r} and up axis {axis_up!r} must be different axes.")
    src = np.stack([np.cross(f, u), f, u], axis=1)     # columns: file vectors that become X, Y, Z
    return src.T


# ---- export -------------------------------------------------------------------------------------------------
def _dfs_order() -> list[int]:
    kids = children()
    order, stack = [], [0]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(kids[j]))
    return order


def _fmt(x: float) -> str:
    s = f"{x:.9g}"
    return "0" if s == "-0" else s


def clip_to_bvh_text(clip: MotionClip, euler_order: str = "ZXY", axis_forward: str = "-Z", axis_up: str = "Y") -> str:
    """The BVH text of a clip (see the module docstring for the conventions)."""
    order = euler_order.upper()
    if sorted(order) != ["X", "Y", "Z"]:
        raise KirinError(f"{euler_order!r} is not an Euler order; use a permutation of XYZ such as ZXY.")
    to_file = axis_conversion(axis_forward, axis_up).T          # Kirin → file
    rest = clip.rest_joints @ to_file.T
    rot = to_file @ clip.rotation_matrices() @ to_file.T         # (T, 35, 3, 3) local rotations in file axes
    angles = np.rad2deg(np.unwrap(matrix_to_euler(rot, order), axis=0))
    root_pos = clip.root_positions() @ to_file.T
    kids = children()
    rot_channels = " ".join(f"{a}rotation" for a in order)
    lines = ["HIERARCHY"]

    def write(j: int, depth: int) -> None:
        pad = "\t" * depth
        p = PARENTS[j]
        off = np.zeros(3) if p < 0 else rest[j] - rest[p]
        lines.append(f"{pad}{'ROOT' if p < 0 else 'JOINT'} {JOINT_NAMES[j]}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}\tOFFSET {' '.join(_fmt(v) for v in off)}")
        if p < 0:
            lines.append(f"{pad}\tCHANNELS 6 Xposition Yposition Zposition {rot_channels}")
        else:
            lines.append(f"{pad}\tCHANNELS 3 {rot_channels}")
        for c in kids[j]:
            write(c, depth + 1)
        if not kids[j]:
            tip = 0.5 * off if np.linalg.norm(off) > 1e-9 else np.array([0.0, 0.01, 0.0])
            lines.append(f"{pad}\tEnd Site")
            lines.append(f"{pad}\t{{")
            lines.append(f"{pad}\t\tOFFSET {' '.join(_fmt(v) for v in tip)}")
            lines.append(f"{pad}\t}}")
        lines.append(f"{pad}}}")

    write(0, 0)
    lines += ["MOTION", f"Frames: {clip.num_frames}", f"Frame Time: {_fmt(1.0 / clip.fps)}"]
    dfs = _dfs_order()
    for t in range(clip.num_frames):
        vals = list(root_pos[t]) + [v for j in dfs for v in angles[t, j]]
        lines.append(" ".join(_fmt(v) for v in vals))
    return "\n".join(lines) + "\n"


def write_bvh(clip: MotionClip, path: str | os.PathLike, overwrite: bool = False, euler_order: str = "ZXY",
              axis_forward: str = "-Z", axis_up: str = "Y") -> Path:
    """Write a clip as a BVH file, atomically (an existing file is only replaced with ``overwrite``)."""
    text = clip_to_bvh_text(clip, euler_order, axis_forward, axis_up)
    with atomic_path(path, overwrite) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


# ---- import / retarget --------------------------------------------------------------------------------------
def identity_bone_map(bvh: Bvh) -> dict[str, str] | None:
    """Our name → their name when the file carries Kirin's 35 joint names (case-insensitive), else None."""
    lookup = {n.lower(): n for n in bvh.names}
    if all(n.lower() in lookup for n in JOINT_NAMES):
        return {n: lookup[n.lower()] for n in JOINT_NAMES}
    return None


def bvh_to_clip(bvh: Bvh, bone_map: dict[str, str] | None = None, rest_joints: np.ndarray | None = None,
                axis_forward: str = "-Z", axis_up: str = "Y", scale: float | None = None,
                rest_frame: int | None = None, beta: np.ndarray | None = None, **meta) -> MotionClip:
    """Retarget a parsed BVH onto the 35 joints (method in the module docstring).

    bone_map: ``{our_joint: their_joint}``; None: Kirin's joint names when the file has them, else the automatic
    bone map of :mod:`kirin_core.motion.bone_map` (any quadruped skeleton; the clip keeps the file's proportions
    and units unless ``rest_joints``/``scale`` say otherwise; ``rest_frame`` is not used then).
    rest_joints: the skeleton to put the motion on (e.g. the template's); None takes it from the file's rest pose,
    which needs every one of our joints mapped. scale: their units → ours (default: the leg-length ratio when
    ``rest_joints`` is given, else 1). rest_frame: a frame of the file to use as their rest pose instead of the
    zero-channel pose.
    """
    where = bvh.source
    if bone_map is None:
        bone_map = identity_bone_map(bvh)
        if bone_map is None:               # any other skeleton: the automatic bone map (kirin_core.motion.bone_map)
            meta.setdefault("source", where)
            from .retarget import bvh_rig, clip_onto_skeleton, rig_motion_to_clip
            rig, g_rot, g_pos = bvh_rig(bvh, axis_forward, axis_up)
            clip = rig_motion_to_clip(rig, g_rot, g_pos, bvh.fps, beta=beta, where=where, **meta)
            if rest_joints is not None or scale is not None:
                target = clip.rest_joints * (scale or 1.0) if rest_joints is None else np.asarray(rest_joints)
                rot, root = clip_onto_skeleton(clip, target)
                clip = MotionClip.from_matrices(clip.fps, rot, root, target, beta=beta, **meta)
            return clip
    unknown_ours = [k for k in bone_map if k not in JOINT_INDEX]
    if unknown_ours:
        raise KirinError(f"The bone map names {unknown_ours[0]!r}, which is not one of Kirin's {NUM_JOINTS} joints.")
    index = {n: k for k, n in enumerate(bvh.names)}
    missing = [v for v in bone_map.values() if v not in index]
    if missing:
        raise KirinError(f"The bone map names the joint {missing[0]!r}, which {where} does not have.")
    if "root" not in bone_map:
        raise KirinError("The bone map must map Kirin's 'root' joint to the file's hip or root joint.")
    theirs = np.full(NUM_JOINTS, -1, dtype=np.int64)
    for ours, their in bone_map.items():
        theirs[JOINT_INDEX[ours]] = index[their]
    conv = axis_conversion(axis_forward, axis_up)
    g_rot, g_pos = bvh.forward_kinematics()
    g_rot = conv @ g_rot @ conv.T
    g_pos = g_pos @ conv.T
    if rest_frame is None:
        r_rot = np.broadcast_to(np.eye(3), (len(bvh.joints), 3, 3))
        r_pos = bvh.rest_positions() @ conv.T
    else:
        if not 0 <= rest_frame < bvh.num_frames:
            raise KirinError(f"The rest frame {rest_frame} is outside the file's {bvh.num_frames} frames.")
        r_rot, r_pos = g_rot[rest_frame], g_pos[rest_frame]

    local, root_translation, rest, _ = retarget_global_motion(g_rot, g_pos, r_rot, r_pos, theirs, rest_joints,
                                                              scale, where)
    meta.setdefault("source", where)
    return MotionClip.from_matrices(bvh.fps, local, root_translation, rest, beta=beta, **meta)


def import_bvh(path: str | os.PathLike, bone_map: dict[str, str] | None = None,
               rest_joints: np.ndarray | None = None, **kwargs) -> MotionClip:
    """Read a BVH file and retarget it onto the 35 joints (:func:`bvh_to_clip`'s options)."""
    kwargs.setdefault("name", Path(path).stem)
    return bvh_to_clip(read_bvh(path), bone_map, rest_joints, **kwargs)


__all__ = ["Bvh", "BvhJoint", "LEGS", "axis_conversion", "bvh_to_clip", "clip_to_bvh_text", "identity_bone_map",
           "import_bvh", "leg_length_ratio", "parse_bvh", "read_bvh", "write_bvh"]
