"""2D keypoint sets of animal pose detectors and their mapping onto the body model.

A keypoint of a detector's set is a weighted mean of *body points*: the 35 skeleton joints (by FK) and the body
model's vertex keypoints (``BodyModel.keypoints``: name → vertex set, position = mean of the skinned vertices). The
bank of body points is ``[joints (35) | model keypoints (M, in the model's order)]`` and a set maps to it by a
(K, 35 + M) matrix (:func:`mapping_matrix`); the refinement projects ``A @ bank``.

Sets (detector order, which is the order of the keypoint file's rows):

``ap10k`` — AP-10K / APT-36K / ViTPose++ animal (17): left_eye, right_eye, nose, neck, root_of_tail,
left_shoulder, left_elbow, left_front_paw, right_shoulder, right_elbow, right_front_paw, left_hip, left_knee,
left_back_paw, right_hip, right_knee, right_back_paw. Eyes, nose, tail root, elbows, (hind) knees and paws are model
keypoints; neck = joint Neck, shoulder = joint L/RLeg1, hip = joint L/RLegBack1.

``animer26`` — AniMer / Animal3D (26): left_eye, right_eye, mouth_mid, left_front_paw, right_front_paw,
left_back_paw, right_back_paw, tail_base, left_front_thigh, right_front_thigh, left_back_thigh, right_back_thigh,
left_shoulder, right_shoulder, left_front_knee, right_front_knee, left_back_knee, right_back_knee, neck, tail_end,
left_ear, right_ear, left_mouth, right_mouth, nose, tail_mid. Our reading of Animal3D's anatomy (as in its SMAL
keypoint regressor): front_thigh = elbow (joint L/RLeg2), front_knee = carpus/wrist (L/RLeg3), back_thigh = stifle
(model keypoint left/right_knee), back_knee = hock (L/RLegBack3), shoulder = L/RLeg1, mouth_mid = joint Mouth,
left/right_mouth = 0.6 Mouth + 0.4 same-side eye (a mouth corner; approximate), tail_mid = joint Tail4,
tail_end = model keypoint tail_tip, ears = ear-tip keypoints.

``kirin16`` — the body model's own 16 vertex keypoints in the template's order (nose, left_eye, right_eye,
left_ear_tip, right_ear_tip, withers, tail_base, tail_tip, left/right_front_paw, left/right_back_paw, left/right_elbow,
left/right_knee) — what the synthetic benchmark's "detector" can also use.
"""
from __future__ import annotations

import numpy as np

from ..body.skeleton import JOINT_INDEX, NUM_JOINTS
from ..errors import KirinError

Spec = tuple[tuple[str, float], ...]     # ("joint:Neck", 1.0) or ("kp:nose", 1.0) terms


def _one(src: str) -> Spec:
    return ((src, 1.0),)


AP10K: tuple[tuple[str, Spec], ...] = (
    ("left_eye", _one("kp:left_eye")), ("right_eye", _one("kp:right_eye")), ("nose", _one("kp:nose")),
    ("neck", _one("joint:Neck")), ("root_of_tail", _one("kp:tail_base")),
    ("left_shoulder", _one("joint:LLeg1")), ("left_elbow", _one("kp:left_elbow")),
    ("left_front_paw", _one("kp:left_front_paw")),
    ("right_shoulder", _one("joint:RLeg1")), ("right_elbow", _one("kp:right_elbow")),
    ("right_front_paw", _one("kp:right_front_paw")),
    ("left_hip", _one("joint:LLegBack1")), ("left_knee", _one("kp:left_knee")),
    ("left_back_paw", _one("kp:left_back_paw")),
    ("right_hip", _one("joint:RLegBack1")), ("right_knee", _one("kp:right_knee")),
    ("right_back_paw", _one("kp:right_back_paw")),
)

ANIMER26: tuple[tuple[str, Spec], ...] = (
    ("left_eye", _one("kp:left_eye")), ("right_eye", _one("kp:right_eye")), ("mouth_mid", _one("joint:Mouth")),
    ("left_front_paw", _one("kp:left_front_paw")), ("right_front_paw", _one("kp:right_front_paw")),
    ("left_back_paw", _one("kp:left_back_paw")), ("right_back_paw", _one("kp:right_back_paw")),
    ("tail_base", _one("kp:tail_base")),
    ("left_front_thigh", _one("joint:LLeg2")), ("right_front_thigh", _one("joint:RLeg2")),
    ("left_back_thigh", _one("kp:left_knee")), ("right_back_thigh", _one("kp:right_knee")),
    ("left_shoulder", _one("joint:LLeg1")), ("right_shoulder", _one("joint:RLeg1")),
    ("left_front_knee", _one("joint:LLeg3")), ("right_front_knee", _one("joint:RLeg3")),
    ("left_back_knee", _one("joint:LLegBack3")), ("right_back_knee", _one("joint:RLegBack3")),
    ("neck", _one("joint:Neck")), ("tail_end", _one("kp:tail_tip")),
    ("left_ear", _one("kp:left_ear_tip")), ("right_ear", _one("kp:right_ear_tip")),
    ("left_mouth", (("joint:Mouth", 0.6), ("kp:left_eye", 0.4))),
    ("right_mouth", (("joint:Mouth", 0.6), ("kp:right_eye", 0.4))),
    ("nose", _one("kp:nose")), ("tail_mid", _one("joint:Tail4")),
)

KIRIN16_NAMES = ("nose", "left_eye", "right_eye", "left_ear_tip", "right_ear_tip", "withers", "tail_base", "tail_tip",
                 "left_front_paw", "right_front_paw", "left_back_paw", "right_back_paw", "left_elbow", "right_elbow",
                 "left_knee", "right_knee")
KIRIN16: tuple[tuple[str, Spec], ...] = tuple((n, _one(f"kp:{n}")) for n in KIRIN16_NAMES)

KEYPOINT_SETS: dict[str, tuple[tuple[str, Spec], ...]] = {"ap10k": AP10K, "animer26": ANIMER26, "kirin16": KIRIN16}
ALIASES = {"apt36k": "ap10k", "ap-10k": "ap10k", "apt-36k": "ap10k", "vitpose": "ap10k", "animal3d": "animer26",
           "animer": "animer26"}


def get_set(name: str) -> tuple[tuple[str, Spec], ...]:
    key = ALIASES.get(name.strip().lower(), name.strip().lower())
    if key not in KEYPOINT_SETS:
        raise KirinError(f"Unknown keypoint set {name!r}; known sets: {', '.join(KEYPOINT_SETS)} "
                         f"(aliases {', '.join(ALIASES)}).")
    return KEYPOINT_SETS[key]


def set_names(name: str) -> list[str]:
    return [n for n, _ in get_set(name)]


def mapping_matrix(name: str, model) -> np.ndarray:
    """(K, 35 + M) weights from the bank ``[joints | model keypoints]`` to the set's K keypoints (rows sum to 1)."""
    kp_names = list(model.keypoints)
    rows = []
    for kname, spec in get_set(name):
        row = np.zeros(NUM_JOINTS + len(kp_names))
        for src, w in spec:
            kind, _, ref = src.partition(":")
            if kind == "joint":
                row[JOINT_INDEX[ref]] += w
            elif ref in kp_names:
                row[NUM_JOINTS + kp_names.index(ref)] += w
            else:
                raise KirinError(f"The keypoint set {name!r} needs the body-model keypoint {ref!r} (for {kname}), "
                                 f"which this body model does not define; it has {', '.join(kp_names) or 'none'}.")
        rows.append(row / row.sum())
    return np.stack(rows)


def leg_pairs(name: str) -> dict[str, np.ndarray]:
    """Rows of the set's left/right leg keypoints, as (n, 2) [left, right] index pairs for the fore and the hind legs
    (a detector that confuses the legs seen side-on swaps a whole pair's labels)."""
    names = set_names(name)
    out = {"fore": [], "hind": []}
    for i, n in enumerate(names):
        if not n.startswith("left_") or "right_" + n[5:] not in names:
            continue
        rest = n[5:]
        kind = "fore" if any(k in rest for k in ("front", "shoulder", "elbow")) else \
            "hind" if any(k in rest for k in ("back", "hip", "knee")) else None
        if kind:
            out[kind].append((i, names.index("right_" + rest)))
    return {k: np.asarray(v, np.int64).reshape(-1, 2) for k, v in out.items()}

