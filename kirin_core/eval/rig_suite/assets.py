"""The suite's case type (:class:`Case`: a mesh to rig, its landmarks and what it should give) and the loaded
species every generator starts from (``_asset``: the Quaternius mesh, artist joints and skin on our 35 joints,
cached for the run), with the deterministic per-case seed."""
from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from ...body.model import body_length
from ...body.skeleton import JOINT_INDEX as JI


@dataclass
class Case:
    """One mesh to rig, with what it should give."""

    species: str                       # the animal under test (the shape's name for a non-quadruped)
    perturbation: str                  # the group in the report (a key of CASES)
    name: str                          # unique, e.g. "horse/antlers"
    vertices: np.ndarray               # (V, 3)
    faces: np.ndarray                  # (F, 3)
    landmarks: np.ndarray | None       # (35, 3) artist joints in the case's frame; None for a non-quadruped
    body_length: float = float("nan")  # the artist rig's rest body length in the case's units
    source: np.ndarray | None = None   # (V,) the asset vertex each vertex comes from (−1: added geometry)
    expect: str = "rig"                # "rig", "refuse", or "refuse_or_largest"
    other_landmarks: np.ndarray | None = None   # the second animal of a two-mesh case
    note: str = ""


@dataclass
class _Asset:
    """A loaded species with what the generators share."""

    species: str
    vertices: np.ndarray
    faces: np.ndarray
    joints: np.ndarray
    weights35: np.ndarray              # (V, 35) artist skin on our joints
    body_length: float
    asset: object

    def dominant(self, names: tuple[str, ...]) -> np.ndarray:
        """Indices of the vertices whose dominant artist joint is one of ``names``."""
        dom = np.argmax(self.weights35, axis=1)
        return np.flatnonzero(np.isin(dom, [JI[n] for n in names]))


_ASSETS: dict[str, _Asset] = {}


def _asset(species: str) -> _Asset:
    from ...data import quaternius
    if species not in _ASSETS:
        a = quaternius.load_asset(species)
        _ASSETS[species] = _Asset(a.species, a.vertices, np.asarray(a.faces, np.int64), a.joints, a.joint_weights(),
                                  float(body_length(a.joints)), a)
    return _ASSETS[species]


def _seed(*parts) -> int:
    return int.from_bytes(hashlib.sha1("/".join(map(str, parts)).encode()).digest()[:4], "little")


def _case(a: _Asset, perturbation: str, v, f, src, note: str = "", **kw) -> Case:
    kw.setdefault("landmarks", a.joints.copy())
    kw.setdefault("body_length", a.body_length)
    return Case(a.species, perturbation, f"{a.species}/{perturbation}", np.asarray(v), np.asarray(f), source=src,
                note=note, **kw)
