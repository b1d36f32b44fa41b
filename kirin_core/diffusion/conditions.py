"""Condition inputs of the denoiser (numpy, no torch): text tokens + mask, image feature + flag.

An *encoder pair* turns captions into ``(z_text (N, L, 384) float32, text_mask (N, L) float32)`` and image files into
``z_img (N, 1280) float32``. Two pairs exist:

- ``"onnx"``: the shipped frozen encoders (:mod:`kirin_core.encoders`: all-MiniLM-L6-v2 token features, at most 32
  tokens; EfficientNet-Lite0 global feature), the ones a trained model is paired with;
- ``"hash"``: deterministic stand-ins for tests (each word → a fixed pseudo-random 384-vector, each image file → a
  fixed vector from its pixels), so test models learn something from the words without any model file.

The pair a model was trained with is recorded in its config (``encoders``) and checked at generation time.
"""
from __future__ import annotations

import os
import re
import zlib
from pathlib import Path

import numpy as np

from ..errors import KirinError

TEXT_DIM = 384
IMAGE_DIM = 1280
MAX_TOKENS = 32


def stack_text(feats: list[np.ndarray], max_tokens: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per-caption (l_i, 384) token arrays → padded (N, L, 384) and mask (N, L) (L = the longest, ≥ 1)."""
    n = len(feats)
    length = max([f.shape[0] for f in feats] + [1])
    if max_tokens:
        length = min(length, max_tokens)
    z = np.zeros((n, length, TEXT_DIM), np.float32)
    m = np.zeros((n, length), np.float32)
    for i, f in enumerate(feats):
        k = min(f.shape[0], length)
        z[i, :k] = f[:k]
        m[i, :k] = 1.0
    return z, m


class HashTextEncoder:
    """Test stand-in: lower-cased words (at most 32) → unit pseudo-random vectors seeded by the word."""

    name = "hash"

    def encode_with_truncation(self, texts: list[str]) -> tuple[list[np.ndarray], list[bool]]:
        return self.encode_tokens(texts), [len(re.findall(r"[a-z]+", s.lower())) > MAX_TOKENS for s in texts]

    def encode_tokens(self, texts: list[str]) -> list[np.ndarray]:
        out = []
        for s in texts:
            words = re.findall(r"[a-z]+", s.lower())[:MAX_TOKENS]
            vec = [np.random.default_rng(zlib.crc32(w.encode())).standard_normal(TEXT_DIM) for w in words]
            out.append((np.stack(vec) if vec else np.zeros((0, TEXT_DIM))).astype(np.float32))
        return out


class HashImageEncoder:
    """Test stand-in: an image file → a fixed vector seeded by a hash of its bytes (missing file: KirinError)."""

    name = "hash"

    def encode(self, paths: list[str | os.PathLike]) -> np.ndarray:
        out = np.zeros((len(paths), IMAGE_DIM), np.float32)
        for i, p in enumerate(paths):
            try:
                data = Path(p).read_bytes()
            except OSError:
                raise KirinError(f"The image {p} cannot be read.") from None
            out[i] = np.random.default_rng(zlib.crc32(data)).standard_normal(IMAGE_DIM)
        return out


class OnnxTextEncoder:
    """Adapter around :class:`kirin_core.encoders.text.TextEncoder` (token features + attention mask)."""

    name = "onnx"

    def __init__(self, **kw):
        try:
            from ..encoders.text import TextEncoder
        except ImportError:  # pragma: no cover - only in a Kirin without the encoders package
            raise KirinError("The text encoder (kirin_core.encoders.text) is not part of this Kirin yet, so text "
                             "cannot be encoded; install a Kirin with models/ encoders.") from None
        self.enc = TextEncoder(**kw)

    def encode_tokens(self, texts: list[str]) -> list[np.ndarray]:
        return self.encode_with_truncation(texts)[0]

    def encode_with_truncation(self, texts: list[str]) -> tuple[list[np.ndarray], list[bool]]:
        res = self.enc.encode(list(texts), pad_to=0)
        feats, mask = np.asarray(res.tokens, np.float32), np.asarray(res.mask)
        return [feats[i][mask[i] > 0] for i in range(len(texts))], list(res.truncated)


class OnnxImageEncoder:
    """Adapter around :class:`kirin_core.encoders.image.ImageEncoder` (global feature)."""

    name = "onnx"

    def __init__(self, **kw):
        try:
            from ..encoders.image import ImageEncoder
        except ImportError:
            raise KirinError("The image encoder (kirin_core.encoders.image) is not part of this Kirin yet, so images "
                             "cannot be encoded; install a Kirin with models/ encoders.") from None
        self.enc = ImageEncoder(**kw)

    def encode(self, paths: list[str | os.PathLike]) -> np.ndarray:
        out = np.asarray(self.enc.encode([str(p) for p in paths]), np.float32)
        return out.reshape(len(paths), -1)


def encoder_tag(kind: str, models_dir: str | os.PathLike | None = None) -> str:
    """A short id of the encoder files a feature cache / model belongs to: "hash", or a digest of the bytes that
    determine the features (the two ONNX files and the tokenizer; manifests may be rewritten without changing them)."""
    if kind != "onnx":
        return kind
    import hashlib
    folder = Path(models_dir) if models_dir else Path(__file__).resolve().parents[2] / "models"
    h = hashlib.sha1()
    for name in ("text_encoder.onnx", "text_tokenizer.json", "image_encoder.onnx"):
        f = folder / name
        h.update(f.read_bytes() if f.is_file() else b"-")
    return "onnx-" + h.hexdigest()[:10]


def get_encoders(kind: str):
    """(text encoder, image encoder) of a kind: "onnx" (shipped) or "hash" (tests)."""
    if kind == "hash":
        return HashTextEncoder(), HashImageEncoder()
    if kind == "onnx":
        return OnnxTextEncoder(), OnnxImageEncoder()
    raise KirinError(f"Unknown encoder kind {kind!r}; use 'onnx' or 'hash'.")


__all__ = ["HashImageEncoder", "HashTextEncoder", "IMAGE_DIM", "MAX_TOKENS", "TEXT_DIM", "encoder_tag", "get_encoders",
           "stack_text"]
