"""Picture: the same prompt and seed from two denoisers, side by side as contact sheets (docs/gait_before_after.png).

Each row is what ``kirin generate`` writes (decoded, foot-locked) for the prompt, drawn as the template mesh of the
species preset; 8 frames over the first 2 seconds, so a stride shows as the legs changing between tiles.

    .venv/bin/python scripts/render_gait_comparison.py --before OLD.onnx --after models/kirin_denoiser.onnx \
        [--prompt "A horse trots forward."] [--preset horse] [--out docs/gait_before_after.png]
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from PIL import Image, ImageDraw

from kirin_core.diffusion.generate import Generator
from kirin_core.motion.generated import generated_clip
from kirin_core.motion.picture import contact_sheet


def sheet(model: str, prompt: str, preset: str, seed: int, seconds: float, label: str, folder: Path) -> Image.Image:
    gen = Generator(model, threads=1)
    f = gen.features(gen.conditions(prompt, None, say=lambda m: None), 4.0, seed=seed, variations=1)[0]
    clip = generated_clip(f, name=label)
    n = int(seconds * clip.fps)
    clip = clip.copy(rotations=clip.rotations[:n], root_translation=clip.root_translation[:n])
    out = folder / f"{label}.png"
    contact_sheet(clip, out, n=8, overwrite=True, preset=preset, caption=prompt)
    return Image.open(out).convert("RGB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", required=True)
    ap.add_argument("--after", required=True)
    ap.add_argument("--prompt", default="A horse trots forward.")
    ap.add_argument("--preset", default="horse")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--out", default="docs/gait_before_after.png")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = [sheet(args.before, args.prompt, args.preset, args.seed, args.seconds, "before", Path(tmp)),
                sheet(args.after, args.prompt, args.preset, args.seed, args.seconds, "after", Path(tmp))]
    w = max(r.width for r in rows)
    out = Image.new("RGB", (w, sum(r.height for r in rows)), (255, 255, 255))
    y = 0
    for r in rows:
        out.paste(r, (0, y))
        y += r.height
    ImageDraw.Draw(out).line([(0, rows[0].height), (w, rows[0].height)], fill=(120, 120, 120), width=2)
    out.save(args.out, optimize=True)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
