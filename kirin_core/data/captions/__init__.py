"""Six captions per clip in the six styles of the paper's VLM prompts (supplementary "VLM Prompts"), with words that
are measured from the motion where they matter, worded the many ways people write prompts.

Styles (in this order): 0 short ("Describe the {animal}'s motion in a single short sentence"); 1 one sentence on
the kind of motion; 2 simple sentences with the global movement; 3 speed, style and sequence of actions; 4 the
detailed motion; 5 motion type and global movement path. Variety comes from a template grammar drawn from a seeded
generator: everyday verbs and idioms for every gait and behaviour ("bolts", "tears along", "moseys", "settles down
onto its belly", "parks itself", "edges back"), manner words, sentence shapes (fragments such as "Dog trotting
along.", "A horse, galloping."; "then", "before", "after that", "followed by" sequences) and animal words (the
species, a near-synonym of the same skeleton — pup, mare, stag, ewe… — or a generic "animal"; always singular).
The detailed caption keeps each gait's own word ("trots", "gallops"), the others use it in 1 − EVERYDAY_P of draws.

Measured facts (:func:`measure`): for every locomotion segment the heading change of the root (left = + =
counterclockwise seen from above, Z up; :mod:`kirin_core.data.motion_checks`), whether it went forward or backed up,
its speed in body lengths per second and whether it clearly sped up or slowed down. Speed words and speed-laden verbs
(strolls ↔ bolts) follow the measured speed band (:data:`SPEED_LIMITS`); turn words follow the measured heading
change (slight < SLIGHT_DEG ≤ turn < UTURN_DEG ≤ turning around < CIRCLE_DEG ≤ circle). Actions keep the order they
happen in. Turn phrases always use a turning word (turn, U-turn, curve, circle, veer, arc, swing, swerve, wheel, bend,
hook, cut, bank, loop, drift, "doubles back", "hangs a"; never "bear", a species) before "left"/"right"/"leftward"/
"(counter/anti)clockwise", or "a left turn"-style nouns, so :func:`caption_turns` can read them back for the agreement
check; head movements and behaviours never use a turning word ("looks to its left"; "turns its head" is not read as a
turn) and :func:`kirin_core.motion.mirror.mirror_caption` swaps every direction word for a mirrored clip. A caption
is rendered again more tersely while :func:`approx_tokens` puts it over :data:`MAX_TOKENS` (the text encoder's 32,
[CLS]/[SEP] included). "takes" is never said (the jump probe of ``kirin eval motion`` measures an untaught word).

The package, by job: :mod:`.vocabulary` (word tables), :mod:`.measuring` (the measured facts), :mod:`.phrases`
(phrase builders), :mod:`.styles` (the six styles, :func:`make_captions`), :mod:`.plain` (:func:`plain_caption`) and
:mod:`.turn_reading` (:func:`caption_turns`, :func:`turns_agree`). The public names are re-exported here.
"""
from __future__ import annotations

from .measuring import CIRCLE_DEG, SLIGHT_DEG, SPEED_CHANGE, SPEED_LIMITS, TURN_MIN_DEG, UTURN_DEG, measure, speed_band
from .plain import plain_caption
from .styles import MAX_TOKENS, STYLES, approx_tokens, make_captions
from .turn_reading import caption_turns, turns_agree
from .vocabulary import ANIMAL_WORDS

__all__ = ["ANIMAL_WORDS", "CIRCLE_DEG", "MAX_TOKENS", "SLIGHT_DEG", "SPEED_CHANGE", "SPEED_LIMITS", "STYLES",
           "TURN_MIN_DEG", "UTURN_DEG", "approx_tokens", "caption_turns", "make_captions", "measure", "plain_caption",
           "speed_band", "turns_agree"]
