"""A built-in procedural walk cycle on the 35-joint skeleton (used by the demo until generated motion exists).

A 4-beat lateral-sequence walk: the feet touch down in the order left hind, left fore, right hind, right fore, each a
quarter cycle after the previous one, each foot on the ground for ``duty`` of the cycle. Legs swing about the lateral
(X) axis at the shoulders and hips, knees/carpi and stifles/hocks flex in the swing phase to lift the feet, the spine
sways a little, the head nods twice per cycle and the tail swings. The animal walks forward (−Y) at the speed its
stride gives: stride = 2·L·sin(A) per stance, so ``speed = stride / (duty · period)``; the fore and hind pairs use the
swing amplitude that gives them the same stride from their own leg length. The period follows the legs by dynamic
similarity (``∝ √L``). Rotations are SMAL local rotations in world axes (see ``kirin_core.body.kinematics``).
"""
from __future__ import annotations

import numpy as np

from ..body.legs import FORE, LEG_CHAINS, LEG_NAMES, leg_reaches
from ..body.rotations import axis_angle_to_matrix
from ..body.skeleton import JOINT_INDEX, NUM_JOINTS

# Touch-down phase of each leg (fraction of the cycle): the lateral-sequence walk LH, LF, RH, RF.
_PHASE = {"LH": 0.00, "LF": 0.25, "RH": 0.50, "RF": 0.75}
_LEGS = {  # name: (chain of joints from the shoulder/hip down, phase, is_fore)
    name: (LEG_CHAINS[LEG_NAMES.index(name)], phase, bool(FORE[LEG_NAMES.index(name)]))
    for name, phase in _PHASE.items()}
# Swing-phase flexion (radians at mid-swing, about +X) of the joints below the shoulder/hip: + bends the lower part
# backwards (the fore carpus folding the hoof back, the stifle), − forwards (the hock).
_FORE_FLEX = (0.35, 1.1, 0.5)
_HIND_FLEX = (0.55, -0.85, 0.45)


def walk_cycle(rest_joints: np.ndarray, seconds: float, fps: float = 20.0, swing_amplitude: float = 0.32,
               duty: float = 0.62) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations (T, 35, 3, 3) and root translation (T, 3) of a forward walk of ``seconds`` at ``fps``.

    ``T = round(seconds · fps)`` frames (at least 2). The root starts at the origin offset (0, 0, 0) and moves along
    −Y; its height bobs so the stance legs stay near the ground.
    """
    rest = np.asarray(rest_joints, dtype=np.float64)
    if rest.shape != (NUM_JOINTS, 3):
        raise ValueError(f"walk_cycle needs ({NUM_JOINTS}, 3) rest joints, got {rest.shape}")
    if not (seconds > 0 and fps > 0):
        raise ValueError("walk_cycle needs positive seconds and fps")
    n = max(2, int(round(seconds * fps)))
    t = np.arange(n) / fps

    reach = dict(zip(LEG_NAMES, leg_reaches(rest)))
    lengths = {k: float(reach[k]) for k in _LEGS}
    l_mean = float(np.mean(list(lengths.values())))
    period = 1.15 * np.sqrt(l_mean / 0.9)                       # seconds per full cycle
    stride = 2.0 * l_mean * np.sin(swing_amplitude)              # ground covered by one stance
    speed = stride / (duty * period)

    aa = np.zeros((n, NUM_JOINTS, 3))                            # axis-angle per joint
    hip_drop = []                                                # per leg: how far the hip must sink in stance
    for key, (chain, phase, fore) in _LEGS.items():
        amp = float(np.arcsin(np.clip(stride / (2.0 * lengths[key]), 0.0, 0.9)))
        ph = np.mod(t / period - phase, 1.0)
        stance = ph < duty
        s_st = ph / duty
        s_sw = np.clip((ph - duty) / (1.0 - duty), 0.0, 1.0)
        # Shoulder/hip angle about X: −amp = foot forward (toward −Y), +amp = foot back.
        theta = np.where(stance, -amp + 2.0 * amp * s_st, amp * np.cos(np.pi * s_sw))
        aa[:, JOINT_INDEX[chain[0]], 0] = theta
        lift = np.where(stance, 0.0, np.sin(np.pi * s_sw))
        for joint, flex in zip(chain[1:], _FORE_FLEX if fore else _HIND_FLEX):
            aa[:, JOINT_INDEX[joint], 0] = flex * lift
        hip_drop.append(np.where(stance, lengths[key] * (1.0 - np.cos(theta)), np.nan))
    drop = np.nanmean(np.stack(hip_drop), axis=0)
    drop = np.nan_to_num(drop, nan=0.0)

    # Body: lateral spine sway (about Z) once per cycle, a pitch nod of neck and head twice per cycle, a tail swing.
    w = 2.0 * np.pi * t / period
    for i, name in enumerate(("pelvis0", "spine", "spine0", "spine1", "spine2", "spine3")):
        aa[:, JOINT_INDEX[name], 2] = 0.025 * np.sin(w - 0.4 * i)
    aa[:, JOINT_INDEX["Neck"], 0] += 0.05 * np.sin(2.0 * w)
    aa[:, JOINT_INDEX["Head"], 0] += -0.04 * np.sin(2.0 * w + 0.6)
    for i in range(1, 8):
        aa[:, JOINT_INDEX[f"Tail{i}"], 2] = 0.06 * np.sin(w - 0.5 * i)
        aa[:, JOINT_INDEX[f"Tail{i}"], 0] += 0.02 * np.sin(2.0 * w - 0.5 * i)

    rotmats = axis_angle_to_matrix(aa)
    root = np.zeros((n, 3))
    root[:, 1] = -speed * t
    root[:, 2] = -drop
    return rotmats, root
