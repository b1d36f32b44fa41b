"""Which bone of any quadruped rig plays each of Kirin's 35 joints — found from the hierarchy and the rest geometry.

The one automatic bone mapper (DESIGN.md §12 "Any quadruped rig"; it lives beside the one retargeter,
:mod:`kirin_core.motion.retarget`, which is its only user besides BVH import and the add-on). Input: a
:class:`RigSkeleton` — bone names, parents, world rest heads and tails in Kirin's frame (Z up; the animal is expected
to face −Y, but the body axis is measured), optionally which bones deform. Names are never needed: they only break
ties (a ``.L``/``_l``/``Left`` suffix when the geometry cannot tell the sides apart).

Method (every threshold is relative to the rig's height H above its lowest point):

1. **Effective tree.** Non-deforming bones are left out: their children hang from the nearest deforming ancestor,
   or — under a helper chain, like Rigify's generated ``DEF-`` bones under ``ORG-`` ones — from the deforming bone
   that lies on that helper (its twin, within 2 % H). A second root (an IK foot control hanging from the armature,
   as in the Quaternius rigs) joins the leaf whose line (its segment continued to three lengths: a leaf's tail is
   often a guess) passes within 20 % H of its head, else a bone within 5 % H — the leg it ends.
2. **Feet.** Leaves whose end (tail) lies within 15 % H of the lowest bone head are paw candidates; two of them
   belong to one paw when their lowest common ancestor is below 30 % H (the toes of one foot). Each paw's leg climbs
   from the paw to the highest ancestor whose subtree holds no other paw; the bone above is the leg's attachment.
   Four paws are needed (two: a biped; none, one or three: the legs cannot be found).
3. **Body axis, front/back, left/right.** The legs' tops are split into two pairs along their principal horizontal
   axis; the front pair is the one on −Y (Kirin's convention) unless both head cues say the other end — its branches
   reach higher (the head is carried above the tail) and hold a mirrored pair (ears). Left is ``up × forward`` (+X
   for an animal facing −Y).
4. **Leg joints.** Top bones of a leg that do not descend (a clavicle, a pelvis bone) are skipped; the remaining
   bones' heads are matched in order to Kirin's four leg joints by height: the top joint's height as a fraction of
   the attachment's, the others' as fractions of the top's, all above the leg's own lowest point (Kirin's template:
   front 0.86 · 1 / 0.51 / 0.18 / 0.01 — shoulder, carpus or elbow, fetlock or wrist, paw; hind 1.0 · 1 / 0.76 /
   0.45 / 0.14 — hip, stifle, hock, fetlock), minimising the summed difference plus a cost per joint left without a
   bone (less for the paw, which then sits at the leg's tip) and per joint put where the chain runs straight on (a
   split twist bone); the left and right legs get the same choice. So legs of 3, 4, 5 or 6 bones map sensibly.
5. **Spine.** The tree path from the hind legs' attachment (Kirin's ``root``) to the front legs' (``spine3``); the
   path's bones are spread over ``root … spine3`` by arc length (7 Kirin joints over however many bones).
6. **Neck, head, jaw, ears.** From the front attachment, the path to the front-most point. The ears are the mirrored
   pair of sibling chains in that region whose lower member reaches highest; the head is the ears' parent (the next
   bone when the ears hang from the neck's last bone and the skull bone starts behind them; the bone above when the
   ears' parent is a small face hub), or without ears the path's last bone before a hub; ``Neck`` is the path's
   first bone; ``Mouth`` is a forward-pointing midline chain starting below and before the head's pivot (a jaw).
7. **Tail.** From the hind attachment, the longest path (up or down the tree) that ends behind the hips (a curled
   tail's tip need not be its back-most point); its downward bones are spread over ``Tail1 … Tail7`` by arc length.

:func:`auto_bone_map` returns a :class:`BoneMap` (Kirin joint → bone name or None) and refuses a non-quadruped or
legless rig with one sentence. :func:`rest_joints_from_rig` places Kirin's 35 joints on the rig (mapped joints at
their bone's head; the rest on the rig's chains), :func:`bone_drivers` says which Kirin joint turns every bone
(mapped bones: their joint; the others: their nearest mapped ancestor's) — the two things the retargeter needs.

The package, by job: :mod:`.skeleton_types` (:class:`RigSkeleton`, :class:`BoneMap`, rigs from glTF and from Kirin's
skeleton), :mod:`.tree` (step 1, the effective tree), :mod:`.auto_map` (steps 2–7, :func:`auto_bone_map`),
:mod:`.placement` (:func:`rest_joints_from_rig`, :func:`bone_drivers`, :func:`bone_aims`) and :mod:`.files` (checks,
JSON, reading and writing). The public names are re-exported here.
"""
from __future__ import annotations

from .auto_map import auto_bone_map
from .files import bone_map_from_json, check_covers_legs, read_bone_map, write_bone_map
from .placement import bone_aims, bone_drivers, rest_joints_from_rig
from .skeleton_types import (FORMAT_NAME, FORMAT_VERSION, FRONT_FRACTIONS, HIND_FRACTIONS, LEG_JOINTS, SPINE_JOINTS,
                             TAIL_JOINTS, BoneMap, RigSkeleton, kirin_rig, rig_from_gltf, topological_order)

__all__ = ["BoneMap", "FORMAT_NAME", "FORMAT_VERSION", "FRONT_FRACTIONS", "HIND_FRACTIONS", "LEG_JOINTS",
           "RigSkeleton", "SPINE_JOINTS", "TAIL_JOINTS", "auto_bone_map", "bone_aims", "bone_drivers",
           "bone_map_from_json", "check_covers_legs", "kirin_rig", "read_bone_map", "rest_joints_from_rig",
           "rig_from_gltf", "topological_order", "write_bone_map"]
