"""Reader for the layout of the paper authors' public MDM fork (HumanML3D-style), so their data plugs in when released.

Layout: ``new_joint_vecs*/<id>.npy`` (T, D) feature arrays, ``texts*/<id>.txt`` with one ``caption#tokens#from#to``
line per caption (tokens ``word/POS`` separated by spaces; from/to in seconds, 0.0 or NaN meaning the whole clip),
``train.txt`` / ``test.txt`` (and optionally ``val.txt``) listing ids, ``Mean.npy`` / ``Std.npy`` (D,). Several
``new_joint_vecs*`` / ``texts*`` folders (e.g. per source) are read together.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import KirinError


@dataclass
class MdmCaption:
    caption: str
    tokens: list[str]
    start: float | None      # seconds, None = whole clip
    end: float | None


@dataclass
class MdmDataset:
    root: Path
    splits: dict[str, list[str]]
    motion_files: dict[str, Path]
    texts: dict[str, list[MdmCaption]] = field(default_factory=dict)
    mean: np.ndarray | None = None
    std: np.ndarray | None = None

    def motion(self, clip_id: str) -> np.ndarray:
        if clip_id not in self.motion_files:
            raise KirinError(f"The MDM dataset {self.root} has no motion {clip_id!r}.")
        a = np.load(self.motion_files[clip_id], allow_pickle=False)
        if a.ndim != 2:
            raise KirinError(f"{self.motion_files[clip_id]} holds an array of shape {a.shape}, not (frames, features).")
        return a

    def ids(self, split: str) -> list[str]:
        return list(self.splits.get(split, []))


def is_mdm_layout(root: str | Path) -> bool:
    root = Path(root)
    return any(root.glob("new_joint_vecs*")) and any(root.glob("texts*"))


def _time(v: str) -> float | None:
    try:
        x = float(v)
    except ValueError:
        return None
    return None if (math.isnan(x) or x == 0.0) else x


def parse_text_line(line: str, where: str = "") -> MdmCaption:
    parts = line.rstrip("\n").split("#")
    if len(parts) < 2:
        raise KirinError(f"{where}: the line {line.strip()!r} is not 'caption#tokens#from#to'.")
    start = _time(parts[2]) if len(parts) > 2 else None
    end = _time(parts[3]) if len(parts) > 3 else None
    return MdmCaption(parts[0].strip(), parts[1].split(), start, end)


def load_mdm_dataset(root: str | Path) -> MdmDataset:
    """Read the index of an MDM-layout folder (motions load lazily with :meth:`MdmDataset.motion`)."""
    root = Path(root)
    if not root.is_dir() or not is_mdm_layout(root):
        raise KirinError(f"{root} is not a folder in the MDM layout (it needs new_joint_vecs*/ and texts*/).")
    motion_files: dict[str, Path] = {}
    for d in sorted(root.glob("new_joint_vecs*")):
        for f in sorted(d.glob("*.npy")):
            motion_files.setdefault(f.stem, f)
    texts: dict[str, list[MdmCaption]] = {}
    for d in sorted(root.glob("texts*")):
        for f in sorted(d.glob("*.txt")):
            lines = [ln for ln in f.read_text(encoding="utf-8").splitlines() if ln.strip()]
            texts.setdefault(f.stem, []).extend(parse_text_line(ln, str(f)) for ln in lines)
    splits = {}
    for name in ("train", "val", "test", "train_val", "all"):
        f = root / f"{name}.txt"
        if f.is_file():
            splits[name] = [ln.strip() for ln in f.read_text(encoding="utf-8").splitlines() if ln.strip()]
    if "train" not in splits and "test" not in splits:
        raise KirinError(f"{root} has neither train.txt nor test.txt.")
    mean = np.load(root / "Mean.npy") if (root / "Mean.npy").is_file() else None
    std = np.load(root / "Std.npy") if (root / "Std.npy").is_file() else None
    if mean is not None and std is not None and mean.shape != std.shape:
        raise KirinError(f"{root}: Mean.npy has shape {mean.shape} but Std.npy {std.shape}.")
    return MdmDataset(root=root, splits=splits, motion_files=motion_files, texts=texts, mean=mean, std=std)
