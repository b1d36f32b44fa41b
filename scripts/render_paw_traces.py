"""Picture: one generated motion's paw heights before and after a change of the generation decoding.

``--compare session3`` (docs/paw_decode_before_after.png, "A dog trots forward.", seed 2): "before" locks the paws
where the contact block says > 0.5 or the decoded paw is low and slow, shifting the paw path around each plant
(``lock_feet`` with its defaults). ``--compare slide`` (docs/paw_slide_before_after.png, "The rabbit pronks straight
ahead at a fast pace.", seed 3): "before" is today's decoding without stepping dragged paws
(``lock_feet(slide_low=0)``). "After" is what ``kirin generate`` writes now (``motion.generated.generated_clip``: soft
contacts, easing, swing floor, one-frame plants, dragged paws stepped). Each curve is a paw's height above its floor
over time (body lengths); red where the skating measure of `kirin eval motion` counts the paw as on the ground
(within 0.01 bl of the floor) while it moves over it faster than 0.3 bl/s.

    .venv/bin/python scripts/render_paw_traces.py [--compare session3|slide] [--prompt TEXT] [--seed N] [--out PNG]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from kirin_core.diffusion.generate import Generator  # noqa: E402
from kirin_core.motion.generated import (SWING_CLEARANCE, generated_clip, generated_contacts,  # noqa: E402
                                         generated_paws)
from kirin_core.eval.metrics import physical  # noqa: E402
from kirin_core.motion.features import FOOT_INDICES, SLICES, foot_contacts  # noqa: E402
from kirin_core.motion.footlock import lock_feet  # noqa: E402

PAWS = ("left fore", "right fore", "left hind", "right hind")
COLOURS = ((40, 90, 200), (90, 160, 230), (30, 140, 70), (120, 200, 120))


def decodings(features: np.ndarray, compare: str = "session3") -> dict:
    raw = generated_clip(features, lock=False)
    paws = generated_paws(features, raw)
    if compare == "slide":
        before = lock_feet(raw, generated_contacts(features, raw, paws), paw_targets=paws,
                           clearance=SWING_CLEARANCE, ease=True, min_run=1, slide_low=0.0)
    else:
        said = features[:, SLICES["foot_contacts"]] > 0.5
        seen = foot_contacts(raw.joint_positions(), raw.rest_joints, raw.fps) > 0.5
        before = lock_feet(raw, said | seen, paw_targets=paws)
    return {"before": before, "after": generated_clip(features)}


def panel(clip, title: str, size=(900, 260)) -> Image.Image:
    w, h = size
    img = Image.new("RGB", size, "white")
    d = ImageDraw.Draw(img)
    pos = clip.joint_positions()
    bl = clip.body_length()
    height = (pos[:, FOOT_INDICES, 2] - clip.rest_joints[FOOT_INDICES, 2]) / bl
    speed = np.linalg.norm(np.gradient(pos[:, FOOT_INDICES, :2], axis=0), axis=-1) * clip.fps / bl
    # "on the ground" exactly as the evaluator's skating measure has it (kirin_core.eval.metrics.physical)
    low = foot_contacts(pos, clip.rest_joints, clip.fps, contact_velocity=1e9, contact_height=0.01) > 0.5
    skate = low & (speed > 0.3)
    left, top, bottom = 50, 34, h - 28
    top_h = max(0.12, float(height.max()) * 1.05)
    t = np.arange(len(pos)) / clip.fps
    x = left + (w - left - 12) * t / max(t[-1], 1e-9)
    y = lambda v: bottom - (bottom - top) * np.clip(v, -0.01, top_h) / top_h  # noqa: E731
    d.line([(left, y(0.0)), (w - 12, y(0.0))], fill=(160, 160, 160))
    d.line([(left, y(0.01)), (w - 12, y(0.01))], fill=(220, 220, 220))
    for k in range(4):
        pts = list(zip(x, y(height[:, k])))
        d.line(pts, fill=COLOURS[k], width=2)
        for i in np.nonzero(skate[:, k])[0]:
            d.ellipse([x[i] - 3, y(height[i, k]) - 3, x[i] + 3, y(height[i, k]) + 3], fill=(220, 30, 30))
    sk = physical(clip)["skating"]
    d.text((left, 8), f"{title} - skating {sk:.2f} bl/s (paw speed while within 0.01 bl of the floor); "
                      f"paw height above its floor, body lengths", fill="black")
    d.text((4, y(top_h) - 6), f"{top_h:.2f}", fill="black")
    d.text((4, y(0.0) - 6), "0", fill="black")
    label = f"time 0 to {t[-1]:.1f} s"
    d.text((left, h - 20), label, fill="black")
    px = left + d.textlength(label) + 24
    for k in range(4):
        d.line([(px, h - 13), (px + 16, h - 13)], fill=COLOURS[k], width=3)
        d.text((px + 20, h - 20), PAWS[k], fill="black")
        px += 20 + d.textlength(PAWS[k]) + 24
    d.ellipse([px, h - 16, px + 6, h - 10], fill=(220, 30, 30))
    d.text((px + 10, h - 20), "skating frame", fill="black")
    return img


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--compare", choices=("session3", "slide"), default="session3")
    ap.add_argument("--prompt", default=None)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    slide = args.compare == "slide"
    args.prompt = args.prompt or ("The rabbit pronks straight ahead at a fast pace." if slide
                                  else "A dog trots forward.")
    args.out = args.out or f"docs/{'paw_slide' if slide else 'paw_decode'}_before_after.png"
    gen = Generator(None, threads=1)
    f = gen.features(gen.conditions(args.prompt, None, say=lambda m: None), args.seconds, seed=args.seed)[0]
    rows = [panel(c, f"{name}: \"{args.prompt}\" seed {args.seed}") for name, c in decodings(f, args.compare).items()]
    out = Image.new("RGB", (rows[0].width, sum(r.height for r in rows)), "white")
    for i, r in enumerate(rows):
        out.paste(r, (0, i * r.height))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    out.save(args.out)
    print(f"{args.out} written")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
