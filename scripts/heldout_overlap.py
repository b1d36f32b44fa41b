"""How much of a held-out prompt set our training captions already say (`python scripts/heldout_overlap.py
--dataset .cache/ds_gait [--set data/eval/heldout_prompts.jsonl] [--near 0.95]`).

A held-out prompt measures words never trained on only if no training caption says it. Per prompt: whether it is,
animal words, articles ("a", "an", "the"), "it", "its", "is" and punctuation aside, word for word one of the
dataset's training captions, and the cosine similarity of its nearest caption in the behaviour bank's space
(:func:`kirin_core.diffusion.prompt_behaviour.sentence_vector`: the shipped text encoder's mean token feature, animal
words made one); the bank holds every
one-behaviour caption and a share of the rest, so "near" is a lower bound for the others. Prints the counts per kind
and every prompt that is said word for word or is at least ``--near`` similar."""
from __future__ import annotations

import argparse
import re
import sys
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from kirin_core.data.dataset import read_index  # noqa: E402
from kirin_core.diffusion.prompt_behaviour import load_behaviour_bank, one_animal_word, sentence_vector  # noqa: E402
from kirin_core.eval.heldout import load_set  # noqa: E402

_ARTICLES = re.compile(r"\b(a|an|the|its|it|is)\b")


def plain(text: str) -> str:
    """A caption or prompt reduced to its words: animal words made one; articles, "it", "its", "is" and punctuation
    dropped (so "The cat stays put." and "a kitty stays put" are one wording)."""
    words = re.sub(r"[^a-z ]+", " ", one_animal_word(text).lower())
    return " ".join(_ARTICLES.sub(" ", words).split())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", required=True)
    ap.add_argument("--set", default=None, help="prompt set .jsonl (default: the held-out set)")
    ap.add_argument("--near", type=float, default=0.95)
    a = ap.parse_args()
    from kirin_core.diffusion.conditions import OnnxTextEncoder
    items = load_set(a.set)
    captions = {plain(c) for e in read_index(a.dataset) if e.get("split") == "train" for c in e.get("captions", [])}
    bank = load_behaviour_bank()
    unit = bank.vectors.astype(np.float32) / 127.0
    enc = OnnxTextEncoder()
    said, near = Counter(), Counter()
    for it in items:
        exact = plain(it["prompt"]) in captions
        sim = float((unit @ sentence_vector(enc, it["prompt"]).astype(np.float32)).max())
        said[it["kind"]] += exact
        near[it["kind"]] += sim >= a.near
        if exact or sim >= a.near:
            print(f"{it['id']:5s} {'word for word' if exact else '':13s} nearest {sim:.3f}  {it['prompt']}")
    print(f"\n{len(items)} prompts: {sum(said.values())} said word for word by a training caption, "
          f"{sum(near.values())} with a bank caption at cosine >= {a.near}")
    for k in dict.fromkeys(it["kind"] for it in items):
        print(f"  {k:9s} word for word {said[k]:3d}   near {near[k]:3d}")


if __name__ == "__main__":
    main()
