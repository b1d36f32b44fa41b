"""Phrase builders: one segment's measured facts into (3rd person, gerund) phrases drawn from the vocabulary with a
seeded generator — turns, paths, speed and manner words, the animal subject, and the sequence joins ("then", "before",
"followed by"). The six caption styles (:mod:`.styles`) assemble these."""
from __future__ import annotations

import re
from dataclasses import dataclass, replace

import numpy as np

from .measuring import _turn_band, speed_band
from .vocabulary import (_AFTER_GAIT, _AFTER_SIT, _BACK_WORDS, _BEH, _BEH_DETAIL, _BEH_WORDS, _BREAK_INTO, _CHANGE,
                         _FOOT, _FORWARD, _FORWARD_PARTICLE, _GAIT, _GAIT_DETAIL, _GAIT_RANK, _GAIT_WORDS, _GALLOPS,
                         _GENERIC, _GROUPS, _MANNER_BACK, _MANNER_BEH, _MANNER_GAIT, _MANNER_PLAYFUL, _RUNUP,
                         _RUNUP_JUMPS, _SET_OFF, _SPEED, _TURNS, _TURNS_ADV, _TURNS_NODIR, ANIMAL_WORDS, NODIR_P,
                         SPECIES_P, _dirs, _Entry, _ing)

EVERYDAY_P = 0.7             # an everyday verb instead of the gait's own in styles 0–3
MANNER_P = 0.2               # a manner word ("calmly", "playfully") in the richest rendering
RUNUP_P = 0.3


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
