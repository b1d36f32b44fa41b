"""Is a computed rig usable? The one refusal rule that `kirin rig`, batch and the Auto-Rig operator all apply
(DESIGN.md §11, §12 "its refusal rule in one place").

A rig is **unusable** when the fit says the mesh is not a quadruped, or when its confidence is below
:data:`REFUSE_CONFIDENCE`. ``kirin_core.rig.fit.fit_confidence`` is the smaller of a residual term
``1 − (r − 0.02)/0.06`` (``r`` the fit residual as a fraction of body length) and a shape term that falls the same
way with the shape's implausibility (``fit.shape_plausibility``: how far β̂ is from the mean animal and from every
preset); the fit warns "does not look like a quadruped" when ``r > 0.06`` or the implausibility exceeds
``fit.MAX_PLAUSIBILITY``. Both terms cross **1/3** exactly there (1 − 0.04/0.06 = 1/3 at a 6 % residual; the shape
term is built to be 1/3 at ``MAX_PLAUSIBILITY``, measured between the real and leave-one-species-out animals and the
procedural biped, bird and sphere). So the threshold is 1/3: below it the fit is as bad as the fit itself calls
unusable, and the fit's warning refuses on its own too (whatever a later confidence formula says), because the fit
said so. A change of the confidence formula that keeps its meaning keeps the rule (``tests/test_verdict.py`` checks
the crossing points against the fit's own functions).

An unusable rig is never written silently: :func:`unusable_reason` gives the one sentence that says why and what to
try; the caller refuses (``KirinError``) unless the user forces it (``--force``, ``"force": true``, "Rig Anyway").

**Size** is a warning, not a refusal (:func:`size_warning`): a body length under :data:`MIN_BODY_LENGTH_M` or over
:data:`MAX_BODY_LENGTH_M` in metres (scene units × the unit scale) is not an animal's size, but the rig itself is
right at any scale — the fit is scale-invariant, bones, weights and root travel all scale with the mesh — and such
files are usually deliberate or a units mix-up (a dog modelled in centimetres reads 80 m) that the user fixes by
scaling, not by re-modelling. Refusing would block a correct rig; staying silent would hand engines (gravity, physics,
navigation in metres) an 80-metre dog. So the warning says the size and the unit conversion (cm, mm, inch, foot → m,
or ×10…×1000) that brings it near the size of the animal the fit found (the rig frame is in metres of the fitted
template, whose presets have real animals' sizes; the fit's own size is only a guess, so a conversion within a factor
2.5 of it is preferred), else the factor to exactly that size.
"""
from __future__ import annotations

import re

import numpy as np

from ..errors import KirinError

REFUSE_CONFIDENCE = 1.0 / 3.0
MIN_BODY_LENGTH_M = 0.02
MAX_BODY_LENGTH_M = 50.0
NOT_QUADRUPED = "does not look like a quadruped"


def _not_quadruped_warning(rig) -> str | None:
    fit = getattr(rig, "fit", None)
    flag = getattr(fit, "is_quadruped", None)          # (a fit that states it outright wins over its warnings)
    for w in list(getattr(fit, "warnings", []) or []) + list(getattr(rig, "warnings", []) or []):
        if NOT_QUADRUPED in w:
            return w
    if flag is False:
        return f"The mesh {NOT_QUADRUPED}."
    return None


def is_unusable(rig) -> bool:
    return unusable_reason(rig) is not None


def unusable_reason(rig, force_hint: str = "rig it anyway with --force") -> str | None:
    """One sentence saying why ``rig`` should not be used and what to try, or None when it is usable.

    ``force_hint`` is how this entry point forces a rig (the CLI's ``--force``, batch's ``"force": true``, the add-on's
    "Rig Anyway")."""
    fit = rig.fit
    confidence = float(fit.confidence)
    warning = _not_quadruped_warning(rig)
    if warning is not None:
        m = re.search(r"\(([^()]*)\)", warning)
        why = f"; {m.group(1)}" if m else ""
        return (f"The fit does not look like a quadruped (confidence {confidence:.2f}{why}): check the mesh is one "
                f"standing four-legged animal, or {force_hint}.")
    if not np.isfinite(confidence) or confidence < REFUSE_CONFIDENCE:
        return (f"The fit is too unsure to use (confidence {confidence:.2f}, below {REFUSE_CONFIDENCE:.2f}; fit "
                f"residual {100 * float(fit.residual):.1f} % of body length): check the mesh is one four-legged "
                f"animal, or {force_hint}.")
    return None


def body_length_m(rig, unit_scale: float = 1.0) -> float:
    """The rigged animal's body length (jaw tip to tail base) in metres: asset units × ``unit_scale``."""
    return float(rig.fit.body_length) * float(unit_scale)


# Unit mix-ups a file's size usually comes from: factor to metres, what it converts.
_UNITS = ((1e-3, "millimetres to metres"), (1e-2, "centimetres to metres"), (0.0254, "inches to metres"),
          (0.3048, "feet to metres"), (10.0, ""), (100.0, ""), (1000.0, ""))


def size_warning(rig, unit_scale: float = 1.0) -> str | None:
    """A sentence when the animal's size is implausible (see the module docstring), else None.

    It offers the unit conversion that brings the animal nearest to the size of the animal the fit found (within a
    factor 2.5 of it: the fit's own size is only a guess, the overall size trading off against its scale), else the
    factor to exactly that size."""
    length = body_length_m(rig, unit_scale)
    if MIN_BODY_LENGTH_M <= length <= MAX_BODY_LENGTH_M:
        return None
    from ..body.model import body_length
    real = float(body_length(rig.rest_joints))            # the fitted animal in metres (rig frame)
    what = "small" if length < MIN_BODY_LENGTH_M else "large"
    head = f"The animal is implausibly {what} ({_metres(length)} from jaw to tail base)"
    best = min(_UNITS, key=lambda u: abs(np.log(max(length * u[0], 1e-30) / real)))
    scaled = length * best[0]
    if abs(np.log(scaled / real)) <= np.log(2.5) and MIN_BODY_LENGTH_M <= scaled <= MAX_BODY_LENGTH_M:
        how = f"scaled by {best[0]:g}" + (f" ({best[1]})" if best[1] else "")
        return f"{head}: check the file's units — {how}, it is {_metres(scaled)}, a real animal's size."
    return (f"{head}: check the file's units, or scale it by {real / max(length, 1e-30):.3g} to a real animal's size "
            f"({_metres(real)}).")


def rig_warnings(rig, unit_scale: float = 1.0) -> list[str]:
    """The rig's own warnings plus the size warning (each a sentence)."""
    out = list(rig.warnings)
    w = size_warning(rig, unit_scale)
    if w:
        out.append(w)
    return out


def _metres(x: float) -> str:
    if x >= 1.0:
        return f"{x:.3g} m"
    if x >= 0.01:
        return f"{100 * x:.3g} cm"
    return f"{1000 * x:.3g} mm"


class RigRefused(KirinError):
    """A rig was computed but is unusable (:func:`unusable_reason`); nothing was written or changed."""
