"""The caption grammar's vocabulary: many everyday words per gait and behaviour, measured speed and turn words, turns
read back by caption_turns (head movements and behaviours never), mirrored captions, short enough for the encoder."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from kirin_core.body.model import load_default_model
from kirin_core.data import captions as C
from kirin_core.data.captions import caption_turns, make_captions, measure, turns_agree
from kirin_core.data.captions import turn_reading, vocabulary as V
from kirin_core.data.synth import Segment, sample_program, synthesize
from kirin_core.motion.mirror import mirror, mirror_caption

NEW_BEHAVIOURS = ("stalk", "pounce", "buck", "paw_ground", "roll_over", "lie_side", "tail_raise", "tail_tuck")
KEPT_BEHAVIOURS = ("stretch", "scratch", "play_bow", "shake", "sniff", "graze", "look_around")
SUBJECTS = sorted({w for ws in C.ANIMAL_WORDS.values() for w in ws} | set(C.ANIMAL_WORDS) | {g for g, _ in V._GENERIC},
                  key=len, reverse=True)
FIRST_VERB = re.compile(r"^The (?:%s) (?:first )?(\w+)" % "|".join(map(re.escape, SUBJECTS)))
_MODEL = load_default_model()
_CACHE: dict = {}


def _clip(cat: str, prog: list[Segment], seed: int = 0):
    key = (cat, repr(prog), seed)
    if key not in _CACHE:
        _CACHE[key] = synthesize(prog, _MODEL.rest_joints(_MODEL.preset(cat)), category=cat, seed=seed)
    return _CACHE[key]


def _captions(cat: str, prog: list[Segment], n: int, seed: int = 0) -> list[list[str]]:
    res = _clip(cat, prog, seed)
    return [make_captions(res.clip, res.segments, np.random.default_rng(k), species=cat) for k in range(n)]


@pytest.mark.parametrize("cat, prog, at_least", [
    ("dog", [Segment("walk", 3.0, speed=0.0)], 12),                     # 15 measured (HEAD: 1, "walks")
    ("dog", [Segment("trot", 3.0)], 6),                                 # 8 (HEAD: 2, trots/jogs)
    ("horse", [Segment("transverse_gallop", 3.0, speed=1.0)], 11),      # 14 (HEAD: 2, gallops/runs)
    ("goat", [Segment("walk", 2.5, backward=True, speed=0.2)], 8),      # 11 (HEAD: 1, "backs")
    ("dog", [Segment("sit", 2.0)], 6),                                  # 8 (HEAD: 1)
    ("dog", [Segment("lie_down", 2.0)], 9),                             # 12 (HEAD: 1)
])
def test_many_first_verbs_per_gait_and_behaviour(cat, prog, at_least):
    """Over 200 seeds the speed/sequence caption ("The dog <verb> …") opens with many different verbs."""
    verbs = {FIRST_VERB.match(cs[3]).group(1) for cs in _captions(cat, prog, 200)}
    assert len(verbs) >= at_least, sorted(verbs)


@pytest.mark.parametrize("cat, prog, words, at_least", [
    ("horse", [Segment("transverse_gallop", 3.0, speed=1.0)],
     ("runs", "races", "sprints", "dashes", "bolts", "tears along", "charges", "flies along"), 7),
    ("dog", [Segment("walk", 3.0, speed=0.0)],
     ("strolls", "ambles", "saunters", "plods", "dawdles", "meanders", "moseys"), 6),
    ("dog", [Segment("lie_down", 2.0)],
     ("lies down", "settles down", "sinks down", "flops down", "beds down", "curls up", "stretches out",
      "lies on its belly", "settles down onto its belly"), 8),
    ("dog", [Segment("sit", 2.0)], ("sits", "sits back on its haunches", "sets its rump down", "parks itself"), 4),
    ("goat", [Segment("walk", 2.5, backward=True, speed=0.2)],
     ("backs up", "reverses", "steps backwards", "retreats", "edges back"), 5),
])
def test_everyday_phrases_are_said(cat, prog, words, at_least):
    text = " ".join(c for cs in _captions(cat, prog, 200) for c in cs[:4])
    said = [w for w in words if w in text]
    assert len(said) >= at_least, said


def test_speed_words_follow_the_measured_speed():
    """A slow walk never gets a fast word and a fast gallop never a slow one; a gallop may be "flat out"."""
    fast = re.compile(r"\b(bolts|races|sprints|dashes|quickly|briskly|fast|full speed|flat out|full tilt|hurries)\b")
    slow = re.compile(r"\b(strolls|ambles|saunters|plods|dawdles|moseys|slowly|leisurely|unhurriedly|lazily|calmly)\b")
    walk, gallop = [Segment("walk", 3.0, speed=0.0)], [Segment("transverse_gallop", 3.0, speed=1.0)]
    res_w, res_g = _clip("dog", walk), _clip("horse", gallop)
    assert C.speed_band(measure(res_w.clip, res_w.segments)[0]["speed"]) == 0
    assert C.speed_band(measure(res_g.clip, res_g.segments)[0]["speed"]) == 2
    walks = [c for cs in _captions("dog", walk, 150) for c in cs]
    gallops = [c for cs in _captions("horse", gallop, 150) for c in cs]
    assert not [c for c in walks if fast.search(c)]
    assert not [c for c in gallops if slow.search(c)]
    assert any("flat out" in c or "full tilt" in c or "full speed" in c for c in gallops)


@pytest.mark.parametrize("name", NEW_BEHAVIOURS + KEPT_BEHAVIOURS)
def test_every_behaviour_has_entries_and_varied_captions(name):
    assert len(V._BEH[name]) == 3 and all(isinstance(x, str) and x for x in V._BEH[name])
    cat = {"buck": "horse", "paw_ground": "horse", "graze": "cow"}.get(name, "dog")
    caps = _captions(cat, [Segment(name, 2.6)], 60)
    assert {cs[0] for cs in caps} and len({cs[0] for cs in caps}) >= 15
    assert all(len(cs) == 6 and all("{" not in c for c in cs) for cs in caps)
    assert not [c for cs in caps for c in cs if caption_turns(c)]          # no behaviour reads as a turn


def test_behaviour_and_head_phrases_use_no_turning_word():
    """Every behaviour phrase (everyday, detail, after-context) is free of turning words, so caption_turns never
    reads a look, a scratch or a roll as a turn; "turns its head" is the one head phrase with "turn" and is not read."""
    phrases = [e[0] for t in V._BEH_WORDS.values() for e in t] + [b[k] for b in V._BEH.values() for k in range(3)]
    phrases += [d for t in V._BEH_DETAIL.values() for d in t]
    phrases += [p for t in (*V._AFTER_GAIT.values(), *V._AFTER_SIT.values()) for p in t]
    for p in phrases:
        for side in ("left", "right"):
            p2 = p.replace("{side}", side).replace("{foot}", "paw")
            assert not caption_turns(f"The dog {p2} and then left."), p2
            assert not caption_turns(f"The dog is {V._ing(p2)}, then looking right."), p2
    assert caption_turns("The dog turns its head to the left, then looks right.") == set()


@pytest.mark.parametrize("text, want", [
    ("A dog hangs a left.", {"left"}), ("The horse makes a sharp right turn.", {"right"}),
    ("The cat circles anticlockwise.", {"left"}), ("It circles counter-clockwise.", {"left"}),
    ("The pup veers leftward.", {"left"}), ("The cow doubles back to the right.", {"right"}),
    ("A fox wheels around to the left.", {"left"}), ("The bear cuts right.", {"right"}),
    ("The bear walks on the left side of the road.", set()), ("The wolf turns around and looks to its left.", set()),
    ("The deer makes a U-turn to the left.", {"left"}),
    ("Moves along a left U-turn and a right curve.", {"left", "right"}),
    ("The goat arches its back, then looks left.", set()), ("A dog trots in a gentle curve to the right.", {"right"}),
    ("A dog hooks back to the left.", {"left"}), ("The horse banks right.", {"right"}),
    ("The dog swings its tail from side to side.", set()),
])
def test_caption_turns_reads_the_new_turn_phrases(text, want):
    assert caption_turns(text) == want


@pytest.mark.parametrize("turn", [40.0, 100.0, 170.0, 360.0, -40.0, -100.0, -170.0, -360.0])
def test_turn_captions_read_back_and_mirror(turn):
    """Turns of every size are said with many turning words, read back as their measured side by caption_turns, and
    read as the other side once the clip is mirrored."""
    prog = [Segment("trot", 4.5 if abs(turn) > 200 else 3.5, turn=turn)]
    res = _clip("dog", prog)
    meas = measure(res.clip, res.segments)
    side = "left" if meas[0]["turn"] > 0 else "right"
    other = {"left": "right", "right": "left"}[side]
    caps = _captions("dog", prog, 40)
    verbs = set()
    for cs in caps:
        assert turns_agree(cs, meas)
        said = set().union(*(caption_turns(c) for c in cs))
        assert said == {side}, cs
        mc = mirror(res.clip.copy(captions=cs))
        assert set().union(*(caption_turns(c) for c in mc.captions)) == {other}
        assert turns_agree(mc.captions, measure(mc, res.segments))
        for c in cs:
            verbs.update(m.group(0).split()[0].lower() for m in turn_reading._TURN_RE.finditer(c))
    assert len(verbs) >= 6, sorted(verbs)


def test_turn_words_follow_the_measured_angle():
    big = [c for cs in _captions("dog", [Segment("trot", 3.5, turn=170.0)], 60) for c in cs]
    small = [c for cs in _captions("dog", [Segment("trot", 3.0, turn=40.0)], 60) for c in cs]
    around = re.compile(r"U-turn|turns around|doubles back|turns back|hairpin")
    assert sum(bool(around.search(c)) for c in big) >= 20
    assert not [c for c in small if around.search(c) or "circle" in c]


@pytest.mark.parametrize("text, want", [
    ("hangs a left", "hangs a right"), ("veers leftward", "veers rightward"),
    ("circles anticlockwise", "circles clockwise"), ("makes a sharp right turn", "makes a sharp left turn"),
    ("paws the ground with its left front leg", "paws the ground with its right front leg"),
    ("lies on its right side", "lies on its left side"),
    ("looks over its left shoulder", "looks over its right shoulder"),
    ("curves toward the left", "curves toward the right"),
    ("a left U-turn and a right curve", "a right U-turn and a left curve"),
])
def test_mirror_swaps_the_new_phrases(text, want):
    assert mirror_caption(text) == want
    assert mirror_caption(want).replace("counterclockwise", "anticlockwise") == text


def test_side_facts_are_said_and_mirror_with_the_clip():
    """The measured side of a scratch / pawing / lying on the side is said ("with its left hind leg") sometimes."""
    for cat, name in (("dog", "scratch"), ("horse", "paw_ground"), ("dog", "lie_side")):
        res = _clip(cat, [Segment(name, 2.6)])
        side = res.segments[0]["facts"]["side"]
        caps = [c for cs in _captions(cat, [Segment(name, 2.6)], 60) for c in cs]
        other = {"left": "right", "right": "left"}[side]
        assert any(side in c for c in caps) and not any(re.search(rf"\b{other}\b", c) for c in caps)


def test_animal_words_are_singular_and_varied():
    subject = re.compile(r"^The (%s) " % "|".join(map(re.escape, SUBJECTS)))
    caps = _captions("dog", [Segment("trot", 3.0)], 300)
    words = [subject.match(cs[3]).group(1) for cs in caps]
    assert len(set(words)) >= 6 and "animal" in words
    assert 0.3 < words.count("dog") / len(words) < 0.65
    plural = re.compile(r"\b(dogs|pups|puppies|hounds|animals|creatures)\b", re.IGNORECASE)
    assert not [c for cs in caps for c in cs if plural.search(c)]
    cow = {subject.match(cs[3]).group(1) for cs in _captions("cow", [Segment("walk", 2.0)], 200)}
    assert len(cow & set(C.ANIMAL_WORDS["cow"])) >= 3
    elephant = [c for cs in _captions("elephant", [Segment("walk", 2.0)], 40) for c in cs]
    assert any(c.startswith("An elephant") for c in elephant)
    assert not [c for c in elephant if re.search(r"\ba elephant\b|\ban (dog|cow|horse)\b", c, re.IGNORECASE)]


def test_sentence_shapes_and_sequences():
    caps = _captions("dog", [Segment("walk", 2.0), Segment("sit", 1.5), Segment("trot", 2.0)], 200)
    short = [cs[0] for cs in caps]
    assert any(re.match(r"^(Dog|Pup|Puppy|Hound) \w+ing\b", c) for c in short)            # "Dog trotting along."
    assert any(re.match(r"^An? [\w -]+, \w+ing\b", c) for c in short)                    # "A horse, galloping"
    text = " ".join(c for cs in caps for c in cs[:4])
    for seq in (", then ", " before ", ", after that ", ", and then ", ", followed by ", ", and finally "):
        assert seq in text, seq
    assert any(cs[1].startswith(("This is", "Here ", "We see", "The clip shows")) for cs in caps)


def test_gerunds_are_spelt_right():
    for third, ger in (("trots along", "trotting along"), ("lies down", "lying down"), ("races", "racing"),
                       ("hurries along", "hurrying along"), ("dashes", "dashing"), ("moseys along", "moseying along"),
                       ("squats down", "squatting down"), ("gallops", "galloping"),
                       ("has a scratch", "having a scratch"),
                       ("sits and scratches", "sitting and scratching"), ("sniffs the air and the ground",
                                                                             "sniffing the air and the ground"),
                       ("pivots", "pivoting"), ("paws the ground", "pawing the ground"), ("edges back", "edging back")):
        assert V._ing(third) == ger


def test_captions_fit_the_text_encoder_and_stay_clean():
    """Over random programs of several animals every caption of up to three segments has an estimate within
    MAX_TOKENS (longer programs: most), the real tokenizer (when installed) puts ≥ 99 % within the encoder's 32
    tokens, and no caption has a left-over placeholder, doubled space or the probe's untaught "takes"."""
    rng = np.random.default_rng(7)
    caps, short = [], []
    for cat in ("dog", "horse", "cat", "cow", "goat", "rabbit"):
        rest = _MODEL.rest_joints(_MODEL.preset(cat))
        for i in range(25):
            res = synthesize(sample_program(rng, cat), rest, category=cat, seed=i)
            cs = make_captions(res.clip, res.segments, np.random.default_rng(i), species=cat)
            caps += cs
            short += cs if len(res.segments) <= 3 else []
    assert len(short) > 300
    over = [c for c in short if C.approx_tokens(c) > C.MAX_TOKENS]
    assert not over, over[:3]
    assert np.mean([C.approx_tokens(c) > C.MAX_TOKENS for c in caps]) < 0.06
    bad = re.compile(r"[{}]|\s{2}|\s[,.;:]|,,|\btakes\b|\bbears? (left|right)")
    assert not [c for c in caps if bad.search(c)]
    assert all(c[0].isupper() for c in caps)
    tokenizers = pytest.importorskip("tokenizers")
    path = Path(__file__).resolve().parents[1] / "models" / "text_tokenizer.json"
    if not path.is_file():
        pytest.skip("no text tokenizer in models/")
    tok = tokenizers.Tokenizer.from_file(str(path))
    tok.no_padding()
    tok.no_truncation()
    n = np.array([len(tok.encode(c).ids) for c in caps])
    assert np.mean(n > 32) <= 0.01 and n.max() <= 38, (np.mean(n > 32), n.max())


def test_captions_are_deterministic():
    res = _clip("dog", [Segment("trot", 2.0, turn=60), Segment("lie_down", 2.0)])
    a = make_captions(res.clip, res.segments, np.random.default_rng(3), species="dog")
    b = make_captions(res.clip, res.segments, np.random.default_rng(3), species="dog")
    c = make_captions(res.clip, res.segments, np.random.default_rng(4), species="dog")
    assert a == b and a != c
