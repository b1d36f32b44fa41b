"""Prompts that name an animal Kirin cannot animate: a bird, a person, a snake… Kirin moves quadrupeds only, so the
motion is made on the nearest quadruped and the user is told so in one sentence (issue #17, bad input).

"Nearest" is by how the animal moves: hopping bipeds → a rabbit, big running birds → a deer, small birds → a cat,
penguins → a pig (short legs, a waddle), primates and people → a bear (plantigrade, rears up), animals without legs or
with more than four → a dog (the most general gaits in the data). The word is replaced in the prompt the network
reads, so the text condition is one it was trained on.
"""
from __future__ import annotations

import re
from functools import lru_cache
from typing import Callable

_GROUPS: dict[str, tuple[str, ...]] = {
    "rabbit": ("kangaroo", "wallaby"),
    "deer": ("ostrich", "emu", "rhea"),
    "cat": ("bird", "chicken", "hen", "rooster", "duck", "goose", "swan", "eagle", "hawk", "falcon", "owl",
            "parrot", "pigeon", "crow", "raven", "sparrow", "turkey", "flamingo", "seagull", "gull"),
    "pig": ("penguin",),
    "bear": ("human", "person", "man", "woman", "boy", "girl", "child", "monkey", "ape", "gorilla",
             "chimpanzee", "chimp", "baboon", "orangutan", "lemur"),
    "dog": ("snake", "worm", "fish", "shark", "whale", "dolphin", "eel", "octopus", "squid", "jellyfish", "spider",
            "insect", "ant", "beetle", "crab", "lobster", "scorpion", "centipede", "caterpillar", "slug", "snail",
            "robot", "dragon", "dinosaur", "t-rex"),
}
NEAREST: dict[str, str] = {w: q for q, words in _GROUPS.items() for w in words}
_PLURAL = {"woman": "women", "man": "men", "child": "children", "goose": "geese", "mouse": "mice", "fish": "fish"}
_WORD = re.compile(r"[A-Za-z][A-Za-z\-]*")


def _lookup(word: str) -> tuple[str, str, bool] | None:
    """(the animal, its nearest quadruped, whether the word was plural) or None."""
    w = word.lower()
    if w in NEAREST:
        return w, NEAREST[w], False
    for singular, plural in _PLURAL.items():
        if w == plural and singular in NEAREST:
            return singular, NEAREST[singular], True
    if w.endswith("s") and w[:-1] in NEAREST:
        return w[:-1], NEAREST[w[:-1]], True
    return None


def quadruped_prompt(prompt: str, say: Callable[[str], None] = print) -> str:
    """The prompt with every non-quadruped animal word replaced by its nearest quadruped (said once per word)."""
    if not prompt:
        return prompt
    said: set[str] = set()
    out, last = [], 0
    for m in _WORD.finditer(prompt):
        hit = _lookup(m.group(0))
        if hit is None:
            continue
        word, quad, plural = hit
        out.append(prompt[last:m.start()])
        new = quad + ("s" if plural and quad != "deer" else "")
        out.append(new if m.group(0)[0].islower() else new.capitalize())
        last = m.end()
        if word not in said:
            said.add(word)
            say(f"kirin: a {word} is not a quadruped, so the motion is made on a {quad} (the nearest quadruped "
                f"Kirin animates).")
    out.append(prompt[last:])
    return "".join(out)


GENERIC_WORDS = ("four-legged animal", "animal", "creature", "quadruped")


@lru_cache(maxsize=1)
def animal_words() -> dict[str, str]:
    """Every word or phrase the captions use for an animal (``ANIMAL_WORDS``: the species' name and its synonyms,
    lower case) → its species; the one list the prompt readers share."""
    from ..data.captions.vocabulary import ANIMAL_WORDS
    return {w.lower(): species for species, words in ANIMAL_WORDS.items()
            for w in (species.replace("_", " "), *words)}


def prompt_species(prompt: str) -> str:
    """The species the prompt names first ('dog', 'horse', …; "mountain lion", "horses" included), '' where it
    names none we know."""
    words = [m.group(0).lower() for m in _WORD.finditer(prompt or "")]
    names = animal_words()
    for i in range(len(words)):
        for n in (3, 2, 1):
            phrase = " ".join(words[i:i + n])
            hit = names.get(phrase) or next((names[phrase[:-k]] for k in (1, 2)
                                             if phrase.endswith("es"[2 - k:]) and phrase[:-k] in names), None)
            if hit and i + n <= len(words):
                return hit
    return ""


__all__ = ["GENERIC_WORDS", "NEAREST", "animal_words", "prompt_species", "quadruped_prompt"]
