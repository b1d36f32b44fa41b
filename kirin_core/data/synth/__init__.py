"""Procedural quadruped motion (DESIGN.md §5, source 2): gaits with correct footfalls, turns, speed changes and
behaviours on any skeleton of the 35-joint topology, as MotionClips (source "procedural", licence CC0).

>>> from kirin_core.data.synth import synthesize, Segment
>>> res = synthesize([Segment("walk", 2.0), Segment("trot", 3.0, turn=90), Segment("sit", 2.0)], rest_joints)
>>> res.clip          # MotionClip at 20 fps; res.segments: what ran and when

Modules, one job each: :mod:`.morphology` (lengths/heights), :mod:`.gaits` (footfall patterns, Froude speeds),
:mod:`.program` (segments, validation, random programs), :mod:`.channels` (pose channels, keyframe easing),
:mod:`.behaviours` (keyframes), :mod:`.trajectory` (root path, gait phase), :mod:`.footsteps` (planted feet, swing
arcs), :mod:`.ik` (leg IK), :mod:`.body` (trunk/head/tail), :mod:`.engine` (the pipeline).
"""
from .engine import FPS, SynthResult, synthesize
from .gaits import GAITS, get_gait, pattern
from .morphology import Morphology, morphology
from .program import BEHAVIOURS, Segment, gaits_for, normalise, runup_jump_program, sample_program, validate

__all__ = ["FPS", "SynthResult", "synthesize", "GAITS", "get_gait", "pattern", "Morphology", "morphology",
           "BEHAVIOURS", "Segment", "gaits_for", "normalise", "runup_jump_program", "sample_program", "validate"]
