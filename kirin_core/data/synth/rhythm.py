"""The body's stride-locked motion: how far the spine flexes and bends, the head nods and the tail swings at each
point of a stride, for a gait (or a blend of gaits), a speed and a kind of back (numpy).

One formula for two users: the synthesiser adds it to every clip it makes (:mod:`kirin_core.data.synth.engine`),
and the run-time layer (:mod:`kirin_core.motion.body_rhythm`) tops a generated motion's own stride-locked motion up
to it where the network damped it. The amplitudes and their sources are in :mod:`kirin_core.data.synth.gaits`
(``spine_flex``, ``tail_swing``, ``bob_harmonic``) and :mod:`kirin_core.data.synth.individual` (:data:`BACK_FLEX`,
:data:`NOD`).
"""
from __future__ import annotations

import numpy as np

from .individual import BACK_FLEX, NOD, Individual

TAIL_LAG = 0.35                                  # radians of stride phase per tail joint (a wave toward the tip)
TAIL_WEIGHTS = np.linspace(0.10, 0.20, 7)        # each tail joint's share of the swing, root to tip
LATERAL_ROLL, LATERAL_SPINE_YAW, LATERAL_TAIL_YAW = 0.04, 0.03, 0.16   # walk/pace side-to-side amplitudes, radians
ASYM_NOD = 0.04                                  # head nod in asymmetrical gaits, once a stride, radians


def stride_rhythm(psi: np.ndarray, touch: np.ndarray, amp: np.ndarray, harmonic: np.ndarray,
                  spine_flex: np.ndarray, tail_swing: np.ndarray, asym: np.ndarray, lateral: np.ndarray,
                  back: str, ind: Individual) -> dict[str, np.ndarray]:
    """The stride-locked channels at each of N frames, radians.

    ``psi`` is the stride phase measured from the left hind's mid-stance (radians), ``touch`` from its touch-down;
    ``amp`` (0…1) how fully the gait is expressed (its speed over the gait's slowest); ``harmonic`` the trunk's
    vertical oscillations per stride; ``spine_flex`` and ``tail_swing`` the gait's amplitudes; ``asym`` the share of
    asymmetrical gaits and ``lateral`` of walks and paces (all (N,)). ``back`` is 'flexible', 'stiff' or ''.
    Returns ``spine_pitch``, ``pitch`` (the trunk), ``roll``, ``spine_yaw``, ``neck_pitch`` (N,) and ``tail_pitch``,
    ``tail_yaw`` (N, 7), in the synthesiser's channel conventions (:mod:`kirin_core.data.synth.body`)."""
    back_scale = (1.0 - asym) * BACK_FLEX[back][0] + asym * BACK_FLEX[back][1]
    flex = spine_flex * amp * back_scale * ind.spine
    sym = 1.0 - asym
    nod = amp * ind.nod * (sym * NOD[back] * np.sin(2 * psi + 1.2) + asym * ASYM_NOD * np.sin(psi + 1.2))
    tail_pitch_amp = amp * ind.tail * (tail_swing * (1.0 - lateral))
    tail_yaw_amp = amp * ind.tail * LATERAL_TAIL_YAW * lateral
    tail_arg = psi[:, None] + ind.tail_phase - TAIL_LAG * np.arange(7)[None, :]
    w = TAIL_WEIGHTS[None, :]
    return {"spine_pitch": flex * np.sin(psi), "pitch": 0.3 * flex * np.sin(psi + 0.5),
            "roll": LATERAL_ROLL * amp * lateral * np.sin(touch),
            "spine_yaw": LATERAL_SPINE_YAW * amp * lateral * np.sin(touch + 1.0), "neck_pitch": nod,
            "tail_pitch": tail_pitch_amp[:, None] * w * np.sin(harmonic[:, None] * tail_arg),
            "tail_yaw": tail_yaw_amp[:, None] * w * np.sin(tail_arg)}


__all__ = ["ASYM_NOD", "LATERAL_ROLL", "LATERAL_SPINE_YAW", "LATERAL_TAIL_YAW", "TAIL_LAG", "TAIL_WEIGHTS",
           "stride_rhythm"]
