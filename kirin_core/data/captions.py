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
"""
from __future__ import annotations

import re
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ..motion.clip import MotionClip
from .motion_checks import speed_between, turn_between
from .synth.gaits import GAITS

TURN_MIN_DEG = 25.0
SLIGHT_DEG = 60.0            # a turn under this is "veers", "drifts"; from it "turns", "wheels"
UTURN_DEG = 150.0            # from here to CIRCLE_DEG the animal turns around ("makes a U-turn")
CIRCLE_DEG = 300.0
SPEED_LIMITS = (0.8, 2.0, 4.0)   # body lengths/s: slow | moderate | fast | very fast
SPEED_CHANGE = (1.3, 0.3)        # end/start speed ratio and difference (bl/s) that count as speeding up/slowing down
MAX_TOKENS = 32
STYLES = ("short", "one_sentence", "simple_sentences", "speed_style_sequence", "detailed", "type_and_path")
EVERYDAY_P = 0.7             # an everyday verb instead of the gait's own in styles 0–3
MANNER_P = 0.2               # a manner word ("calmly", "playfully") in the richest rendering
RUNUP_P = 0.3
NO_PERIOD_P = 0.15           # short captions typed without a full stop


# ---- verb forms -------------------------------------------------------------------------------------------------
_ING_IRREGULAR = {"has": "having", "is": "being", "goes": "going", "does": "doing"}


def _ing(phrase: str) -> str:
    """The gerund of a 3rd-person phrase, by its first word ("trots along" → "trotting along", "lies" → "lying")."""
    first, sep, rest = phrase.partition(" ")
    w = _ING_IRREGULAR.get(first)
    if w is None:
        stem = (first[:-3] + "y" if first.endswith("ies") else first[:-2] if re.search(r"(ch|sh|ss|x|zz)es$", first)
                else first[:-1] if first.endswith("s") else first)
        if stem.endswith("e") and len(stem) > 2 and stem[-2] not in "aeiouy":
            w = stem[:-1] + "ing"                                        # race → racing, but flee → fleeing
        elif re.fullmatch(r"(?:qu|[^aeiou])*[aeiou][^aeiouwxy]", stem):
            w = stem + stem[-1] + "ing"                                  # trot → trotting, squat → squatting
        else:
            w = stem + "ing"
    rest = re.sub(r"\band (\w+s)\b", lambda m: "and " + (_ing(m.group(1)) if m.group(1) in _VERBS else m.group(1)),
                  rest)
    return w + sep + rest


# ---- vocabulary -------------------------------------------------------------------------------------------------
# Animal groups for words that only fit some bodies ("lumbers", "paws", "hops").
_GROUPS = {
    "heavy": {"elephant", "hippo", "rhino", "bear", "cow", "moose", "boar", "pig"},
    "paws": {"dog", "husky", "shiba_inu", "cat", "fox", "wolf", "racoon", "bear", "panther", "leopard", "tiger",
             "cougar", "rabbit"},
    "hooves": {"horse", "zebra", "deer", "moose", "goat", "sheep", "cow", "pig", "boar"},
    "hopper": {"rabbit"},
    "feline": {"cat", "panther", "leopard", "tiger", "cougar"},
    "prancer": {"horse", "zebra", "deer", "goat"},
}
# Words for the animal, all of the species' own skeleton (no "cub" of anything, no "buck": a behaviour).
ANIMAL_WORDS = {
    "dog": ("pup", "puppy", "hound", "pooch", "mutt", "labrador", "retriever", "collie", "husky", "sheepdog"),
    "husky": ("siberian husky", "sled dog"),
    "shiba_inu": ("shiba",),
    "cat": ("kitty", "kitten", "house cat", "tabby", "tomcat"),
    "horse": ("pony", "mare", "stallion", "colt", "filly", "steed", "mustang"),
    "zebra": ("plains zebra",),
    "deer": ("stag", "doe", "fawn", "roe deer", "red deer"),
    "moose": ("bull moose",),
    "goat": ("billy goat", "nanny goat", "mountain goat"),
    "sheep": ("ewe", "ram", "lamb"),
    "pig": ("hog", "piglet", "sow"),
    "boar": ("wild boar",),
    "cow": ("bull", "calf", "heifer", "ox", "dairy cow"),
    "bear": ("grizzly", "brown bear", "black bear", "grizzly bear"),
    "wolf": ("grey wolf", "gray wolf", "timber wolf"),
    "fox": ("red fox", "vixen"),
    "rabbit": ("bunny", "hare", "bunny rabbit"),
    "racoon": ("raccoon",),
    "panther": ("black panther", "jaguar"),
    "leopard": ("snow leopard",),
    "tiger": ("tigress", "bengal tiger"),
    "cougar": ("puma", "mountain lion"),
    "elephant": ("bull elephant",),
    "hippo": ("hippopotamus",),
    "rhino": ("rhinoceros",),
}
SPECIES_P = 0.6              # the species' own word among the non-generic subjects
_GENERIC = (("animal", 0.7), ("creature", 0.12), ("four-legged animal", 0.12), ("quadruped", 0.06))

_GAIT = {  # gait: (3rd person, gerund, detail)
    "walk": ("walks", "walking", "placing its feet one at a time, hind then fore on each side"),
    "trot": ("trots", "trotting", "with diagonal pairs of legs moving together"),
    "pace": ("paces", "pacing", "moving both legs of one side together"),
    "canter": ("canters", "cantering", "in a rolling three-beat rhythm"),
    "transverse_gallop": ("gallops", "galloping", "stretching out and gathering its legs at full stride"),
    "rotary_gallop": ("gallops", "galloping", "flexing its spine with each bounding stride"),
    "bound": ("bounds", "bounding", "pushing off with both hind legs together"),
    "pronk": ("pronks", "pronking", "springing up on all four stiff legs at once"),
}
_GAIT_DETAIL = {  # more ways to say the footfall in the detailed caption (the first is _GAIT's)
    "walk": ("moving one leg at a time in a four-beat rhythm", "stepping hind foot then front foot on each side"),
    "trot": ("moving its legs in diagonal pairs", "in a two-beat rhythm with diagonal legs together"),
    "pace": ("with the two legs of each side moving as a pair", "in a two-beat rhythm, one side then the other"),
    "canter": ("with a rocking three-beat stride", "in a three-beat rhythm, one front leg leading"),
    "transverse_gallop": ("in a four-beat gallop with a moment in the air",
                          "reaching far forward with each long stride"),
    "rotary_gallop": ("curling and extending its back with every stride", "in a four-beat gallop, its spine flexing"),
    "bound": ("landing on its front legs and bringing both hind legs up together",
              "springing off its hind legs as a pair"),
    "pronk": ("leaping with all four legs straight and together", "bouncing off all four feet at the same time"),
}
# Everyday verbs for a gait: (3rd person, speed bands it fits, weight[, animal group]). The weights of "runs" and
# "jogs" keep them in about a quarter of the short/one-sentence/simple/speed captions of a gallop or a trot.
_Entry = tuple  # (phrase, speed bands "0123", weight, animal group or None) once normalised
_GAIT_WORDS: dict[str, tuple[_Entry, ...]] = {
    "walk": (("walks", "0123", 3), ("walks along", "0123"), ("strolls", "01"), ("strolls along", "01"),
             ("ambles", "0"), ("ambles along", "0"), ("saunters", "0"), ("plods", "0"), ("plods along", "0"),
             ("dawdles", "0"), ("meanders", "0"), ("moseys along", "0"), ("wanders", "01"),
             ("pads along", "01", 1, "paws"), ("trudges", "0"), ("lumbers along", "01", 1, "heavy"),
             ("potters along", "0"), ("steps along", "01"),
             ("makes its way", "012"), ("strides", "12"), ("strides along", "123"), ("marches", "123"),
             ("hurries along", "23"), ("hustles", "23"), ("moves at a walk", "0123")),
    "trot": (("jogs", "0123", 1.5), ("jogs along", "0123"), ("trots along", "0123"), ("moves at a trot", "0123"),
             ("goes at a trot", "0123"), ("prances", "12", 1, "prancer"), ("bobs along", "012"),
             ("scampers", "23", 1, "paws"), ("hurries along at a trot", "123"), ("travels at a trot", "0123"),
             ("keeps up a steady trot", "01"), ("trots off", "0123"), ("jogs lightly", "0123"),
             ("strides out at a trot", "12", 1, "prancer")),
    "pace": (("paces along", "0123", 2), ("sways along", "0123"), ("moves at a pace", "0123"),
             ("rolls along", "012", 1, "heavy")),
    "canter": (("runs", "0123", 2), ("lopes", "0123", 2), ("lopes along", "0123"), ("canters along", "0123"),
               ("moves at a canter", "0123"), ("goes at an easy canter", "01"), ("rocks along at a canter", "0123"),
               ("travels at a canter", "0123"), ("rolls along at a canter", "0123"), ("runs easily", "012")),
    "transverse_gallop": (("runs", "0123", 3.5), ("races", "123"), ("sprints", "23"), ("dashes", "23"), ("bolts", "23"),
                          ("tears along", "23"), ("charges", "123"), ("flies along", "23"), ("speeds along", "23"),
                          ("hurtles along", "23"), ("rushes", "123"), ("zooms", "23", 1, "paws"), ("streaks", "23"),
                          ("thunders along", "123", 1, "heavy"), ("gallops along", "0123"), ("runs hard", "23"),
                          ("goes at a gallop", "0123")),
    "bound": (("runs", "0123", 2), ("bounds along", "0123"), ("leaps along", "0123"), ("springs along", "0123"),
              ("hops", "0123", 2, "hopper"), ("hops along", "0123", 2, "hopper"), ("scampers", "123", 1, "paws"),
              ("dashes", "23")),
    "pronk": (("bounces along", "0123"), ("stots", "0123"), ("springs along", "0123"), ("bounds stiff-legged", "0123"),
              ("bounces", "0123"), ("hops stiff-legged", "0123")),
}
_GAIT_WORDS["rotary_gallop"] = _GAIT_WORDS["transverse_gallop"]
_GAIT_RANK = {"walk": 0, "pace": 1, "trot": 1, "canter": 2, "pronk": 2, "bound": 3, "transverse_gallop": 3,
              "rotary_gallop": 3}
_BREAK_INTO = {"trot": ("breaks into a trot",), "canter": ("breaks into a canter", "breaks into a run"),
               "transverse_gallop": ("breaks into a gallop", "breaks into a run"),
               "rotary_gallop": ("breaks into a gallop", "breaks into a run"), "bound": ("breaks into a run",)}
_SET_OFF = ("sets off", "moves off", "starts to walk", "walks off")
_BACK_WORDS: tuple[_Entry, ...] = (
    ("backs up", "0123", 2), ("backs away", "0123"), ("reverses", "0123"), ("steps backwards", "0123"),
    ("steps back", "0123"), ("walks backwards", "0123", 1.5), ("moves backwards", "0123"), ("retreats", "0123"),
    ("edges back", "01"), ("edges backwards", "01"), ("inches backwards", "0"), ("shuffles backwards", "01"),
    ("creeps backwards", "0"), ("backpedals", "123"), ("goes backwards", "0123"), ("walks in reverse", "0123"),
    ("backs off", "0123"))
_FORWARD = ("forward", "forward", "ahead", "straight ahead", "forwards", "straight", "in a straight line", "onward",
            "along", "", "")
_FORWARD_PARTICLE = ("", "", "", "in a straight line", "straight ahead")   # after "jogs along", "moves at a trot"

_SPEED: tuple[tuple[str, ...], ...] = (
    ("slowly", "at a slow pace", "leisurely", "unhurriedly", "at a leisurely pace", "at an easy pace", "gently",
     "without hurrying", "at a gentle pace", "at a relaxed pace", "slowly and calmly"),
    ("at a steady pace", "at a moderate pace", "steadily", "at an even pace", "at a comfortable pace",
     "at a medium pace", "at a regular pace", "at a normal pace", "at a measured pace", "neither fast nor slow"),
    ("quickly", "briskly", "at a fast pace", "fast", "swiftly", "at speed", "at a good clip", "speedily",
     "in a hurry", "at a quick pace", "hurriedly"),
    ("very fast", "at full speed", "rapidly", "at top speed", "flat out", "at full tilt", "at breakneck speed",
     "as fast as it can", "like the wind", "all out", "at full pelt"),
)
_GALLOPS = ("transverse_gallop", "rotary_gallop")
_MANNER_GAIT = (("calmly", "lazily", "cautiously", "carefully", "quietly", "casually", "peacefully"),
                ("calmly", "confidently", "easily", "casually", "purposefully", "happily"),
                ("energetically", "eagerly", "purposefully", "urgently", "happily"),
                ("wildly", "frantically", "powerfully", "urgently"))
_MANNER_BACK = ("cautiously", "nervously", "warily", "carefully", "hesitantly")
_MANNER_PLAYFUL = ("playfully", "happily", "joyfully")                  # bound / pronk, any speed
_CHANGE = {"up": ("speeds up", "gathers speed", "accelerates", "picks up the pace", "goes faster and faster"),
           "down": ("slows down", "slows", "eases off", "decelerates", "slows its pace")}

_BEH = {  # behaviour: (3rd person, gerund, detail)
    "sit": ("sits down", "sitting down", "lowers its hindquarters to the ground and sits"),
    "lie_down": ("lies down", "lying down", "folds its legs and lowers its body onto the ground"),
    "stand_up": ("stands up", "standing up", "pushes itself up onto all four legs"),
    "rear_up": ("rears up", "rearing up", "rises onto its hind legs with the front legs tucked, then comes down"),
    "jump_forward": ("jumps forward", "jumping forward", "crouches and leaps forward, landing on all fours"),
    "jump_up": ("jumps up", "jumping up", "crouches and springs straight up, landing in place"),
    "jump_over": ("jumps over an obstacle", "jumping over an obstacle",
                  "crouches and leaps high and far with its legs tucked"),
    "graze": ("grazes", "grazing", "lowers its head to the ground and eats"),
    "sniff": ("sniffs the ground", "sniffing the ground", "lowers its nose and sniffs along the ground"),
    "look_left": ("looks to its left", "looking to its left", "looks to its left and back"),
    "look_right": ("looks to its right", "looking to its right", "looks to its right and back"),
    "look_around": ("looks around", "looking around", "looks to one side and then the other"),
    "shake": ("shakes itself", "shaking itself", "shakes its whole body from head to tail"),
    "play_bow": ("does a play bow", "doing a play bow",
                 "drops its chest with its front legs stretched forward, rump up"),
    "scratch": ("scratches itself", "scratching itself", "sits and scratches with a hind leg"),
    "stretch": ("stretches", "stretching", "stretches its front legs forward and then its back"),
    "idle": ("stands still", "standing still", "stands quietly, breathing"),
    "tail_wag": ("wags its tail", "wagging its tail", "stands and wags its tail"),
    "stalk": ("stalks forward", "stalking forward", "creeps forward slowly in a low crouch, body close to the ground"),
    "pounce": ("pounces", "pouncing", "crouches low, then springs forward and lands on its front paws"),
    "buck": ("bucks", "bucking", "keeps its front legs down and kicks both hind legs up behind it"),
    "paw_ground": ("paws the ground", "pawing the ground", "scrapes at the ground with one front leg"),
    "roll_over": ("rolls over", "rolling over", "lies down on its side and rolls over onto its back and over"),
    "lie_side": ("lies on its side", "lying on its side", "lies down and rests flat on its side"),
    "tail_raise": ("raises its tail", "raising its tail", "lifts its tail up high and holds it there"),
    "tail_tuck": ("tucks its tail", "tucking its tail", "tucks its tail down between its hind legs"),
}
# Everyday phrases for a behaviour: (3rd person, weight[, animal group]); the gerund is made by _ing. "{foot}" is
# the animal's front foot word (paw, hoof, foot), "{side}" a measured side fact ("left").
_BEH_WORDS: dict[str, tuple[_Entry, ...]] = {
    "sit": (("sits down", 3), ("sits", 2), ("sits back on its haunches",), ("sits on its haunches",),
            ("sets its rump down",), ("parks itself",), ("settles into a sit",), ("drops into a sit",),
            ("plops down on its rear",), ("sits upright",), ("sits back",), ("squats down on its haunches",),
            ("lowers its hindquarters and sits",), ("lowers its rear to the ground",)),
    "lie_down": (("lies down", 3), ("settles down",), ("sinks down",), ("flops down",), ("beds down",),
                 ("curls up", 0.5), ("stretches out on the ground",), ("lies on its belly",),
                 ("settles down onto its belly",), ("lowers itself to the ground",), ("lays down",),
                 ("gets down on the ground",), ("drops to the ground",), ("sinks to the ground",),
                 ("lies down on its stomach",), ("settles onto the ground",), ("goes down onto its belly",)),
    "stand_up": (("stands up", 3), ("gets up", 2), ("gets to its feet",), ("rises",), ("gets back up",),
                 ("climbs to its feet",), ("pushes itself up",), ("stands back up",), ("rises to its feet",),
                 ("gets back on its feet",), ("hops up", 0.5, "paws")),
    "rear_up": (("rears up", 3), ("rears",), ("rises up on its hind legs",), ("stands up on its hind legs",),
                ("lifts its front legs into the air",), ("rears back",), ("goes up on its back legs",),
                ("paws at the air on its hind legs",), ("throws its front end up",)),
    "jump_forward": (("jumps forward", 3), ("leaps forward", 1.5), ("springs forward",), ("hops forward",),
                     ("bounds forward",), ("jumps ahead",), ("makes a leap forward",), ("launches itself forward",),
                     ("does a long jump",)),
    "jump_up": (("jumps up", 3), ("leaps up", 1.5), ("springs up",), ("hops up",), ("jumps straight up",),
                ("leaps into the air",), ("jumps in place",), ("bounces up",), ("springs into the air",)),
    "jump_over": (("jumps over an obstacle", 3), ("leaps over an obstacle", 1.5), ("jumps over a barrier",),
                  ("hurdles a fence",), ("vaults over a log",), ("clears a fence",), ("leaps over a hurdle",),
                  ("jumps a fence",), ("hops over a log",), ("jumps over something",), ("clears a jump",)),
    "graze": (("grazes", 3), ("eats grass",), ("crops the grass",), ("nibbles at the grass",), ("munches on grass",),
              ("feeds",), ("puts its head down to graze",), ("lowers its head to eat",), ("chews on some grass",),
              ("forages on the ground",), ("eats from the ground",), ("grazes on the grass",)),
    "sniff": (("sniffs the ground", 3), ("sniffs around",), ("noses the ground",), ("smells the ground",),
              ("puts its nose to the ground",), ("sniffs at something on the ground",), ("picks up a scent",),
              ("snuffles around",), ("noses around",), ("sniffs the air and the ground",), ("follows a scent",)),
    "look_left": (("looks to its left", 3), ("looks left",), ("glances to its left",), ("glances left",),
                  ("peers to its left",), ("looks over to the left",), ("turns its head to the left",),
                  ("looks off to its left",), ("looks over its left shoulder",), ("checks to its left",)),
    "look_right": (("looks to its right", 3), ("looks right",), ("glances to its right",), ("glances right",),
                   ("peers to its right",), ("looks over to the right",), ("turns its head to the right",),
                   ("looks off to its right",), ("looks over its right shoulder",), ("checks to its right",)),
    "look_around": (("looks around", 3), ("glances around",), ("looks about",), ("scans its surroundings",),
                    ("looks from side to side",), ("checks its surroundings",), ("peers around",),
                    ("looks this way and that",), ("surveys the area",), ("keeps watch",),
                    ("moves its head from side to side",)),
    "shake": (("shakes itself", 3), ("shakes itself off", 2), ("shakes off",), ("gives itself a shake",),
              ("shakes its body",), ("shakes its coat",), ("does a full-body shake",), ("shakes itself dry",),
              ("shakes from head to tail",), ("shakes off water",), ("wiggles its whole body",),
              ("dries itself with a shake",), ("gives its coat a good shake",)),
    "play_bow": (("does a play bow", 3), ("bows playfully",), ("drops into a play bow",),
                 ("bows down with its rump in the air",), ("lowers its chest with its rear up",),
                 ("dips its front end down",), ("bows to invite play",), ("play-bows",)),
    "scratch": (("scratches itself", 3), ("scratches with a hind leg",), ("scratches an itch",),
                ("scratches behind its ear",), ("scratches its neck with a back leg",), ("sits and scratches",),
                ("has a scratch",), ("scratches with its {side} hind leg", 2, "side"), ("itches behind its ear",),
                ("digs at an itch with a hind leg",), ("scratches away at an itch",)),
    "stretch": (("stretches", 3), ("has a good stretch",), ("stretches out its front legs",), ("does a big stretch",),
                ("stretches its legs",), ("stretches its back",), ("stretches forward and back",), ("limbers up",),
                ("reaches its front legs out in a stretch",), ("arches its back and stretches",),
                ("loosens up with a stretch",)),
    "idle": (("stands still", 3), ("stands", 1), ("stands in place",), ("stays still",), ("stands quietly",),
             ("waits",), ("stands around",), ("stays put",), ("stands there",), ("keeps still",),
             ("rests standing up",), ("lingers",), ("stands idle",), ("holds still",), ("remains standing",)),
    "tail_wag": (("wags its tail", 3), ("wags its tail happily",), ("swishes its tail",), ("waves its tail",),
                 ("wiggles its tail",), ("flicks its tail",), ("wags its tail from side to side",)),
    "stalk": (("stalks forward", 2), ("stalks",), ("creeps forward",), ("sneaks forward",), ("creeps low",),
              ("slinks forward", 1, "feline"), ("prowls forward",), ("crouches low and creeps forward",),
              ("inches forward low to the ground",), ("stalks its prey",), ("edges forward in a crouch",),
              ("sneaks up low",), ("slinks along low", 1, "feline"), ("creeps up on something",)),
    "pounce": (("pounces", 3), ("pounces forward",), ("springs forward and pounces",), ("leaps onto its prey",),
               ("crouches and pounces",), ("lunges forward",), ("dives forward onto its front paws",),
               ("springs at something",), ("pounces on something",), ("makes a pounce",)),
    "buck": (("bucks", 3), ("bucks wildly",), ("kicks up its hind legs",), ("kicks out with both back legs",),
             ("kicks its heels up",), ("lashes out with its hind legs",), ("throws its back legs in the air",),
             ("kicks back with both hind legs",), ("bucks and kicks",), ("bucks like a bronco",),
             ("flings its hind legs up",)),
    "paw_ground": (("paws the ground", 3), ("paws at the ground",), ("scrapes the ground with a front {foot}",),
                   ("digs at the ground with a front leg",), ("scuffs the ground",),
                   ("scratches at the ground with a forefoot",), ("paws the dirt",), ("scrapes at the dirt",),
                   ("paws the ground with its {side} front leg", 2, "side")),
    "roll_over": (("rolls over", 3), ("rolls onto its back",), ("rolls over onto its back",), ("does a roll",),
                  ("rolls on the ground",), ("flops over and rolls",), ("rolls over on the ground",),
                  ("rolls all the way over",), ("rolls over and back up",), ("tumbles over onto its back",),
                  ("wriggles onto its back and over",), ("goes belly-up and rolls over",)),
    "lie_side": (("lies on its side", 3), ("lies down on its side", 2), ("flops onto its side",),
                 ("stretches out on its side",), ("lies flat on its side",), ("sprawls out on its side",),
                 ("lies down flat",), ("lounges on its side",), ("sinks down onto its side",),
                 ("lies on its {side} side", 2, "side")),
    "tail_raise": (("raises its tail", 3), ("lifts its tail high",), ("holds its tail up",), ("raises its tail high",),
                   ("sticks its tail up",), ("perks its tail up",), ("holds its tail aloft",), ("cocks its tail up",),
                   ("flags its tail",)),
    "tail_tuck": (("tucks its tail", 3), ("tucks its tail between its legs", 2), ("drops its tail low",),
                  ("clamps its tail down",), ("lowers its tail",), ("holds its tail low and tucked",),
                  ("puts its tail between its legs",)),
}
def _norm(entries: tuple, bands: bool) -> tuple[_Entry, ...]:
    """Entries as (phrase, speed bands, weight, animal group): gait entries give their bands, behaviours fit all."""
    out = []
    for e in entries:
        e = tuple(e) if bands else (e[0], "0123") + tuple(e[1:])
        out.append((e[0], e[1], float(e[2]) if len(e) > 2 else 1.0, e[3] if len(e) > 3 else None))
    return tuple(out)


_GAIT_WORDS = {k: _norm(v, True) for k, v in _GAIT_WORDS.items()}
_BACK_WORDS = _norm(_BACK_WORDS, True)
_BEH_WORDS = {k: _norm(v, False) for k, v in _BEH_WORDS.items()}
# Verbs (the first words of the phrases): _ing turns a second verb after "and" too ("sits and scratches").
_VERBS = {e[0].split()[0] for t in (*_GAIT_WORDS.values(), _BACK_WORDS, *_BEH_WORDS.values()) for e in t}

# Behaviour phrases that fit only after a given previous segment ("gets back up" after lying).
_AFTER_GAIT = {"idle": ("stops", "comes to a stop", "comes to a halt", "halts", "pulls up", "stops and stands still",
                        "stops and waits", "stops moving")}
_AFTER_SIT = {"lie_down": ("slides down onto its belly", "lies all the way down", "sinks the rest of the way down")}
_BEH_DETAIL = {  # more ways to say a behaviour in the detailed caption (the first is _BEH's)
    "sit": ("folds its hind legs and rests its rump on the ground, front legs straight",
            "drops its rear to the ground and sits up on straight front legs"),
    "lie_down": ("tucks its legs under it and settles its belly on the ground",
                 "sinks down with its front legs stretched out ahead of it"),
    "stand_up": ("straightens its legs and lifts its body off the ground", "rises back onto its feet"),
    "rear_up": ("lifts its front legs off the ground and stands tall on its hind legs, then drops back down",),
    "jump_forward": ("gathers itself and springs forward, landing on all four feet",),
    "jump_up": ("crouches and jumps straight into the air, coming down where it started",),
    "jump_over": ("crouches and leaps up and over, legs folded under it",),
    "graze": ("drops its head to the grass and chews", "grazes with its muzzle on the ground"),
    "sniff": ("puts its nose down and sniffs at the ground", "sniffs along the ground with its head low"),
    "look_left": ("moves its head to its left for a moment and then back",),
    "look_right": ("moves its head to its right for a moment and then back",),
    "look_around": ("moves its head to one side, then to the other", "looks from side to side and back to the front"),
    "shake": ("shakes its body hard from head to tail", "shakes itself off from head to tail"),
    "play_bow": ("lowers its chest to the ground with its front legs out in front and its rump in the air",),
    "scratch": ("sits down and scratches itself with one hind leg", "sits and scratches its neck with a back leg"),
    "stretch": ("stretches its front legs out ahead, then stretches its back", "bows into a long stretch, then rises"),
    "idle": ("stands in place, breathing calmly", "stands still, only breathing"),
    "tail_wag": ("stands and wags its tail from side to side", "wags its tail back and forth"),
    "stalk": ("sneaks forward low to the ground, placing each {foot} carefully",
              "moves forward in a slow crouch, belly low"),
    "pounce": ("gathers itself in a crouch, then leaps forward and lands on its front {foot}s",
               "crouches, springs forward and comes down front {foot}s first"),
    "buck": ("plants its front legs and kicks both hind legs high behind it",
             "drops its head and kicks its back legs up in the air"),
    "paw_ground": ("lifts one front leg and scrapes the ground with it, again and again",
                   "paws at the ground with a front {foot}"),
    "roll_over": ("lies down, rolls onto its back and all the way over",
                  "drops onto its side and rolls over its back"),
    "lie_side": ("lies down and stretches out flat on its side", "lowers itself and lies flat on one side"),
    "tail_raise": ("raises its tail and holds it up high", "lifts its tail straight up"),
    "tail_tuck": ("lowers its tail and tucks it between its hind legs", "clamps its tail down under its body"),
}
_MANNER_BEH = {
    "sit": ("calmly", "obediently", "patiently", "quietly"), "lie_down": ("lazily", "calmly", "wearily", "slowly"),
    "stand_up": ("slowly", "calmly"), "rear_up": ("wildly", "dramatically"), "graze": ("calmly", "peacefully"),
    "sniff": ("curiously", "carefully", "intently"), "look_left": ("curiously", "alertly"),
    "look_right": ("curiously", "alertly"), "look_around": ("alertly", "nervously", "curiously", "warily"),
    "shake": ("vigorously", "hard"), "play_bow": ("playfully", "excitedly"), "scratch": ("lazily", "vigorously"),
    "stretch": ("lazily", "slowly"), "idle": ("calmly", "quietly", "patiently"), "tail_wag": ("happily", "excitedly"),
    "stalk": ("stealthily", "cautiously", "carefully", "quietly", "slowly"), "pounce": ("playfully", "suddenly"),
    "buck": ("wildly", "playfully", "angrily"), "paw_ground": ("impatiently", "restlessly", "angrily"),
    "roll_over": ("playfully", "happily", "lazily"), "lie_side": ("lazily", "calmly", "contentedly"),
    "tail_raise": ("alertly", "proudly"), "tail_tuck": ("nervously", "fearfully", "timidly"),
    "jump_forward": ("playfully", "energetically"), "jump_up": ("playfully", "excitedly"), "jump_over": ("easily",),
}
_FOOT = {"paws": "paw", "hooves": "hoof"}
# Behaviours that travel: style 5 says how instead of "stays where it is".
_TRAVELS = {"jump_forward": "in one leap", "jump_over": "in one leap", "pounce": "in one pounce",
            "stalk": "slowly, low to the ground"}
_RUNUP = (("gets a running start and", "getting a running start and"), ("runs up and", "running up and"),
          ("picks up speed and", "picking up speed and"))
_RUNUP_JUMPS = ("jump_forward", "jump_over")


# ---- turns -------------------------------------------------------------------------------------------------------
def _turn_band(turn: float) -> str:
    a = abs(turn)
    return "slight" if a < SLIGHT_DEG else "turn" if a < UTURN_DEG else "around" if a < CIRCLE_DEG else "circle"


def _dirs(side: str) -> tuple[str, ...]:
    return (side, f"to the {side}", f"to the {side}", f"to its {side}", f"off to the {side}", f"{side}ward",
            f"toward the {side}")


_TURNS = {  # "{d}" a direction expression of _dirs, "{s}" the side word
    "slight": ("veers {d}", "curves {d}", "drifts {d}", "bends {d}", "arcs {d}", "swerves {d}", "turns slightly {d}",
               "turns a little {d}", "veers slightly {d}", "curves gently {d}"),
    "turn": ("turns {d}", "turns {d}", "swings {d}", "wheels {d}", "cuts {d}", "hooks {d}", "curves {d}", "veers {d}",
             "banks {d}", "arcs {d}", "makes a turn to the {s}", "makes a {s} turn", "hangs a {s}", "turns {s}"),
    "around": ("turns around to the {s}", "turns back to the {s}", "wheels around to the {s}",
               "swings around to the {s}", "doubles back to the {s}", "makes a U-turn to the {s}",
               "turns sharply {d}", "loops back to the {s}", "makes a sharp {s} turn", "hooks back to the {s}",
               "turns hard to the {s}"),
    "circle": ("circles to the {s}", "circles {c}", "turns in a full circle to the {s}",
               "goes around in a circle to the {s}", "loops around to the {s}", "makes a full circle to the {s}",
               "does a full loop to the {s}", "circles around {c}", "turns a full circle {c}",
               "wheels around in a full circle to the {s}"),
}
_TURNS_NODIR = {"around": ("turns around", "doubles back", "makes a U-turn", "turns back the way it came")}
_TURNS_ADV = {  # said right after the verb ("trots in a curve to the left"), the same in every form
    "slight": ("in a gentle curve to the {s}", "in a slight arc to the {s}"),
    "turn": ("in a curve to the {s}", "in an arc to the {s}", "around a bend to the {s}"),
    "circle": ("in a full circle to the {s}", "in a loop to the {s}", "around in a circle {c}"),
}
NODIR_P = 0.25


def _clock(side: str, rng: np.random.Generator) -> str:
    if side == "right":
        return "clockwise"
    return str(rng.choice(["counterclockwise", "counterclockwise", "anticlockwise", "counter-clockwise"]))


def _fill(template: str, side: str, rng: np.random.Generator, short: bool = False) -> str:
    d = side if short else str(rng.choice(_dirs(side)))
    return template.replace("{d}", d).replace("{s}", side).replace("{c}", _clock(side, rng))


def _turn_phrase(m: dict, rng: np.random.Generator, lvl: int = 0, nodir: bool = False,
                 adverbial: bool = False) -> tuple[str, str, bool]:
    """(3rd person, gerund, adverbial?) of a measured turn; "" for a straight path. ``nodir`` allows "turns
    around" without a side; ``adverbial`` allows "in a curve to the left" right after the verb."""
    if m["path"] == "straight":
        return "", "", False
    side = m["path"].split("_")[-1]
    band = "circle" if m["path"].startswith("circle") else _turn_band(m.get("turn", 90.0))
    if lvl >= 2:                                                   # terse: the plain verb
        p = f"circles {_clock(side, rng)}" if band == "circle" else f"turns {side}"
        return p, _ing(p), False
    if adverbial and band in _TURNS_ADV and rng.random() < 0.2:
        p = _fill(str(rng.choice(_TURNS_ADV[band])), side, rng)
        return p, p, True
    if nodir and band in _TURNS_NODIR and rng.random() < NODIR_P:
        p = str(rng.choice(_TURNS_NODIR[band]))
        return p, _ing(p), False
    p = _fill(str(rng.choice(_TURNS[band])), side, rng, short=lvl >= 1)
    return p, _ing(p), False


def _path_noun(m: dict, rng: np.random.Generator | None = None, lvl: int = 0) -> str:
    """The path of a locomotion segment as a noun phrase that says its side ("a path curving to the left")."""
    path, backward = m["path"], m.get("backward", False)
    pick = (lambda opts: opts[0]) if rng is None or lvl >= 2 else (lambda opts: str(rng.choice(opts)))
    if path == "straight":
        return pick(("a straight line backwards", "a straight path backwards") if backward
                    else ("a straight line", "a straight path", "a straight line forward"))
    side = path.split("_")[-1]
    band = "circle" if path.startswith("circle") else _turn_band(m.get("turn", 90.0))
    if lvl >= 2:                                                  # "a left curve": read by _TURN_NOUN_RE
        return f"a {side} " + {"circle": "circle", "around": "U-turn"}.get(band, "curve")
    if band == "circle":
        return pick((f"a full circle turning {side}", f"a full circle to the {side}", f"a circle curving {side}",
                     f"a loop to the {side}"))
    if band == "around":
        return pick((f"a U-turn to the {side}", f"a path turning back to the {side}", f"a hairpin turn to the {side}"))
    return pick((f"a path curving to the {side}", f"a curve to the {side}", f"an arc to the {side}",
                 f"a path that bends {side}", f"a path turning {side}"))


# ---- measuring ---------------------------------------------------------------------------------------------------
def speed_band(bl_per_s: float) -> int:
    """0 slow, 1 moderate, 2 fast, 3 very fast (:data:`SPEED_LIMITS`, body lengths/s, either direction)."""
    return int(np.searchsorted(SPEED_LIMITS, abs(bl_per_s), side="right"))


def _speed_change(clip: MotionClip, start: float, end: float) -> str | None:
    d = end - start
    if d < 1.5:
        return None
    v0, v1 = speed_between(clip, start, start + 0.3 * d), speed_between(clip, end - 0.3 * d, end)
    if v0 <= 0 or v1 <= 0:
        return None
    ratio, diff = SPEED_CHANGE
    if v1 >= ratio * v0 and v1 - v0 >= diff:
        return "up"
    if v0 >= ratio * v1 and v0 - v1 >= diff:
        return "down"
    return None


def measure(clip: MotionClip, segments: list[dict]) -> list[dict]:
    """Per executed segment: its name and kind plus, for locomotion, the measured turn (deg, + left), speed (body
    lengths/s, signed), turn class ("left", "right", "circle_left", "circle_right", "straight") and, where the speed
    clearly changed over the segment, ``speed_change`` "up"/"down"."""
    out = []
    for s in segments:
        d = {"name": s["name"], "kind": s["kind"], "start": s["start"], "end": s["end"]}
        if s["kind"] == "gait":
            turn = turn_between(clip, s["start"], s["end"])
            speed = speed_between(clip, s["start"], s["end"])
            side = "left" if turn > 0 else "right"
            d.update(turn=turn, speed=speed, backward=speed < 0,
                     path=("straight" if abs(turn) < TURN_MIN_DEG else
                           (f"circle_{side}" if abs(turn) >= CIRCLE_DEG else side)))
            change = _speed_change(clip, s["start"], s["end"])
            if change:
                d["speed_change"] = change
            if GAITS[s["name"]].lead:
                d["lead"] = s.get("lead", "right")
        else:
            d["facts"] = s.get("facts", {})
        out.append(d)
    return out


# ---- drawing words -----------------------------------------------------------------------------------------------
def _fits(group: str | None, species: str | None, facts: dict) -> bool:
    if group is None:
        return True
    if group == "side":
        return facts.get("side") in ("left", "right")
    return species in _GROUPS.get(group, ())


def _draw(entries: tuple[_Entry, ...], rng: np.random.Generator, species: str | None, band: int = 0,
          facts: dict | None = None) -> str:
    """One entry's phrase, drawn by weight among those that fit the speed band, the animal and the facts."""
    facts = facts or {}
    ok = [e for e in entries if str(band) in e[1] and _fits(e[3], species, facts)]
    w = np.array([e[2] for e in ok], dtype=float)
    phrase = ok[int(rng.choice(len(ok), p=w / w.sum()))][0]
    return phrase.replace("{side}", str(facts.get("side", ""))).replace("{foot}", _foot(species))


def _foot(species: str | None) -> str:
    return next((w for g, w in _FOOT.items() if species in _GROUPS[g]), "foot")


def _speed_word(m: dict, rng: np.random.Generator, lvl: int = 0) -> str:
    band = speed_band(m["speed"])
    if lvl >= 2:
        return ("slowly", "steadily", "quickly", "very fast")[band]
    words = _SPEED[band] + (_SPEED[3] if band == 2 and m["name"] in _GALLOPS else ())
    return str(rng.choice(words))


@dataclass(frozen=True)
class _Subject:
    """The animal word of one caption set (``plain``: the word of the tersest renderings), with its article forms."""
    word: str
    generic: bool
    plain: str

    @classmethod
    def draw(cls, species: str | None, rng: np.random.Generator, generic_p: float) -> "_Subject":
        """The species' word (SPECIES_P), a near-synonym of the same skeleton, or (generic_p) a generic word."""
        name = species.replace("_", " ") if species else None
        if name and rng.random() >= generic_p:
            syn = ANIMAL_WORDS.get(species, ())
            return cls(name if not syn or rng.random() < SPECIES_P else str(rng.choice(syn)), False, name)
        words, p = zip(*_GENERIC)
        return cls(str(words[int(rng.choice(len(words), p=np.array(p) / sum(p)))]), True, "animal")

    def at(self, lvl: int) -> "_Subject":
        return self if lvl < 2 else replace(self, word=self.plain)

    @property
    def a(self) -> str:
        vowel = self.word[0] in "aeiou" and not self.word.startswith(("ewe", "uni", "one"))
        return ("an " if vowel else "a ") + self.word

    @property
    def the(self) -> str:
        return "the " + self.word


def _cap(s: str) -> str:
    return s[:1].upper() + s[1:]


# ---- phrases -----------------------------------------------------------------------------------------------------
def _gait_phrase(m: dict, prev: dict | None, rng: np.random.Generator, species: str | None, *, technical: bool,
                 with_speed: bool, with_turn: bool, lvl: int, detail: bool = False,
                 nodir: bool = True) -> tuple[str, str]:
    """(3rd person, gerund) of one locomotion segment."""
    name, band = m["name"], speed_band(m["speed"])
    technical = technical or lvl >= 2
    particle = False
    if m.get("backward"):
        verb = (_GAIT[name][0] + " backwards" if name != "walk" else "backs up" if technical
                else _draw(_BACK_WORDS, rng, species, band))
        particle = True
    elif technical or rng.random() >= EVERYDAY_P:
        verb = _GAIT[name][0]
    else:
        ctx: list[str] = []                                    # "breaks into a trot", "sets off" after a stop
        if prev is not None and (prev["kind"] != "gait" or _GAIT_RANK[prev["name"]] < _GAIT_RANK[name]) \
                and lvl == 0 and rng.random() < 0.15:
            ctx = list(_BREAK_INTO.get(name, ()))
            ctx += list(_SET_OFF) if name == "walk" and prev["kind"] != "gait" else []
        verb = str(rng.choice(ctx)) if ctx else _draw(_GAIT_WORDS[name], rng, species, band)
        particle = " " in verb
    words = [verb]
    if not m.get("backward") and m["path"] == "straight" and lvl < 2:
        words.append(str(rng.choice(_FORWARD_PARTICLE if particle else _FORWARD)))
    tp = _turn_phrase(m, rng, lvl, nodir=nodir, adverbial=not particle) if with_turn else ("", "", False)
    if tp[2]:                                                  # "trots in a curve to the left"
        words.append(tp[0])
        tp = ("", "", False)
    if with_speed:
        words.append(_speed_word(m, rng, lvl))
    if lvl == 0 and not technical and rng.random() < MANNER_P:
        pool = (_MANNER_BACK if m.get("backward") else
                _MANNER_GAIT[band] + (_MANNER_PLAYFUL if name in ("bound", "pronk") else ()))
        manner = str(rng.choice(pool))
        if not with_speed:
            words.append(manner)
        elif re.fullmatch(r"\w+ly", words[-1]) and words[-1] != manner:      # "slowly and nervously"
            words[-1] += " and " + manner
    participle = False
    if detail:
        det = str(rng.choice((_GAIT[name][2],) + _GAIT_DETAIL[name])) if lvl == 0 else ""
        if det:
            participle = det.split()[0].endswith("ing")
            if participle:                                     # a participle phrase ("pushing off …") takes a comma
                words[-1] += ","
            words.append(det)
        if "lead" in m and lvl < 2:
            words.append(f"on the {m['lead']} lead")
    base = " ".join(w for w in words if w)
    change = m.get("speed_change") if lvl < 2 and (with_speed or rng.random() < 0.3) else None
    ch = str(rng.choice(_CHANGE[change])) if change else ""
    ger = _ing(base)
    if ch and tp[0]:                                          # one participle clause: ", speeding up and veering left"
        tail = f", {_ing(ch)} and {tp[1]}"
        return base + tail, ger + tail
    if ch or tp[0]:
        p3, pg = (ch, _ing(ch)) if ch else tp[:2]
        if participle:                                        # "…, pushing off with both hind legs together, and …"
            return f"{base}, and {p3}", f"{ger}, and {pg}"
        k = int(rng.integers(3)) if lvl == 0 and not detail else 0
        if k == 0:
            return f"{base} and {p3}", f"{ger} and {pg}"
        if k == 1:
            return f"{base}, {pg}", f"{ger}, {pg}"
        return f"{base} while {pg}", f"{ger} while {pg}"
    return base, ger


def _beh_phrase(m: dict, prev: dict | None, rng: np.random.Generator, species: str | None, *, lvl: int,
                manner: bool = True, detail: bool = False, context: bool = True) -> tuple[str, str]:
    """(3rd person, gerund) of one behaviour segment."""
    name, facts = m["name"], m.get("facts") or {}
    if detail:
        p = str(rng.choice((_BEH[name][2],) + _BEH_DETAIL.get(name, ()))) if lvl == 0 else _BEH[name][0]
        p = p.replace("{foot}", _foot(species))
        return p, _ing(p)
    if lvl >= 2:
        return _BEH[name][0], _BEH[name][1]
    ctx: tuple[str, ...] = ()
    if not context:
        pass
    elif prev is not None and prev["kind"] == "gait":
        ctx = _AFTER_GAIT.get(name, ())
    elif prev is not None and prev["name"] == "sit":
        ctx = _AFTER_SIT.get(name, ())
    if ctx and rng.random() < 0.4:
        p = str(rng.choice(ctx))
    elif name == "look_around" and facts.get("first") in ("left", "right") and rng.random() < 0.2:
        other = "right" if facts["first"] == "left" else "left"
        p = f"looks to its {facts['first']} and then to its {other}"
    else:
        p = _draw(_BEH_WORDS[name], rng, species, facts=facts)
    if manner and lvl == 0 and name in _MANNER_BEH and rng.random() < MANNER_P:
        p += " " + str(rng.choice(_MANNER_BEH[name]))
    return p, _ing(p)


def _phrases(meas: list[dict], rng: np.random.Generator, species: str | None, lvl: int,
             with_speed: bool = False) -> list[tuple[str, str]]:
    """The (3rd person, gerund) phrases of a clip's actions; a straight fast gait and the jump after it merged into one
    run-up phrase ("gets a running start and leaps forward") in RUNUP_P of such pairs."""
    out, i = [], 0
    while i < len(meas):
        m, prev = meas[i], (meas[i - 1] if i else None)
        nxt = meas[i + 1] if i + 1 < len(meas) else None
        if (nxt is not None and nxt["name"] in _RUNUP_JUMPS and m["kind"] == "gait" and m["name"] != "walk"
                and m["path"] == "straight" and not m["backward"] and rng.random() < RUNUP_P):
            lead = _RUNUP[int(rng.integers(len(_RUNUP)))]
            jump = _beh_phrase(nxt, m, rng, species, lvl=lvl, manner=False)
            out.append((f"{lead[0]} {jump[0]}", f"{lead[1]} {jump[0]}"))
            i += 2
            continue
        if m["kind"] == "gait":
            out.append(_gait_phrase(m, prev, rng, species, technical=False, with_speed=with_speed, with_turn=True,
                                    lvl=lvl))
        else:
            out.append(_beh_phrase(m, prev, rng, species, lvl=lvl))
        i += 1
    return out


def _and_list(items: list[str]) -> str:
    """"a", "a and b", "a, b and c"."""
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


_THEN = ((", then {t}", 3), (", and then {t}", 2), (" and then {t}", 1), (", after that {t}", 1),
         (", and next {t}", 1), (" before {g}", 1), (", then {t}", 1))
_THEN_GERUND = ((", then {g}", 3), (", and then {g}", 2), (", after that {g}", 1), (", followed by {g}", 2),
                (" before {g}", 1), (" and then {g}", 1))


def _join(items: list[tuple[str, str]], rng: np.random.Generator, gerund: bool = False, lvl: int = 0) -> str:
    """Actions in order joined by sequence words ("then", "before", "after that", "followed by", "and finally")."""
    out = items[0][1] if gerund else items[0][0]
    if len(items) > 1 and not gerund and lvl == 0 and rng.random() < 0.12:
        out = "first " + out
    table = _THEN_GERUND if gerund else _THEN
    last = ""
    for k, (t, g) in enumerate(items[1:], 1):
        if lvl >= 2 and k < len(items) - 1:                       # tersest: "a, b, c, then d"
            out += f", {g if gerund else t}"
            continue
        if lvl >= 1:
            out += f", then {g if gerund else t}"
            continue
        if k == len(items) - 1 and len(items) >= 3 and rng.random() < 0.3:
            out += f", and finally {g if gerund else t}"
            continue
        w = np.array([x[1] if x[0] != last else 0.0 for x in table], dtype=float)
        last = table[int(rng.choice(len(table), p=w / w.sum()))][0]
        out += last.format(t=t, g=g)
    return out


# ---- length ------------------------------------------------------------------------------------------------------
def approx_tokens(text: str) -> int:
    """A cautious estimate of the text encoder's token count (WordPiece, [CLS] and [SEP] included): a word is one
    token, one more per 4 letters past 6 and one more for an inflection (-s, -ing, -ly, -ed) on a word of 5+ letters;
    a punctuation mark is one."""
    n = 2 + len(re.findall(r"[^\w\s]", text))
    for w in re.findall(r"\w+", text):
        n += 1 + max(0, (len(w) - 6) // 4) + (len(w) >= 5 and w.endswith(("s", "ing", "ly", "ed")))
    return n


def _fit(render: Callable[[int], str]) -> str:
    """The richest rendering (level 0 → 2) whose estimate fits MAX_TOKENS (else the tersest)."""
    for lvl in range(3):
        text = re.sub(r"\s+", " ", render(lvl)).strip()
        if approx_tokens(text) <= MAX_TOKENS:
            return text
    return text


# ---- the six styles ----------------------------------------------------------------------------------------------
def _end(text: str, rng: np.random.Generator, casual: bool = False) -> str:
    return text if casual and rng.random() < NO_PERIOD_P else text + "."


def _style_short(meas, subj: _Subject, rng, sp, lvl: int) -> str:
    acts = _phrases(meas, rng, sp, lvl)
    r = rng.random() if lvl == 0 else 1.0
    if r < 0.12 and not subj.generic:                               # "Dog trotting along."
        text = f"{subj.word} {_join(acts, rng, True, lvl)}"
    elif r < 0.24:                                                  # "A dog trotting along." / "A horse, galloping."
        text = f"{subj.a}{',' if rng.random() < 0.5 else ''} {_join(acts, rng, True, lvl)}"
    elif r < 0.36:
        text = f"{subj.the} {_join(acts, rng, False, lvl)}"
    else:
        text = f"{subj.a} {_join(acts, rng, False, lvl)}"
    return _end(_cap(text), rng, casual=True)


_ONE_SENTENCE = ("{The} is {g}", "{The} is {g}", "{A} is {g}", "{A} {g}", "This is {a} {g}", "Here {a} is {g}",
                 "{A} can be seen {g}", "We see {a} {g}", "The clip shows {a} {g}")


def _style_one_sentence(meas, subj: _Subject, rng, sp, lvl: int) -> str:
    g = _join(_phrases(meas, rng, sp, lvl), rng, True, lvl)
    tmpl = str(rng.choice(_ONE_SENTENCE)) if lvl == 0 else "{The} is {g}"
    return _end(_cap(tmpl.format(The=subj.the, A=subj.a, a=subj.a, g=g)), rng, casual=True)


def _style_simple(meas, subj: _Subject, rng, sp, lvl: int) -> str:
    sents, said = [], ""
    for i, m in enumerate(meas):
        prev = meas[i - 1] if i else None
        if i == 0:
            s = _cap(subj.the if rng.random() < 0.7 else subj.a)
        elif lvl >= 1:
            s = "Then it" if lvl == 1 else "It"
        else:
            last = i == len(meas) - 1 and len(meas) >= 3
            s = str(rng.choice([x for x in ["It", "Then it", "Next it", "After that it", f"Then the {subj.word}"]
                                + (["Finally it"] if last else []) if x != said]))
        said = s
        if m["kind"] == "gait":
            p = _gait_phrase(m, prev, rng, sp, technical=False, with_speed=False, with_turn=lvl >= 1, lvl=lvl,
                             nodir=False)[0]
            sents.append(f"{s} {p}.")
            if m["path"] != "straight" and lvl == 0:
                tp = _turn_phrase(m, rng, lvl, nodir=False)[0]
                k = int(rng.integers(3)) if lvl == 0 else 0
                sents.append(f"It {tp}." if k == 0 else f"Along the way it {tp}." if k == 1 else f"It {tp} as it goes.")
        else:
            sents.append(f"{s} {_beh_phrase(m, prev, rng, sp, lvl=lvl, manner=False)[0]}.")
    return " ".join(sents)


def _style_speed(meas, subj: _Subject, rng, sp, lvl: int) -> str:
    acts = _phrases(meas, rng, sp, lvl, True)
    return f"{_cap(subj.the)} {_join(acts, rng, False, lvl)}."


def _style_detailed(meas, subj: _Subject, rng, sp, lvl: int) -> str:
    det = []
    for i, m in enumerate(meas):
        prev = meas[i - 1] if i else None
        if m["kind"] == "gait":
            det.append(_gait_phrase(m, prev, rng, sp, technical=True, with_speed=True, with_turn=True, lvl=lvl,
                                    detail=True, nodir=False)[0])
        else:
            det.append(_beh_phrase(m, prev, rng, sp, lvl=lvl, detail=True)[0])
    if lvl >= 2:
        return f"{_cap(subj.the)} {_join([(d, d) for d in det], rng, False, lvl)}."
    out = det[0]
    for d in det[1:]:
        out += (str(rng.choice(["; then it ", "; then it ", "; after that it ", "; next it "])) if lvl == 0
                else "; then it ") + d
    return f"{_cap(subj.the)} {out}."


def _style_path(meas, subj: _Subject, rng, sp, lvl: int) -> str:
    kinds = []
    for i, m in enumerate(meas):
        g = _GAIT[m["name"]][1] if m["kind"] == "gait" else \
            _beh_phrase(m, None, rng, sp, lvl=lvl, manner=False, context=False)[1]
        if g not in kinds:
            kinds.append(g)
    what = _cap(_and_list(kinds))
    loco = [m for m in meas if m["kind"] == "gait"]
    k = int(rng.integers(4)) if lvl == 0 else 0
    if loco:
        paths = list(dict.fromkeys(_path_noun(m, rng, lvl) for m in loco))
        path = _and_list(paths) if lvl >= 2 else " and then ".join(paths)
        stops = any(m["kind"] != "gait" and m["name"] not in _TRAVELS for m in meas)
        rest = ", stopping in place for the rest" if stops and lvl < 2 else ""
        if k == 0:
            return f"{what}: {subj.the} moves along {path}{rest}."
        if k == 1:
            return f"{what} along {path}{rest}."
        if k == 2:
            return f"Motion: {what.lower()}; path: {path}{rest}."
        return f"{what}, following {path}{rest}."
    travel = next((_TRAVELS[m["name"]] for m in meas if m["name"] in _TRAVELS), None)
    if travel:
        return f"{what}: {subj.the} moves forward {travel}."
    if k == 1:
        return f"{what} on the spot: {subj.the} does not travel."
    if k == 2:
        return f"{what}, staying in one place."
    return f"{what} in place: {subj.the} stays where it is."


_RENDER = (_style_short, _style_one_sentence, _style_simple, _style_speed, _style_detailed, _style_path)


def make_captions(clip: MotionClip, segments: list[dict], rng: np.random.Generator, species: str | None = None,
                  generic_p: float = 0.25) -> list[str]:
    """Six captions (one per style in :data:`STYLES`) for a clip from its executed segments and its measured motion."""
    meas = [m for m in measure(clip, segments) if not (m["kind"] != "gait" and m["end"] - m["start"] < 0.3)]
    subj = _Subject.draw(species, rng, generic_p)
    return [_fit(lambda lvl, f=f: f(meas, subj.at(lvl), rng, species, lvl)) for f in _RENDER]


def plain_caption(segments: list[dict], species: str) -> str:
    """The plainest sentence for a clip, as a new user types it: "A dog gallops forward.", "A horse trots and turns
    left, then stands still." — the gait's or behaviour's own verb (:data:`_GAIT`, :data:`_BEH`), the measured path
    (the dataset index's ``path``/``backward`` fields), the species' own name. Why: the six styles say the everyday
    words 70 % of the time and the plain subject-verb-forward sentence almost never (19 of 37,000 training captions
    end "gallops forward", none "A dog gallops forward."), and a model trained on them stalled on exactly that prompt."""
    parts = []
    for m in segments:
        if m.get("kind") == "gait":
            verb = _GAIT[m["name"]][0]
            path = m.get("path", "straight")
            if m.get("backward"):
                parts.append("walks backward" if m["name"] == "walk" else f"{verb} backward")
            elif path == "straight":
                parts.append(f"{verb} forward")
            elif path.startswith("circle_"):
                parts.append(f"{verb} in a circle to the {path.split('_')[1]}")
            else:
                parts.append(f"{verb} and turns {path}")
        elif m.get("name") in _BEH:
            parts.append(_BEH[m["name"]][0])
    merged = [p for i, p in enumerate(parts) if i == 0 or p != parts[i - 1]]      # "trots forward, then trots forward"
    if not merged:
        return ""
    body = merged[0] if len(merged) == 1 else ", then ".join(merged)
    word = species.replace("_", " ")
    return f"{'An' if word[:1].lower() in 'aeiou' else 'A'} {word} {body}."


# ---- reading turns back from captions (the agreement check) ---------------------------------------------------
_TURN_VERB = re.compile(
    r"\b(?:(?:turn(?:s|ed|ing)?|u-turns?)(?!\s+(?:its|the|his|her)\s+(?:head|neck|face|gaze|eyes|ears?)\b)"
    r"|curv(?:e|es|ed|ing)|circl(?:e|es|ed|ing)|veer(?:s|ed|ing)?|arc(?:s|ed|ing)?|swing(?:s|ing)?|swung"
    r"|swerv(?:e|es|ed|ing)|wheel(?:s|ed|ing)?|bend(?:s|ing)?|hook(?:s|ed|ing)?|cut(?:s|ting)?|bank(?:s|ed|ing)?"
    r"|loop(?:s|ed|ing)?|drift(?:s|ed|ing)?|doubl(?:e|es|ed|ing)\s+back|(?:hang(?:s|ing)?|hung)\s+a)\b", re.IGNORECASE)
_DIRECTION = r"\b(counter-?clockwise|anti-?clockwise|clockwise|left|right)(?:wards?)?\b"
_TURN_RE = re.compile(_TURN_VERB.pattern + r"(?:(?!\b(?:look|glanc|peer|check))[^.;,:])*?" + _DIRECTION,
                      re.IGNORECASE)
_TURN_NOUN_RE = re.compile(r"\b(left|right)(?:-hand(?:ed)?)?\s+(?:u-turn|turn|curve|bend|arc|loop|circle|hook)s?\b",
                           re.IGNORECASE)
_CLOCK = {"counterclockwise": "left", "counter-clockwise": "left", "anticlockwise": "left", "anti-clockwise": "left",
          "clockwise": "right"}


def caption_turns(text: str) -> set[str]:
    """The turn directions ("left"/"right") a caption states: a turning word followed in the same clause by a side
    or (counter/anti)clockwise ("veers to the left", "circles anticlockwise"), or "a left turn"; head movements
    ("looks left", "turns its head to the right") are not turns."""
    out = {m.group(1).lower() for m in _TURN_NOUN_RE.finditer(text)}
    for m in _TURN_RE.finditer(text):
        w = m.group(m.lastindex).lower()
        out.add(_CLOCK.get(w, w))
    return out


def turns_agree(captions: list[str], measured: list[dict], margin: float = 0.2) -> bool | None:
    """Whether the captions' turn words match the measured turns (None: the clip does not turn).

    Every direction a caption names must be one the clip turns (by at least (1 − margin)·TURN_MIN_DEG), and where
    the clip clearly turns one way only (by (1 + margin)·TURN_MIN_DEG or more) at least one caption must say so."""
    loco = [m for m in measured if m["kind"] == "gait"]
    side = lambda m: "left" if m["turn"] > 0 else "right"  # noqa: E731
    loose = {side(m) for m in loco if abs(m["turn"]) >= (1 - margin) * TURN_MIN_DEG}
    strict = {side(m) for m in loco if abs(m["turn"]) >= (1 + margin) * TURN_MIN_DEG}
    said = set().union(*(caption_turns(c) for c in captions)) if captions else set()
    if not strict and not said:
        return None
    return said <= loose and (len(strict) != 1 or bool(said))
