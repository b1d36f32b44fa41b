"""The plainest caption of a clip (:func:`plain_caption`), as a new user types it, from the dataset index's segments
alone — kept apart from the six drawn styles because it draws nothing and needs no motion."""
from __future__ import annotations

from .vocabulary import _BEH, _GAIT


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
