"""Sampled Quaternius sources retargeted onto Kirin's skeleton as MotionClips: on the asset's own rest joints or
the species preset's template (:func:`retarget`, :func:`clip_from_source`), :func:`quaternius_clips`, and
:func:`dataset_clips`, the clip source ``kirin data build --source quaternius`` calls."""
from __future__ import annotations

import os
from typing import Iterator, Iterable

import numpy as np

from ...body.skeleton import JOINT_INDEX, NUM_JOINTS
from ...errors import KirinError
from ...motion.clip import MotionClip
from ...motion.retarget import retarget_global_motion
from ..quaternius import FILES, SPECIES
from .asset_source import FEET, SourceMotion, _AssetSource
from .clip_captions import captions_for

SKELETONS = ("asset", "template")
LICENCE = "CC0-1.0 (Quaternius Ultimate Animated Animal Pack)"
# The category word used in the dataset (the paper's 23 categories where one fits).
CATEGORY = {"alpaca": "alpaca", "cow": "cow", "deer": "deer", "horse": "horse", "husky": "dog", "shiba_inu": "dog",
            "wolf": "wolf"}


# ---- retargeting ---------------------------------------------------------------------------------------------
def _template_joints(species: str):
    from ...body.model import load_default_model
    model = load_default_model()
    beta = model.preset(species)
    return model.rest_joints(beta), beta


LEG_CHAINS = tuple(f"{s}{b}" for s in "LR" for b in ("Leg1", "Leg2", "Leg3", "LegBack1", "LegBack2", "LegBack3"))


def retarget(src: SourceMotion, rest_joints: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                                 float]:
    """Local rotations (T, 35, 3, 3), root translation (T, 3), rest joints and scale of a source on a skeleton
    (None: the asset's own rest joints). The root path is the source's relative to its rest root, times the scale;
    on another skeleton the clip is shifted vertically so its lowest paw, measured from that paw's rest height,
    reaches as low as the source's (scaled)."""
    theirs = np.arange(NUM_JOINTS)
    local, _, rest, s = retarget_global_motion(src.rotations, src.positions, src.rest_rotations, src.rest_positions,
                                               theirs, rest_joints, where=f"the {src.species} {src.clip} clip",
                                               track_positions=LEG_CHAINS if rest_joints is None else ())
    root_t = s * (src.positions[:, 0] - src.rest_positions[0])
    if rest_joints is not None:
        from ...body.kinematics import forward_kinematics
        _, pos = forward_kinematics(local, rest, root_t)
        feet = [JOINT_INDEX[f] for f in FEET]
        # each paw joint as far below (or above) its own rest height as the source's lowest paw is below its
        # own: the template's paw joints stand above the sole, so matching absolute heights sank every paw by
        # that height (the Quaternius clips on the template were 4-10 % of a body length under the floor)
        dz = (s * (src.positions[:, feet, 2] - src.rest_positions[feet, 2]).min()
              - (pos[:, feet, 2] - rest[feet, 2]).min())
        root_t = root_t + np.array([0.0, 0.0, dz])
    return local, root_t, rest, s


def clip_from_source(src: SourceMotion, skeleton: str = "asset") -> MotionClip:
    """The MotionClip of a sampled source on the asset's own skeleton or the species preset's template skeleton."""
    if skeleton not in SKELETONS:
        raise KirinError(f"Unknown skeleton {skeleton!r}; use 'asset' or 'template'.")
    beta = None
    rest = None
    if skeleton == "template":
        rest, beta = _template_joints(src.species)
    local, root_t, rest, _ = retarget(src, rest)
    return MotionClip.from_matrices(
        src.fps, local, root_t, rest, beta=beta, captions=captions_for(src.species, src.clip),
        category=CATEGORY[src.species], source=f"quaternius:{FILES[src.species]}#{src.clip}", licence=LICENCE,
        name=clip_id(src.species, src.clip, skeleton))


def clip_id(species: str, clip: str, skeleton: str = "asset") -> str:
    return f"quaternius_{species}_{clip.lower()}" + ("" if skeleton == "asset" else f"_{skeleton}")


def clip_names(species: str, folder: str | os.PathLike | None = None) -> list[str]:
    """The animation names of one species' GLB, in file order."""
    return _AssetSource(species, folder).clip_names


def quaternius_clips(species: str | list[str] | tuple[str, ...] | None = None, skeleton: str = "asset",
                     clips: list[str] | tuple[str, ...] | None = None, folder: str | os.PathLike | None = None,
                     cycles: int | None = None) -> Iterator[MotionClip]:
    """Yield every Quaternius clip (or those named) of the given species (default all seven) as 20 fps MotionClips
    with six captions each. ``skeleton``: ``"asset"`` (the asset's own rest joints) or ``"template"`` (the shipped
    template under the species preset, β stored in the clip). This is the entry the dataset builder calls."""
    if skeleton not in SKELETONS:
        raise KirinError(f"Unknown skeleton {skeleton!r}; use 'asset' or 'template'.")
    names = SPECIES if species is None else ([species] if isinstance(species, str) else list(species))
    for sp in names:
        src_asset = _AssetSource(sp, folder)
        for name in src_asset.clip_names:
            if clips is not None and name not in clips:
                continue
            yield clip_from_source(src_asset.sample(name, cycles=cycles), skeleton)


def dataset_clips(seed: int = 0) -> Iterable[tuple[MotionClip, dict]]:
    """The dataset builder's ``quaternius`` source (:data:`kirin_core.data.dataset.SOURCES`): every clip of the seven
    species on the template skeleton of its species preset (the shapes the synthesised clips use), each with its
    index entry's extra fields (the species' behaviours are in the captions; there are no synthesiser segments).
    The clips are fixed, so ``seed`` changes nothing."""
    del seed
    for clip in quaternius_clips(skeleton="template"):
        yield clip, {"quaternius_clip": clip.name}
