"""A prompt's behaviour read by its nearest training captions (kirin_core.diffusion.prompt_behaviour): the shipped
bank with the shipped text encoder, a bank built here from captions, and bad bank files."""
from __future__ import annotations

import numpy as np
import pytest

from kirin_core.diffusion.conditions import OnnxTextEncoder
from kirin_core.diffusion.prompt_behaviour import (DEFAULT_PATH, MIXED, MOVING, BehaviourBank, build_bank,
                                                   clip_label, load_behaviour_bank, one_animal_word)
from kirin_core.errors import KirinError


@pytest.fixture(scope="module")
def encoder():
    return OnnxTextEncoder()


def test_animal_words_are_made_one():
    assert one_animal_word("The grey wolf and two horses meet a kitty") == "The animal and two animal meet a animal"
    assert one_animal_word("a mountain lion stalks") == "a animal stalks"


def test_the_species_a_prompt_names_and_its_back():
    from kirin_core.data.synth.individual import back_kind
    from kirin_core.diffusion.prompt_animals import prompt_species
    got = {t: prompt_species(t) for t in ("a mountain lion prowls", "The kitty sits", "horses gallop", "foxes run",
                                          "a robot walks", "")}
    assert got == {"a mountain lion prowls": "cougar", "The kitty sits": "cat", "horses gallop": "horse",
                   "foxes run": "fox", "a robot walks": "", "": ""}
    assert [back_kind(prompt_species(t)) for t in ("a wolf trots", "a zebra trots", "it trots")] == \
        ["flexible", "stiff", ""]


def test_clip_labels():
    assert clip_label({"segments": [{"kind": "behaviour", "name": "rear_up"}]}) == "rear_up"
    assert clip_label({"segments": [{"kind": "gait", "name": "trot"}, {"kind": "gait", "name": "walk"}]}) == MOVING
    assert clip_label({"segments": [{"kind": "gait", "name": "trot"}, {"kind": "behaviour", "name": "sit"}]}) == MIXED


def test_a_bank_built_from_captions_reads_a_new_wording(encoder, tmp_path):
    entries = [{"segments": [{"kind": "behaviour", "name": "rear_up"}],
                "captions": ["The horse rears up.", "A dog stands up on its hind legs.", "The goat rears."]},
               {"segments": [{"kind": "behaviour", "name": "sit"}],
                "captions": ["The dog sits down.", "A cat sits on its haunches.", "The wolf settles into a sit."]},
               {"segments": [{"kind": "gait", "name": "trot"}],
                "captions": ["A dog trots forward.", "The horse jogs along.", "The cat trots steadily."]}]
    bank = build_bank(entries, encoder)
    assert sorted(bank.names) == sorted(["rear_up", "sit", MOVING, MIXED]) and bank.vectors.dtype == np.int8
    path = bank.save(tmp_path / "bank.npz")
    again = BehaviourBank.load(path)
    assert np.array_equal(again.vectors, bank.vectors) and again.names == bank.names
    label, share, near = again.read(_vector(encoder, "the bear rises onto its back legs"))
    assert label == "rear_up" and near > 0.5


def _vector(encoder, text):
    from kirin_core.diffusion.prompt_behaviour import sentence_vector
    return sentence_vector(encoder, text)


@pytest.mark.skipif(not DEFAULT_PATH.is_file(), reason="no shipped behaviour bank")
def test_the_shipped_bank_expands_behaviours_and_leaves_gaits(encoder):
    bank = load_behaviour_bank()
    out = bank.expand("the goat rises up on its hind legs", encoder, "goat")
    assert out == "the goat rises up on its hind legs. The goat rears up."
    assert bank.expand("A cat sits on its haunches.", encoder, "cat").endswith("The cat sits down.")
    for prompt in ("A dog trots forward.", "a horse gallops across the field", "a dog walks, then sits down"):
        assert bank.expand(prompt, encoder, "dog") == prompt
    assert bank.expand("", encoder) == ""


def test_bad_bank_files_are_refused(tmp_path):
    p = tmp_path / "bad.npz"
    np.savez(p, vectors=np.zeros((2, 4), np.float32))
    with pytest.raises(KirinError, match="behaviour bank"):
        BehaviourBank.load(p)
    q = tmp_path / "broken.npz"
    q.write_bytes(b"not a zip")
    with pytest.raises(KirinError):
        BehaviourBank.load(q)


@pytest.mark.skipif(not DEFAULT_PATH.is_file(), reason="no shipped behaviour bank")
def test_a_prompt_with_no_room_for_the_added_words_is_read_as_asked():
    from kirin_core.diffusion.generate import Generator
    gen = Generator()
    said = []
    long = ("the goat slowly rises up high onto its two hind legs, front legs lifted off the ground and tucked, then "
            "it comes down")                                          # 27 tokens: over 32 with the added words
    n = len(gen.text_enc.encode_with_truncation([long])[0][0])
    assert n <= 32 and gen.behaviour_bank.expand(long, gen.text_enc, "goat") != long
    cond = gen.conditions(long, None, say=said.append)
    assert not said and cond.z_text.shape[-2] == n                 # as asked, nothing said about its length
    short = gen.conditions("the goat rises up on its hind legs", None, say=said.append)
    assert short.z_text.shape[-2] > len(gen.text_enc.encode_with_truncation(
        ["the goat rises up on its hind legs"])[0][0])
    from kirin_core.errors import Note
    assert len(said) == 1 and isinstance(said[0], Note) and "'The goat rears up.'" in said[0]   # told, not warned
    gen.conditions("A dog trots forward.", None, say=said.append)
    assert len(said) == 1                                                  # a gait: read as written, nothing said
