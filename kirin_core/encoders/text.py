"""Text encoder at run time: `tokenizers` tokenizer + onnxruntime (no torch, no network).

Token features are the last hidden state of the text model (l × d, all-MiniLM-L6-v2 by default: d = 384) with an
attention mask — the paper's `z_text`. Prompts longer than the manifest's ``max_tokens`` (32 by default, [CLS] and
[SEP] included) are truncated, and :class:`TokenBatch` says which were, so callers can tell the user.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import KirinError
from .common import TEXT_NAME, check_io, make_session, read_manifest


@dataclass
class TokenBatch:
    ids: np.ndarray          # (B, L) int64
    mask: np.ndarray         # (B, L) int64, 1 = real token
    truncated: list[bool]    # per text: was it cut to max_tokens?

    def __len__(self) -> int:
        return len(self.truncated)


@dataclass
class TextFeatures:
    tokens: np.ndarray       # (B, L, D) float32 last hidden state (padding rows are whatever the model gives)
    mask: np.ndarray         # (B, L) bool
    truncated: list[bool]


class Tokenizer:
    """A `tokenizers` JSON tokenizer with Kirin's settings: truncate to ``max_tokens``, pad to a fixed length."""

    def __init__(self, path: str | os.PathLike, max_tokens: int = 32, pad_id: int = 0):
        from tokenizers import Tokenizer as _Tok

        path = Path(path)
        if not path.is_file():
            raise KirinError(f"The tokenizer file {path} is missing.")
        try:
            self._tok = _Tok.from_file(str(path))
        except Exception as exc:
            raise KirinError(f"{path} is not a readable tokenizer file.") from exc
        if max_tokens < 3:
            raise KirinError(f"max_tokens must be at least 3, not {max_tokens}.")
        self.max_tokens = int(max_tokens)
        self.pad_id = int(pad_id)
        self._tok.no_padding()
        self._tok.enable_truncation(max_length=self.max_tokens)   # special tokens kept, like HF truncation

    def __call__(self, texts: str | Sequence[str], pad_to: int | None = None) -> TokenBatch:
        """Tokenise one text or a batch. Rows are padded to ``pad_to`` (default ``max_tokens``; 0 = the longest)."""
        if isinstance(texts, str):
            texts = [texts]
        texts = list(texts)
        if not texts:
            raise KirinError("No text was given to tokenise.")
        for t in texts:
            if not isinstance(t, str):
                raise KirinError(f"A prompt must be text, not {type(t).__name__}.")
        encs = self._tok.encode_batch(texts)
        n = self.max_tokens
        rows = [enc.ids for enc in encs]
        truncated = [bool(enc.overflowing) for enc in encs]   # the cut-off rest lands in `overflowing`
        width = pad_to if pad_to else (n if pad_to is None else max(len(r) for r in rows))
        width = max(width, max(len(r) for r in rows))
        ids = np.full((len(rows), width), self.pad_id, dtype=np.int64)
        mask = np.zeros((len(rows), width), dtype=np.int64)
        for i, r in enumerate(rows):
            ids[i, : len(r)] = r
            mask[i, : len(r)] = 1
        return TokenBatch(ids, mask, truncated)


class TextEncoder:
    """ONNX text encoder from a models folder (default ``models/``)."""

    def __init__(self, models_dir: str | os.PathLike | None = None, threads: int | None = None,
                 name: str = TEXT_NAME):
        folder, self.manifest = read_manifest(models_dir, name, "text")
        m = self.manifest
        self.dim = int(m["dim"])
        self.max_tokens = int(m["max_tokens"])
        self.tokenizer = Tokenizer(folder / m["tokenizer"], self.max_tokens, int(m.get("pad_id", 0)))
        path = folder / m["file"]
        self.session = make_session(path, threads)
        check_io(self.session, m, path)
        self._inputs = list(m["inputs"])

    def run(self, batch: TokenBatch) -> np.ndarray:
        """(B, L, D) float32 token features of a tokenised batch."""
        return run_rows(self.session, self.manifest, batch)

    def encode(self, texts: str | Sequence[str], pad_to: int | None = None) -> TextFeatures:
        """Tokenise and encode; rows padded to ``max_tokens`` unless ``pad_to`` says otherwise."""
        batch = self.tokenizer(texts, pad_to=pad_to)
        return TextFeatures(self.run(batch), batch.mask.astype(bool), batch.truncated)


def run_rows(session, manifest: dict, batch: TokenBatch) -> np.ndarray:
    """Run a text-encoder session. An int8 (dynamically quantised) model computes its activation scales over the
    whole input tensor, so a batch would make one prompt's features depend on its batch mates: int8 models run
    row by row, which keeps a text's features a function of the text (and the padding width) alone."""
    out_name, names = manifest["output"], list(manifest["inputs"])
    feeds = {"input_ids": batch.ids, "attention_mask": batch.mask}
    if manifest.get("precision") != "int8" or len(batch.ids) == 1:
        return np.asarray(session.run([out_name], {k: feeds[k] for k in names})[0], dtype=np.float32)
    rows = [session.run([out_name], {k: feeds[k][i:i + 1] for k in names})[0] for i in range(len(batch.ids))]
    return np.concatenate(rows).astype(np.float32, copy=False)


def mean_pool(features: TextFeatures) -> np.ndarray:
    """(B, D) masked mean of the token features (a sentence embedding, for evaluation and retrieval)."""
    m = features.mask[..., None].astype(np.float32)
    return (features.tokens * m).sum(1) / np.maximum(m.sum(1), 1.0)
