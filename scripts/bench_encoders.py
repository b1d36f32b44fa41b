"""Time the shipped encoders on this machine: tokenise + encode a prompt, preprocess + encode an image.

    .venv/bin/python scripts/bench_encoders.py [--threads N] [--repeats R] [--json]

Medians over R runs after one warm-up; the first-call (session creation) time is reported separately.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from kirin_core.encoders.image import ImageEncoder  # noqa: E402
from kirin_core.encoders.text import TextEncoder  # noqa: E402

PROMPT = "a wolf trots forward, then turns left and sniffs the ground"


def median_ms(fn, repeats: int) -> float:
    fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return round(1e3 * float(np.median(ts)), 2)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=None, help="onnxruntime intra-op threads (default: up to 4)")
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--models", default=None)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)

    t0 = time.perf_counter()
    text = TextEncoder(a.models, threads=a.threads)
    t_text_load = time.perf_counter() - t0
    t0 = time.perf_counter()
    image = ImageEncoder(a.models, threads=a.threads)
    t_image_load = time.perf_counter() - t0

    img_small = sorted((ROOT / "data" / "images").glob("*/*.png"))[0]
    from PIL import Image

    with tempfile.TemporaryDirectory() as tmp:
        big = Path(tmp) / "photo.jpg"
        Image.open(img_small).convert("RGB").resize((1920, 1080)).save(big, quality=90)
        r = {
            "cpu_count": os.cpu_count(), "threads": a.threads or "default", "repeats": a.repeats,
            "text_precision": text.manifest["precision"], "image_precision": image.manifest["precision"],
            "load_text_s": round(t_text_load, 3), "load_image_s": round(t_image_load, 3),
            "tokenise_ms": median_ms(lambda: text.tokenizer(PROMPT), a.repeats),
            "text_1_prompt_ms": median_ms(lambda: text.encode(PROMPT), a.repeats),
            "text_8_prompts_ms": median_ms(lambda: text.encode([PROMPT] * 8), max(3, a.repeats // 4)),
            "image_preprocess_224png_ms": median_ms(lambda: image.preprocess(img_small), a.repeats),
            "image_preprocess_1080p_jpg_ms": median_ms(lambda: image.preprocess(big), a.repeats),
            "image_224png_total_ms": median_ms(lambda: image.encode(img_small), a.repeats),
            "image_1080p_jpg_total_ms": median_ms(lambda: image.encode(big), a.repeats),
        }
    try:
        r["load_average_1min"] = round(os.getloadavg()[0], 2)
    except OSError:
        pass
    if a.json:
        print(json.dumps(r, indent=2))
    else:
        for k, v in r.items():
            print(f"{k:32s} {v}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
