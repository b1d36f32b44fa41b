"""Leave-one-species-out templates: the template built from every shared species but the one under test, cached
in memory for the run and optionally on disk under ``.cache/rig_suite`` (never committed)."""
from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from ...body.model import BodyModel, load_body_model


_TEMPLATES: dict[tuple[str, ...], BodyModel] = {}


def _template_key(species: tuple[str, ...]) -> str:
    """Disk-cache key: the species set plus a digest of the builder's code and the shared data it reads."""
    from ...data import quaternius, template
    h = hashlib.sha1()
    for mod in (template, quaternius):
        h.update(Path(mod.__file__).read_bytes())
    for sp in species:
        p = quaternius.data_dir() / quaternius.FILES[sp]
        h.update(f"{sp}:{p.stat().st_size if p.exists() else 0}".encode())
    return f"{'-'.join(species)}_{h.hexdigest()[:12]}"


def template_without(left_out: tuple[str, ...] | str, cache_dir: str | os.PathLike | None = None) -> BodyModel:
    """The template built from every shared species but ``left_out`` (:func:`kirin_core.data.template.build`),
    cached in memory for the process and, with ``cache_dir``, as ``.npz`` there. Always read back through the
    body-model file format (float32 arrays, as the shipped template is), so cached and fresh builds rig alike."""
    from ...data import quaternius
    from ...data.template import build
    out = (left_out,) if isinstance(left_out, str) else tuple(left_out)
    keep = tuple(s for s in quaternius.SPECIES if s not in out)
    if keep in _TEMPLATES:
        return _TEMPLATES[keep]
    path = Path(cache_dir) / f"template_{_template_key(keep)}.npz" if cache_dir else None
    if path is not None and path.exists():
        model = load_body_model(path)
    else:
        model, _ = build(log=lambda m: None, species=keep)
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            model.save(path, overwrite=True)
            model = load_body_model(path)
        else:
            with tempfile.TemporaryDirectory() as tmp:
                p = model.save(Path(tmp) / "template.npz")
                model = load_body_model(p)
    _TEMPLATES[keep] = model
    return model


loo_template = template_without


def default_cache_dir() -> Path:
    return Path(__file__).resolve().parents[3] / ".cache" / "rig_suite"
