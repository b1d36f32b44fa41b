"""Prompts that ask for one action after another ("a dog trots, then stops and lies down"): read as a sequence of
clauses, each generated in its own window and joined with :func:`kirin_core.diffusion.direct.sequence_features`
(the long-sequence machinery of issue 23: each window holds the end of the one before and eases free), the way
TEACH (Athanasiou et al. 2022) and PriorMDM's DoubleTake (Shafir et al. 2023) compose actions — instead of asking
one window to fit both. The shipped network, given such a prompt whole, did the second action in a quarter of
held-out samples (MODEL_CARD, issue 17).

The clause joins are the sequence words our own caption grammar writes (:mod:`kirin_core.data.captions.phrases`
``_THEN``/``_THEN_GERUND``, :mod:`.styles`: "then", "and then", "after that", "and next", "before", "followed by",
"and finally"), so each clause is a prompt of the kind the network was trained on; "X after Y-ing" is read in time
order (Y, then X). A clause without its own subject gets the first clause's ("the dog"); a gerund clause is written
the way the captions write fragments ("The dog, lying down."); sentences are actions in order too ("The dog rolls
over. It stands up."). The length is shared evenly; a prompt whose clauses
would get less than :data:`MIN_SEGMENT_SECONDS` each keeps its last clauses together.
"""
from __future__ import annotations

import re

MIN_SEGMENT_SECONDS = 1.5
_JOIN = re.compile(r"\s*(?:[,;]\s*(?:and\s+)?(?:then|after\s+that|afterwards|next|finally)\b"
                   r"|\s(?:and\s+)?then\b|\s+and\s+(?:next|finally|afterwards)\b"
                   r"|,?\s+followed\s+by\b|,?\s+before\b)\s*", re.I)
_AFTER = re.compile(r"^(?P<main>.+?),?\s+after\s+(?P<first>\w+ing\b.*)$", re.I)
_SENTENCE = re.compile(r"(?<=[.!?])\s+(?=\w)")
_OPENING = re.compile(r"^(?:(?:and\s+)?(?:then|after\s+that|afterwards|next|finally)\b,?\s*|and\s+)", re.I)
_DETERMINER = r"(?:a|an|the|this|that|one|my|our|your|his|her|their|some)"
_LEAD = re.compile(rf"^\s*{_DETERMINER}\s+", re.I)
_PRONOUN = re.compile(r"^(?:it|he|she|they)\s+(?=\w)", re.I)


def _animal_words() -> list[str]:
    """Every animal word of the captions and the template's presets, longest first ("sled dog" before "dog")."""
    from .prompt_animals import animal_words
    words = set(animal_words()) | {"animal", "creature", "quadruped"}
    return sorted(words, key=len, reverse=True)


def subject_of(clause: str) -> str | None:
    """The animal the clause is about, as "the <words>" ("a big grey wolf runs" → "the big grey wolf"), or None."""
    low = clause.lower()
    lead = _LEAD.match(low)
    if lead is None:
        return None
    rest = low[lead.end():]
    words = rest.split()
    hits = [m for w in _animal_words() for m in re.finditer(rf"\b{re.escape(w)}s?\b", rest)
            if len(rest[:m.start()].split()) <= 2]        # up to two adjectives before the animal word
    if hits:                                              # the first word that names one ("a dog does a roll")
        m = min(hits, key=lambda h: (h.start(), -h.end()))
        return "the " + rest[:m.end()]
    return ("the " + words[0].strip(",.;")) if words else None


def split_clauses(prompt: str) -> list[str]:
    """The prompt's actions in time order (one element: not a sequence): its sentences, each split at the
    sequence words."""
    out: list[str] = []
    sentences: list[str] = []
    for piece in _SENTENCE.split(prompt.strip()):          # "Mr. Dog trots." is one sentence
        if sentences and len(sentences[-1].split()) < 2:
            sentences[-1] += " " + piece
        else:
            sentences.append(piece)
    for sentence in sentences:
        text = _OPENING.sub("", sentence.strip().rstrip(".!?"))
        for p in (p.strip(" ,;") for p in _JOIN.split(text)):
            if not p:
                continue
            m = _AFTER.match(p)
            out += [m.group("first"), m.group("main")] if m else [p]
    return out


def _sentence(clause: str, subject: str | None) -> str:
    c = _OPENING.sub("", clause.strip())
    if _LEAD.match(c) and subject_of(c):
        body = c
    elif subject is None:
        body = c
    elif _PRONOUN.match(c):
        body = _PRONOUN.sub(subject + " ", c, count=1)
    elif re.match(r"^\w+ing\b", c, re.I):
        body = f"{subject}, {c}"
    else:
        body = f"{subject} {c}"
    return body[0].upper() + body[1:] + "."


def sequence_parts(prompt: str | None, seconds: float) -> list[tuple[str, float]] | None:
    """``[(clause prompt, seconds), …]`` for a prompt of two or more actions one after another, None otherwise."""
    if not prompt:
        return None
    clauses = split_clauses(prompt)
    most = int(float(seconds) // MIN_SEGMENT_SECONDS)
    if len(clauses) < 2 or most < 2:
        return None
    if len(clauses) > most:                    # too short for all: the last ones share a window
        clauses = clauses[:most - 1] + [", then ".join(clauses[most - 1:])]
    subject = next((s for s in map(subject_of, clauses) if s), None)
    each = float(seconds) / len(clauses)
    return [(_sentence(c, subject), each) for c in clauses]


__all__ = ["MIN_SEGMENT_SECONDS", "sequence_parts", "split_clauses", "subject_of"]
