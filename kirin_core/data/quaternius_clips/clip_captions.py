"""The six fixed captions of each Quaternius clip (step 5 of :mod:`kirin_core.data.quaternius_clips`): a small
table keyed by clip name with the species word — separate from the motion so the wording can be read and changed in
one place."""
from __future__ import annotations

from ...errors import KirinError

SPECIES_WORDS = {"alpaca": ("alpaca", "llama-like animal"), "cow": ("cow", "cattle"), "deer": ("deer", "stag"),
                 "horse": ("horse", "pony"), "husky": ("husky", "dog"), "shiba_inu": ("shiba inu", "dog"),
                 "wolf": ("wolf", "canine")}

# Six styles per clip kind (paper's prompt styles: short; one sentence; simple sentences with global movement;
# speed/style/sequence; detailed; motion type and path). {a} = "a husky", {the} = "the husky", {x} = species word.
_CAPTIONS: dict[str, tuple[str, str, str, str, str, str]] = {
    "walk": ("{a} walks forward",
             "{the} walks steadily forward at a relaxed pace.",
             "{the} walks. It moves straight ahead. Its legs step one after another.",
             "{a} walks forward slowly and evenly, with a calm, regular rhythm.",
             "{the} walks straight ahead on all four legs, lifting each foot in turn while its head nods gently "
             "and its tail sways.",
             "walking; straight line forward"),
    "gallop": ("{a} gallops forward",
               "{the} runs forward at a fast gallop.",
               "{the} gallops. It runs straight ahead. Its body stretches and gathers with every stride.",
               "{a} gallops forward fast, with long bounding strides and a steady rhythm.",
               "{the} gallops straight ahead at full speed, reaching far with its front legs and pushing off hard "
               "with its hind legs, its back flexing with each stride.",
               "galloping; fast run straight forward"),
    "gallop_jump": ("{a} gallops and leaps",
                    "{the} gallops forward and jumps high in the middle of its run.",
                    "{the} runs forward. It jumps into the air. It lands and keeps galloping.",
                    "{a} gallops fast, then springs into a big leap and lands running.",
                    "{the} is galloping forward when it gathers its hind legs, launches itself over an imaginary "
                    "obstacle with its front legs tucked, and lands back in its stride.",
                    "gallop then jump; forward in a straight line"),
    "idle": ("{a} stands idle",
             "{the} stands still in place, breathing calmly.",
             "{the} stands on the spot. It does not move forward. It breathes and shifts slightly.",
             "{a} stands quietly and slowly, only its chest and head moving a little.",
             "{the} stands with all four feet on the ground, relaxed, its body rising and falling gently as it "
             "breathes and its head moving a little.",
             "idle standing; stays in place"),
    "idle_2": ("{a} stands and looks around",
               "{the} stands in place and moves its head as it looks around.",
               "{the} stands still. It turns its head. It looks around calmly.",
               "{a} stands idle and slowly looks about, at a calm, unhurried pace.",
               "{the} stands on the spot with its feet planted, raising and turning its head to look around, then "
               "settles again, its tail moving a little.",
               "idle with head movement; stays in place"),
    "idle_headlow": ("{a} stands with its head low",
                     "{the} stands still with its head lowered towards the ground.",
                     "{the} stands in place. It keeps its head down low. It breathes slowly.",
                     "{a} stands calmly, slowly, with its head held low near the ground.",
                     "{the} stands with all four feet planted and its neck stretched down so that its head hangs "
                     "low near the ground, its body breathing gently.",
                     "idle with lowered head; stays in place"),
    "eating": ("{a} eats grass",
               "{the} lowers its head and eats grass.",
               "{the} stands in place. It lowers its head to the ground. It grazes.",
               "{a} bends its neck down slowly and grazes, nibbling the grass at a calm pace.",
               "{the} stands still with its feet planted, lowers its head all the way to the ground and chews on "
               "the grass, moving its head a little as it eats.",
               "grazing; stays in place"),
    "death": ("{a} collapses and dies",
              "{the} staggers, falls over onto its side and lies still.",
              "{the} stands. It loses its strength. It falls to the ground and stops moving.",
              "{a} suddenly weakens, sinks down and falls over, then lies motionless.",
              "{the} buckles at the legs, its body tipping over as it collapses to the ground, and ends lying on "
              "its side without moving.",
              "falling down dead; stays in place"),
    "jump_toidle": ("{a} jumps and lands",
                    "{the} leaps forward into the air, lands and comes to a standstill.",
                    "{the} jumps. It flies through the air. It lands and stands still.",
                    "{a} springs up in one quick jump, then lands and settles to a stop.",
                    "{the} pushes off with its hind legs and jumps, stretching its body in the air, lands on its "
                    "front legs and then stands idle.",
                    "jump then stand; one leap, then stays in place"),
    "attack_headbutt": ("{a} headbutts",
                        "{the} lowers its head and butts forward.",
                        "{the} stands. It drops its head. It thrusts its head forward to strike.",
                        "{a} quickly ducks its head and rams forward in one forceful headbutt.",
                        "{the} braces its legs, lowers its head and neck and lunges its head forward in a strong "
                        "butt, then pulls back to standing.",
                        "headbutt attack; in place"),
    "attack_kick": ("{a} kicks backwards",
                    "{the} kicks out hard with its hind legs.",
                    "{the} shifts its weight forward. It lifts its hind legs. It kicks back.",
                    "{a} quickly puts its weight on its front legs and kicks backwards with force.",
                    "{the} lowers its head, leans onto its front legs and lashes out behind it with both hind legs, "
                    "then sets them down again.",
                    "hind-leg kick; in place"),
    "attack": ("{a} attacks",
               "{the} lunges forward and snaps with its jaws.",
               "{the} crouches. It lunges forward. It bites and pulls back.",
               "{a} makes a quick, aggressive lunge and bite, then recovers.",
               "{the} lowers its front, springs forward with its head stretched out to bite, and then steps back "
               "into its stance.",
               "bite attack; short lunge forward"),
    "idle_hitreact1": ("{a} flinches",
                       "{the} flinches as if it has been hit.",
                       "{the} stands. Something hits it. It recoils and recovers.",
                       "{a} jerks suddenly as if struck, then quickly recovers.",
                       "{the} is standing when it suddenly recoils, its body jolting and its head jerking as if it "
                       "was hit, before it steadies itself again.",
                       "hit reaction; in place"),
    "idle_hitreact2": ("{a} recoils from a hit",
                       "{the} is struck and recoils, then steadies itself.",
                       "{the} stands still. It gets hit. It jolts and steadies.",
                       "{a} recoils sharply from a blow and then quickly regains its stance.",
                       "{the} stands with its feet planted, then its body jolts away from an impact, its head and "
                       "neck jerking, and it settles back into standing.",
                       "hit reaction; in place"),
}
_ALIASES = {"idle_2_headlow": "idle_headlow", "jump_toidle": "jump_toidle"}


def _article(word: str) -> str:
    return ("an " if word[0] in "aeiou" else "a ") + word


def captions_for(species: str, clip: str) -> list[str]:
    """Six captions (one per style) of a Quaternius clip; the species word is used in most, a paraphrase word
    ("dog", "pony"…) in one, chosen deterministically from the clip."""
    key = clip.lower()
    key = _ALIASES.get(key, key)
    if key not in _CAPTIONS:
        raise KirinError(f"No captions for the Quaternius clip {clip!r}.")
    word, alt = SPECIES_WORDS[species]
    alt_slot = (sum(map(ord, species + clip)) % 5) + 1          # one of styles 2..6 uses the paraphrase word
    out = []
    for k, tpl in enumerate(_CAPTIONS[key]):
        w = alt if k == alt_slot and not tpl.startswith(("walking", "galloping")) else word
        text = tpl.format(a=_article(w), the="the " + w, x=w)
        text = text[0].upper() + text[1:] if k in (1, 2, 3, 4) else text
        if "{" not in tpl and k == 5:
            text = f"{word}: {text}"
        out.append(text)
    return out
