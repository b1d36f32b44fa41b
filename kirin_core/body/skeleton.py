"""SMAL's 35-joint quadruped skeleton: names, parents, and derived topology (DESIGN.md §2).

Order and parents are those of SMAL; ``LLeg*`` are the front legs, ``*Back*`` the hind legs. Everything in Kirin that
talks about joints uses these names in this order.
"""
from __future__ import annotations

import numpy as np

JOINT_NAMES: tuple[str, ...] = (
    "root", "pelvis0", "spine", "spine0", "spine1", "spine2", "spine3",
    "LLeg1", "LLeg2", "LLeg3", "LFoot",
    "RLeg1", "RLeg2", "RLeg3", "RFoot",
    "Neck", "Head",
    "LLegBack1", "LLegBack2", "LLegBack3", "LFootBack",
    "RLegBack1", "RLegBack2", "RLegBack3", "RFootBack",
    "Tail1", "Tail2", "Tail3", "Tail4", "Tail5", "Tail6", "Tail7",
    "Mouth", "LEar", "REar",
)
PARENTS: tuple[int, ...] = (
    -1, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 6, 11, 12, 13, 6, 15, 0, 17, 18, 19, 0, 21, 22, 23, 0, 25, 26, 27, 28, 29, 30,
    16, 16, 16,
)
NUM_JOINTS = 35
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}

# The four feet (front left, front right, hind left, hind right) — foot contacts are reported in this order.
FOOT_JOINTS: tuple[str, ...] = ("LFoot", "RFoot", "LFootBack", "RFootBack")

# Left/right pairs for mirroring (the animal's left side is +X).
MIRROR_PAIRS: tuple[tuple[str, str], ...] = (
    ("LLeg1", "RLeg1"), ("LLeg2", "RLeg2"), ("LLeg3", "RLeg3"), ("LFoot", "RFoot"),
    ("LLegBack1", "RLegBack1"), ("LLegBack2", "RLegBack2"), ("LLegBack3", "RLegBack3"), ("LFootBack", "RFootBack"),
    ("LEar", "REar"),
)

# The child a joint's bone points at when it has several (the main chain); leaves have none.
MAIN_CHILD: dict[str, str] = {"root": "pelvis0", "spine3": "Neck", "Head": "Mouth"}


# Bone-name styles for exported assets: SMAL's own names, or names whose side suffix tools understand — Blender's
# X-mirror / pose flip (``.L``/``.R``) and Unreal's mirror tables (``_l``/``_r``). Legs are named front/hind.
NAME_STYLES: tuple[str, ...] = ("smal", "blender", "unreal")


def _side_name(name: str) -> tuple[str, str] | None:
    """(side-free name, "l"/"r") for a sided SMAL joint name, else None."""
    if name[:1] not in "LR" or name == "root":
        return None
    side, rest = name[0].lower(), name[1:]
    if rest.startswith("LegBack") or rest == "FootBack":
        rest = "HindLeg" + rest[len("LegBack"):] if rest.startswith("LegBack") else "HindFoot"
    elif rest.startswith("Leg") or rest == "Foot":
        rest = "FrontLeg" + rest[len("Leg"):] if rest.startswith("Leg") else "FrontFoot"
    return rest, side


def styled_joint_names(style: str = "smal") -> tuple[str, ...]:
    """The 35 joint names in ``style`` (:data:`NAME_STYLES`), in joint order: ``LLeg1`` → ``FrontLeg1.L`` (blender)
    or ``FrontLeg1_l`` (unreal); unsided joints keep their names."""
    if style not in NAME_STYLES:
        from ..errors import KirinError
        raise KirinError(f"Unknown bone-name style {style!r}; choose one of {', '.join(NAME_STYLES)}.")
    if style == "smal":
        return JOINT_NAMES
    out = []
    for name in JOINT_NAMES:
        sided = _side_name(name)
        if sided is None:
            out.append(name)
        else:
            base, side = sided
            out.append(f"{base}.{side.upper()}" if style == "blender" else f"{base}_{side}")
    return tuple(out)


def parents_array() -> np.ndarray:
    """The parent table as an int64 array (root's parent is -1)."""
    return np.asarray(PARENTS, dtype=np.int64)


def mirror_permutation() -> np.ndarray:
    """Joint index permutation that swaps left and right joints (an involution)."""
    perm = np.arange(NUM_JOINTS)
    for left, right in MIRROR_PAIRS:
        a, b = JOINT_INDEX[left], JOINT_INDEX[right]
        perm[a], perm[b] = b, a
    return perm


def children(parents: np.ndarray | tuple[int, ...] = PARENTS) -> list[list[int]]:
    """For each joint, the list of its children's indices."""
    kids: list[list[int]] = [[] for _ in range(len(parents))]
    for j, p in enumerate(parents):
        if p >= 0:
            kids[int(p)].append(j)
    return kids


def bone_child(joint: int) -> int | None:
    """The child joint a joint's bone points at, or None for a leaf."""
    kids = children()[joint]
    if not kids:
        return None
    name = JOINT_NAMES[joint]
    if name in MAIN_CHILD:
        return JOINT_INDEX[MAIN_CHILD[name]]
    return kids[0]


def _check() -> None:
    assert len(JOINT_NAMES) == NUM_JOINTS == len(PARENTS)
    for j, p in enumerate(PARENTS):
        assert p < j, "parents must precede children"


_check()
