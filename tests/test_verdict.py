"""The rig verdict (kirin_core.rig.verdict): the refusal threshold agrees with the fit's own confidence formula and
warning, a real non-quadruped is refused and a real animal is not, and implausible sizes get one warning sentence."""
from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from kirin_core.rig import verdict
from kirin_core.rig.verdict import REFUSE_CONFIDENCE, size_warning, unusable_reason


def _confidence(residual: float, plausibility: float) -> float:
    """The fit's own formula (kirin_core.rig.fit.fit_confidence), which fit_template calls."""
    from kirin_core.rig.fit import fit_confidence
    return fit_confidence(residual, plausibility)


def _fake(residual, shape_distance, warn=None):
    fit = SimpleNamespace(residual=residual, shape_distance=shape_distance,
                          confidence=_confidence(residual, shape_distance), warnings=[warn] if warn else [],
                          body_length=1.0)
    return SimpleNamespace(fit=fit, warnings=list(fit.warnings), rest_joints=None)


def test_threshold_matches_the_fit():
    import inspect

    from kirin_core.rig import fit
    src = inspect.getsource(fit._fit_result)         # (what fit_template and refit_by_parts both return)
    assert "fit_confidence(residual, plausibility)" in src
    assert "residual > 0.06 or plausibility > MAX_PLAUSIBILITY" in src
    # where the fit starts warning (a residual of 6 % of body length, a shape past MAX_PLAUSIBILITY), confidence
    # crosses the threshold
    assert _confidence(0.0599, 0.0) > REFUSE_CONFIDENCE > _confidence(0.0601, 0.0)
    m = fit.MAX_PLAUSIBILITY
    assert _confidence(0.02, m - 1e-3) > REFUSE_CONFIDENCE > _confidence(0.02, m + 1e-3)
    assert unusable_reason(_fake(0.05, 3.0)) is None
    why = unusable_reason(_fake(0.0601, 3.0))
    assert why is not None and "--force" in why and "confidence 0.33" in why


def test_the_fits_warning_refuses_on_its_own():
    w = "The mesh does not look like a quadruped (its fitted shape is 5.0 units from every known animal); the rig ..."
    rig = _fake(0.02, 5.0, w)
    assert _confidence(0.02, 5.0) > REFUSE_CONFIDENCE               # confidence alone would pass it
    why = unusable_reason(rig, "press Rig Anyway")
    assert why.startswith(f"The fit does not look like a quadruped (confidence {_confidence(0.02, 5.0):.2f}; its "
                          f"fitted shape is 5.0 units")
    assert why.endswith("or press Rig Anyway.") and ". " not in why          # one sentence


@pytest.fixture(scope="module")
def model():
    from kirin_core.body.model import default_model_path, load_default_model
    if not default_model_path().exists():
        pytest.skip("template not built")
    return load_default_model()


def test_real_sphere_is_refused_and_real_wolf_is_not(model):
    import trimesh

    from kirin_core.rig.autorig import rig_mesh
    from kirin_core.rig.mesh_io import check_mesh
    ball = trimesh.creation.icosphere(3)
    rig = rig_mesh(check_mesh(ball.vertices, ball.faces, "ball"), model)
    why = unusable_reason(rig)
    assert why is not None and why.startswith("The fit does not look like a quadruped") and "--force" in why
    v = model.shaped_vertices("wolf")
    wolf = rig_mesh(check_mesh(v, model.faces, "wolf"), model)
    assert unusable_reason(wolf) is None and size_warning(wolf) is None
    # the same wolf in centimetres (×100) and in millimetres-as-metres (÷1000): warned, with the factor back
    length = wolf.fit.body_length
    for k, what, unit in ((100.0, "large", "scaled by 0.01 (centimetres to metres), it is"),
                          (1e-3, "small", "scaled by 1000, it is 1")):
        fit = dataclasses.replace(wolf.fit, joints=wolf.fit.joints * k)
        w = size_warning(dataclasses.replace(wolf, fit=fit))
        assert w is not None and f"implausibly {what}" in w and unit in w, w
        assert unusable_reason(dataclasses.replace(wolf, fit=fit)) is None   # a warning, never a refusal
    # no unit conversion near the fitted size: the factor to the fitted animal's size itself
    fit = dataclasses.replace(wolf.fit, joints=wolf.fit.joints * 3e4)
    w = size_warning(dataclasses.replace(wolf, fit=fit))
    factor = float(w.split("scale it by ")[1].split(" ")[0])
    real = float(np.linalg.norm(wolf.rest_joints[32] - wolf.rest_joints[25]))     # Mouth − Tail1, rig frame
    assert factor == pytest.approx(real / (3e4 * length), rel=1e-2)
    # the scene's unit scale counts: 100 units of 1 cm are a 1 m animal
    fit = dataclasses.replace(wolf.fit, joints=wolf.fit.joints * 100.0)
    assert size_warning(dataclasses.replace(wolf, fit=fit), unit_scale=0.01) is None
    assert verdict.rig_warnings(wolf) == list(wolf.warnings)
