"""Image encoder at run time: Pillow + numpy preprocessing and onnxruntime (no torch, no network).

The global feature (1 × d; EfficientNet-Lite0 pooled features by default, d = 1280) is the paper's `z_img`.
Preprocessing follows the manifest, i.e. the training of the weights: for EfficientNet-Lite0 (TF checkpoint) resize
the shorter side to 256 (bicubic), centre-crop 224, `(pixel − 127) / 128`; Hugging Face models record their own
processor settings at export. Any Pillow-readable image works: palette, greyscale, 16-bit, RGBA (composited on
white), CMYK, EXIF-rotated photos; anything unreadable raises KirinError with one sentence.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..errors import KirinError
from .common import IMAGE_NAME, check_io, make_session, read_manifest

MAX_PIXELS = 16384 * 16384     # refuse decompression bombs with a sentence instead of a warning


@dataclass
class Preprocess:
    """Resize → centre crop → normalise (mean/std in 0–255 pixel units), NCHW float32."""

    size: int = 224                       # square network input
    resize_shorter: int | None = 256      # shorter side before the crop; None = resize straight to size × size
    mean: tuple[float, float, float] = (127.0, 127.0, 127.0)
    std: tuple[float, float, float] = (128.0, 128.0, 128.0)
    resample: str = "bicubic"
    background: tuple[int, int, int] = field(default=(255, 255, 255))  # what transparent pixels become

    @classmethod
    def from_manifest(cls, m: dict[str, Any]) -> "Preprocess":
        p = m["preprocess"]
        return cls(size=int(p["size"]), resize_shorter=p.get("resize_shorter"), mean=tuple(p["mean"]),
                   std=tuple(p["std"]), resample=p.get("resample", "bicubic"))

    def to_manifest(self) -> dict[str, Any]:
        return {"size": self.size, "resize_shorter": self.resize_shorter, "mean": list(self.mean),
                "std": list(self.std), "resample": self.resample}

    def __call__(self, image) -> np.ndarray:
        """(3, size, size) float32 from a path or a PIL image."""
        from PIL import Image

        if not isinstance(image, Image.Image):   # JPEGs decode at 1/2–1/8 scale when still ≥ 2× the target
            image = open_image(image, draft=2 * (self.resize_shorter or self.size))
        img = to_rgb(image, self.background)
        resample = {"bicubic": Image.BICUBIC, "bilinear": Image.BILINEAR, "nearest": Image.NEAREST,
                    "lanczos": Image.LANCZOS}[self.resample]
        w, h = img.size
        if self.resize_shorter:
            s = self.resize_shorter / min(w, h)
            nw, nh = max(self.size, round(w * s)), max(self.size, round(h * s))
            img = img.resize((nw, nh), resample, reducing_gap=3.0)
            left, top = (nw - self.size) // 2, (nh - self.size) // 2
            img = img.crop((left, top, left + self.size, top + self.size))
        else:
            img = img.resize((self.size, self.size), resample, reducing_gap=3.0)
        a = np.asarray(img, dtype=np.float32)
        a = (a - np.asarray(self.mean, np.float32)) / np.asarray(self.std, np.float32)
        return np.ascontiguousarray(a.transpose(2, 0, 1))


def open_image(path: str | os.PathLike, draft: int | None = None):
    """Open and fully decode an image file, or raise KirinError naming the problem in one sentence. ``draft``: let
    JPEG decoding scale down (DCT scaling) as long as the shorter side stays at least ``draft`` pixels."""
    from PIL import Image, ImageOps, UnidentifiedImageError

    path = Path(path)
    if not path.exists():
        raise KirinError(f"The image {path} does not exist.")
    if not path.is_file():
        raise KirinError(f"The image path {path} is not a file.")
    try:
        with Image.open(path) as img:
            if img.width * img.height > MAX_PIXELS:
                raise KirinError(f"The image {path} is too large ({img.width} × {img.height} pixels).")
            if img.width < 1 or img.height < 1:
                raise KirinError(f"The image {path} is empty.")
            if draft and img.format == "JPEG" and img.mode in ("RGB", "L") and min(img.size) > 2 * draft:
                scale = min(img.size) / draft
                img.draft(img.mode, (int(img.width / scale) + 1, int(img.height / scale) + 1))
            img.load()
            try:
                img = ImageOps.exif_transpose(img)
            except Exception:   # broken EXIF: keep the pixels as stored
                pass
            return img.copy()
    except KirinError:
        raise
    except UnidentifiedImageError as exc:
        raise KirinError(f"{path} is not an image Kirin can read.") from exc
    except Image.DecompressionBombError as exc:
        raise KirinError(f"The image {path} is too large to read safely.") from exc
    except (OSError, ValueError, SyntaxError, EOFError) as exc:
        raise KirinError(f"The image {path} is damaged or truncated and cannot be read.") from exc


def to_rgb(img, background: tuple[int, int, int] = (255, 255, 255)):
    """8-bit RGB from any Pillow mode: L/LA/P/PA/RGBA (alpha composited on ``background``), CMYK, YCbCr, I;16, I, F."""
    from PIL import Image

    mode = img.mode
    if mode == "RGB":
        return img
    if mode.startswith("I") or mode == "F":          # 16/32-bit integer or float greyscale
        a = np.asarray(img, dtype=np.float64)
        if mode == "F":
            lo, hi = (0.0, 1.0) if a.size and a.min() >= 0.0 and a.max() <= 1.0 else (float(a.min()), float(a.max()))
        else:
            lo, hi = 0.0, (65535.0 if mode.startswith("I;16") or (a.size and a.max() > 255) else 255.0)
        a = np.clip((a - lo) / max(hi - lo, 1e-12), 0.0, 1.0) * 255.0
        return Image.fromarray(np.round(np.nan_to_num(a)).astype(np.uint8), "L").convert("RGB")
    if mode == "P" and "transparency" in img.info:
        img = img.convert("RGBA")
    elif mode == "P":
        return img.convert("RGB")
    if mode in ("LA", "PA", "La", "RGBa"):
        img = img.convert("RGBA")
    if img.mode == "RGBA":
        base = Image.new("RGB", img.size, background)
        base.paste(img, mask=img.getchannel("A"))
        return base
    try:
        return img.convert("RGB")
    except (ValueError, OSError) as exc:
        raise KirinError(f"Images of mode {mode} cannot be converted to RGB.") from exc


class ImageEncoder:
    """ONNX image encoder from a models folder (default ``models/``)."""

    def __init__(self, models_dir: str | os.PathLike | None = None, threads: int | None = None,
                 name: str = IMAGE_NAME):
        folder, self.manifest = read_manifest(models_dir, name, "image")
        self.dim = int(self.manifest["dim"])
        self.preprocess = Preprocess.from_manifest(self.manifest)
        path = folder / self.manifest["file"]
        self.session = make_session(path, threads)
        check_io(self.session, self.manifest, path)

    def run(self, pixels: np.ndarray) -> np.ndarray:
        """(B, D) float32 features of preprocessed (B, 3, S, S) pixels."""
        pixels = np.ascontiguousarray(pixels, dtype=np.float32)
        name = self.manifest["inputs"][0]
        return np.asarray(self.session.run([self.manifest["output"]], {name: pixels})[0], dtype=np.float32)

    def encode(self, images: Sequence | str | os.PathLike) -> np.ndarray:
        """(B, D) global features of image paths or PIL images (one image → B = 1)."""
        if isinstance(images, (str, os.PathLike)) or not isinstance(images, Sequence):
            images = [images]
        if not images:
            raise KirinError("No image was given to encode.")
        return self.run(np.stack([self.preprocess(im) for im in images]))
