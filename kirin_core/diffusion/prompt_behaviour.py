"""Which behaviour a prompt asks for, read by its nearest training captions, and the prompt expanded with the words
the network answers to for it (numpy).

Why (issue #17, "new wording fails"): the network hears some phrasings of a behaviour far better than others. On the
shipped model, six first draws each: "A horse rears up." and "The dog rears up on its hind legs." rear 6 of 6, while
"The animal rises up on its hind legs." — a caption it was trained on — rears 1 of 6, and "the goat rises up on its
hind legs" 2. The sentence encoder (MiniLM) knows the phrasings mean the same: with the animal words made one word
("animal"; the species is not what tells two behaviours apart), a prompt's nearest training captions are captions of
clips of the same behaviour. So the prompt is read by its k nearest captions among a bank of training captions (each
labelled with what its clip does: one behaviour, one gait, or several segments), and where they agree on one
behaviour the prompt is kept and one sentence added: "The <animal> <the captions' main verb for it>." ("rears up",
"sits down", "wags its tail", …; :mod:`kirin_core.data.captions.vocabulary`). The prompt scorer and the sampling
priors read the expanded prompt too. A prompt whose neighbours move (a gait) or do several things is left as it is.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import KirinError
from ..fileio import load_npz, save_npz

DEFAULT_PATH = Path(__file__).resolve().parents[2] / "models" / "kirin_behaviour_bank.npz"
FORMAT, VERSION = "kirin-behaviour-bank", 1
K = 10                  # neighbours that vote
MIN_SHARE = 0.6         # of the neighbours' similarity-weighted votes, for a behaviour to be read
MIN_SIMILARITY = 0.7    # the nearest caption's cosine similarity below which the prompt is not read at all
MOVING, MIXED = "move", "mixed"          # labels of captions whose clips travel in a gait, or do several things


def _animal_pattern() -> re.Pattern:
    from .prompt_animals import GENERIC_WORDS, animal_words
    names = set(animal_words()) | set(GENERIC_WORDS)
    alts = "|".join(re.escape(n) for n in sorted(names, key=len, reverse=True))
    return re.compile(r"\b(" + alts + r")(e?s)?\b", re.IGNORECASE)


_ANIMALS: re.Pattern | None = None


def one_animal_word(text: str) -> str:
    """``text`` with every animal word or phrase ("the grey wolf", "kitty", "horses") made "animal"."""
    global _ANIMALS
    if _ANIMALS is None:
        _ANIMALS = _animal_pattern()
    return _ANIMALS.sub("animal", text or "")


def behaviour_phrase(name: str) -> str:
    """The captions' main third-person phrase for a behaviour ("rears up")."""
    from ..data.captions.vocabulary import _BEH
    if name not in _BEH:
        raise KirinError(f"Unknown behaviour {name!r} for a prompt's reading.")
    return _BEH[name][0]


def sentence_vector(encoder, text: str) -> np.ndarray:
    """(D,) unit mean token feature of a text with its animal words made one (the bank's space); ``encoder`` is a
    run-time text encoder (:func:`kirin_core.diffusion.conditions.get_encoders`)."""
    tok = np.asarray(encoder.encode_tokens([one_animal_word(text)])[0], np.float64)
    v = tok.mean(0) if len(tok) else np.zeros(tok.shape[-1])
    return v / max(float(np.linalg.norm(v)), 1e-12)


@dataclass
class BehaviourBank:
    """Training captions' unit sentence vectors (int8, ×127) and what each one's clip does."""
    vectors: np.ndarray            # (N, D) int8
    labels: np.ndarray             # (N,) int index into names
    names: list[str]               # behaviour names, then MOVING and MIXED
    meta: dict = field(default_factory=dict)
    _unit: np.ndarray | None = field(default=None, repr=False, compare=False)   # float32 vectors, made once

    def read(self, vector: np.ndarray) -> tuple[str, float, float]:
        """(label, its share of the K nearest captions' similarity-weighted votes, nearest similarity)."""
        if self._unit is None or len(self._unit) != len(self.vectors):
            self._unit = self.vectors.astype(np.float32) / 127.0
        sim = self._unit @ np.asarray(vector, np.float32)
        top = np.argpartition(-sim, min(K, len(sim) - 1))[:K]
        w = np.maximum(sim[top], 0.0)
        votes = np.bincount(self.labels[top], weights=w, minlength=len(self.names))
        best = int(np.argmax(votes))
        return self.names[best], float(votes[best] / max(votes.sum(), 1e-12)), float(sim[top].max())

    def expand(self, prompt: str, encoder, species: str = "") -> str:
        """The prompt, with "The <animal> <phrase>." added where its nearest captions agree on one behaviour."""
        if not prompt or not prompt.strip():
            return prompt
        label, share, near = self.read(sentence_vector(encoder, prompt))
        if near < MIN_SIMILARITY or share < MIN_SHARE or label in (MOVING, MIXED):
            return prompt
        animal = species.replace("_", " ") if species else "animal"
        head = prompt.rstrip()
        sep = " " if head[-1:] in ".!?" else ". "
        return f"{head}{sep}The {animal} {behaviour_phrase(label)}."

    def save(self, path: str | os.PathLike, overwrite: bool = False) -> Path:
        import json
        return save_npz(path, {"vectors": self.vectors, "labels": self.labels.astype(np.int16),
                               "names": np.array(self.names), "format": np.array(FORMAT),
                               "version": np.array(VERSION), "meta": np.array(json.dumps(self.meta))},
                        overwrite=overwrite)

    @classmethod
    def load(cls, path: str | os.PathLike | None = None) -> "BehaviourBank":
        import json
        d = load_npz(path or DEFAULT_PATH, "behaviour bank")
        try:
            if str(d["format"]) != FORMAT or int(d["version"]) != VERSION:
                raise KirinError(f"{path or DEFAULT_PATH} is not a version-{VERSION} Kirin behaviour bank.")
            vectors, labels, names = d["vectors"], d["labels"].astype(np.int64), [str(n) for n in d["names"]]
            meta = json.loads(str(d["meta"]))
        except KeyError:
            raise KirinError(f"{path or DEFAULT_PATH} is not a Kirin behaviour bank.") from None
        if vectors.dtype != np.int8 or vectors.ndim != 2 or labels.shape != (len(vectors),) or \
                (len(labels) and (labels.min() < 0 or labels.max() >= len(names))):
            raise KirinError(f"{path or DEFAULT_PATH}: the behaviour bank's arrays do not match.")
        return cls(vectors, labels, names, meta)


def clip_label(entry: dict) -> str:
    """What a dataset clip does, for the bank: its one behaviour, MOVING (gaits only) or MIXED."""
    segs = entry.get("segments") or []
    kinds = {s.get("kind") for s in segs}
    if len(segs) == 1 and kinds == {"behaviour"}:
        return str(segs[0]["name"])
    return MOVING if kinds == {"gait"} else MIXED


def build_bank(entries: list[dict], encoder, most: int = 12000, seed: int = 0,
               progress=None) -> BehaviourBank:
    """A bank from dataset entries' captions: every caption of a one-behaviour clip, and of the others (gaits,
    several segments) a random share up to ``most`` captions in all."""
    from ..data.captions.vocabulary import _BEH
    pairs = [(c, clip_label(e)) for e in entries for c in e.get("captions", [])]
    single = [p for p in pairs if p[1] in _BEH]
    rest = [p for p in pairs if p[1] not in _BEH]
    rng = np.random.default_rng(seed)
    keep = max(most - len(single), 0)
    if len(rest) > keep:
        rest = [rest[i] for i in sorted(rng.choice(len(rest), keep, replace=False))]
    chosen = single + rest
    if not chosen:
        raise KirinError("The behaviour bank needs captioned training clips.")
    names = sorted({lab for _, lab in single}) + [MOVING, MIXED]
    index = {n: i for i, n in enumerate(names)}
    vecs = []
    for i, (cap, _) in enumerate(chosen):
        vecs.append(sentence_vector(encoder, cap))
        if progress is not None and (i + 1) % 500 == 0:
            progress(i + 1, len(chosen))
    v = np.clip(np.round(np.stack(vecs) * 127.0), -127, 127).astype(np.int8)
    return BehaviourBank(v, np.array([index[lab] for _, lab in chosen]), names)


def load_behaviour_bank(path: str | os.PathLike | None = None) -> BehaviourBank | None:
    """The bank at ``path``; with no path the shipped one, or None where none is shipped."""
    if path is None and not DEFAULT_PATH.is_file():
        return None
    return BehaviourBank.load(path)


__all__ = ["DEFAULT_PATH", "K", "MIN_SHARE", "MIN_SIMILARITY", "MIXED", "MOVING", "BehaviourBank", "behaviour_phrase",
           "build_bank", "clip_label", "load_behaviour_bank", "one_animal_word", "sentence_vector"]
