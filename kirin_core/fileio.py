"""Atomic file writing and safe npz reading: the one place Kirin touches files for its own formats.

A leaf module (imports only ``errors``). Outputs are written to a temporary file beside the target and moved into place
with ``os.replace``, so a crash or a cancel never leaves a half-written file, and an existing file is never
overwritten unless the caller says so (DESIGN.md §11).
"""
from __future__ import annotations

import contextlib
import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from .errors import KirinError

# Every temporary file Kirin writes beside an output holds this in its name (``.<stem>.kirin-tmp-XXXXXXXX<suffix>``):
# the marker by which the batch's clean-up finds what a killed run left behind, and never touches a user's file.
TEMP_MARK = ".kirin-tmp-"


def check_input_file(path: str | os.PathLike, what: str) -> Path:
    """An input file that exists, is a file (not a folder) and can be read, or one KirinError sentence."""
    path = Path(path)
    if path.is_dir():
        raise KirinError(f"{path} is a folder, not a {what} file.")
    if not path.exists():
        raise KirinError(f"The {what} file {path} does not exist.")
    if not path.is_file():
        raise KirinError(f"{path} is not a regular file (a {what} file was expected).")
    if not os.access(path, os.R_OK):
        raise KirinError(f"The {what} file {path} cannot be read (permission denied).")
    return path


def check_writable(path: str | os.PathLike, overwrite: bool, make_parents: bool = False) -> Path:
    """Validate an output path before any work is done; returns it as a Path. With ``make_parents`` the folder may
    be missing (the writer makes it): its nearest existing ancestor must then be a writable folder."""
    path = Path(path)
    if path.is_dir():
        raise KirinError(f"The output {path} is a folder; give a file name inside it.")
    if path.exists() and not overwrite:
        raise KirinError(f"{path} already exists; pass --overwrite to replace it.")
    parent = path.parent if str(path.parent) else Path(".")
    if make_parents:
        while not parent.exists() and parent != parent.parent:
            if parent.is_symlink():
                break
            parent = parent.parent
    if not parent.exists():
        raise KirinError(f"The folder {parent} does not exist.")
    if not parent.is_dir():
        raise KirinError(f"{parent} is a file, so the output {path} cannot be written inside it.")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise KirinError(f"The folder {parent} is not writable.")
    return path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, overwrite: bool = False) -> Iterator[Path]:
    """Yield a temporary path to write; on success it replaces ``path`` atomically, on error it is removed."""
    path = check_writable(path, overwrite)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}{TEMP_MARK}", suffix=path.suffix or ".tmp",
                                   dir=path.parent or ".")
    except OSError as exc:
        raise KirinError(f"The folder {path.parent} cannot be written ({exc.strerror or exc}).") from None
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)           # mkstemp makes 0600 files; outputs get the usual permissions
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        if path.exists() and not overwrite:
            raise KirinError(f"{path} appeared while writing; it was left untouched.")
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def save_npz(path: str | os.PathLike, arrays: dict[str, Any], overwrite: bool = False, compress: bool = True) -> Path:
    """Write arrays to an .npz file atomically."""
    with atomic_path(path, overwrite) as tmp:
        with open(tmp, "wb") as fh:
            (np.savez_compressed if compress else np.savez)(fh, **arrays)
    return Path(path)


def save_text(path: str | os.PathLike, text: str, overwrite: bool = False) -> Path:
    """Write UTF-8 text atomically (reports, tables)."""
    with atomic_path(path, overwrite) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def read_bytes(path: str | os.PathLike, what: str) -> bytes:
    """The bytes of an input file, or one KirinError sentence if it is missing or unreadable."""
    path = check_input_file(path, what)
    try:
        return path.read_bytes()
    except OSError as exc:
        raise KirinError(f"The {what} file {path} cannot be read ({exc.strerror or exc}).") from None


def read_kirin_json(path: str | os.PathLike, what: str, fmt: str, version: int, missing: str | None = None) -> dict:
    """A Kirin JSON file (a denoiser config, an encoder manifest): present, readable JSON, an object with Kirin's
    ``format`` and this Kirin's ``version`` for it — or one KirinError sentence (``missing`` replaces the default
    sentence for a file that is not there)."""
    path = Path(path)
    if not path.is_file():
        raise KirinError(missing or f"The {what} {path} does not exist.")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise KirinError(f"The {what} {path} is not readable JSON ({exc.__class__.__name__}).") from None
    if not isinstance(data, dict) or data.get("format") != fmt:
        raise KirinError(f"{path} is not a Kirin {what}.")
    if data.get("version") != version:
        raise KirinError(f"{path} is {what} version {data.get('version')!r}; this Kirin reads version {version}.")
    return data


def load_npz(path: str | os.PathLike, what: str) -> dict[str, np.ndarray]:
    """Read every array of an .npz file into memory, or raise KirinError naming ``what`` the file should be."""
    path = check_input_file(path, what)
    try:
        with open(path, "rb") as fh:
            head = fh.read(4)
    except OSError as exc:
        raise KirinError(f"The {what} file {path} cannot be read ({exc.strerror or exc}).") from None
    if head not in (b"PK\x03\x04", b"PK\x05\x06"):        # a zip archive (the second: one with no arrays)
        raise KirinError(f"{path} is not a readable {what} file (it is not an .npz archive, so not a Kirin file).")
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
        raise KirinError(f"{path} is not a readable {what} file (it is truncated or corrupt: {exc}).") from None


def _numpy_pickle_globals() -> list:
    """The numpy names a checkpoint of plain arrays needs (array and scalar reconstruction, dtypes) — nothing that
    calls other code. numpy 1.x keeps them in ``numpy.core``, 2.x in ``numpy._core``."""
    import warnings
    allowed: list = [np.ndarray, np.dtype]
    for name in ("_core", "core"):
        with warnings.catch_warnings():                    # numpy 2 warns that numpy.core is deprecated
            warnings.simplefilter("ignore", DeprecationWarning)
            multiarray = getattr(getattr(np, name, None), "multiarray", None)
        for fn in ("_reconstruct", "scalar"):
            f = getattr(multiarray, fn, None)
            if f is not None and f not in allowed:
                allowed.append(f)
    kinds = (np.float64, np.float32, np.float16, np.int64, np.int32, np.int16, np.int8, np.uint8, np.bool_)
    allowed += [type(np.dtype(k)) for k in kinds] + list(kinds)
    return allowed


def load_torch_data(path: str | os.PathLike, what: str) -> Any:
    """A torch file (checkpoint, evaluator) read as *data only*: ``torch.load(weights_only=True)`` with numpy arrays
    allowed, so a crafted file cannot run code (a pickle naming any other callable is refused before it is called).
    One KirinError sentence if it is missing, unreadable or not plain data."""
    import pickle

    import torch
    path = check_input_file(path, what)
    import warnings
    try:
        with torch.serialization.safe_globals(_numpy_pickle_globals()), warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)      # "Detected pickle protocol 4 …": noise for a user
            return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:
        raise KirinError(f"{path} is not a {what} file Kirin can read as data (it names code to run, or is "
                         f"corrupt); it was not loaded.") from None
    except Exception as exc:  # noqa: BLE001 - any unreadable file is one sentence
        raise KirinError(f"The {what} file {path} cannot be read ({type(exc).__name__}).") from None
