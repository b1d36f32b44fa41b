"""The caption grammar's word tables: everyday verbs and idioms per gait and behaviour (with the speed bands and
animal groups they fit), speed and manner words, animal words, turn phrases, and the gerund rule (:func:`_ing`) that
needs the tables' verbs. Tables only, no drawing: :mod:`.phrases` draws from them, :mod:`.plain` and the styles say
their plain forms. Kept apart so the vocabulary can be read and extended in one place."""
from __future__ import annotations

import re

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


# ---- turn phrases ------------------------------------------------------------------------------------------------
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
