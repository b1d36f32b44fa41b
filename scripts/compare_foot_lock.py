"""One foot lock against two (issue 21): generated takes put on other skeletons (template presets, as the add-on's
bake puts a take on an auto-rigged asset), locked once with the contacts and paw targets the clip carries, against
the path before it — locked on the generated skeleton, then locked again on the target with contacts re-measured
from the retargeted motion. Judged on the target with the dataset's own contact definition (neither lock's):
planted paws' skating (body lengths/s), paws under the floor (body lengths), leg jitter.

    python scripts/compare_foot_lock.py --seeds 3
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from kirin_core.body.model import load_default_model  # noqa: E402
from kirin_core.data.motion_checks import penetration, skating  # noqa: E402
from kirin_core.diffusion.generate import Generator  # noqa: E402
from kirin_core.motion.clip import MotionClip  # noqa: E402
from kirin_core.motion.features import foot_contacts  # noqa: E402
from kirin_core.motion.footlock import FOOT_IDS  # noqa: E402
from kirin_core.motion.generated import generated_clip  # noqa: E402
from kirin_core.motion.retarget import clip_onto_skeleton  # noqa: E402

PROMPTS = ("A dog walks forward.", "A horse trots forward.", "A cat gallops forward.", "A wolf trots and turns left.")
TARGETS = ("horse", "cat", "dog")


def judge(clip: MotionClip) -> tuple[float, float, float]:
    pos = clip.joint_positions()
    c = foot_contacts(pos, clip.rest_joints, clip.fps)
    paws = pos[:, list(FOOT_IDS)]
    jitter = np.linalg.norm(np.diff(paws, 2, axis=0), axis=-1).mean() * clip.fps ** 2 / clip.body_length()
    return float(skating(clip, c, pos).mean()), float(penetration(clip, pos)), float(jitter)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=None)
    ap.add_argument("--seeds", type=int, default=3)
    a = ap.parse_args()
    gen = Generator(a.model, threads=1)
    model = load_default_model()
    rows = {"two locks (before)": [], "one lock (now)": []}
    for prompt in PROMPTS:
        feats = gen.features(gen.conditions(prompt, None, say=lambda m: None), 4.0, seed=0, variations=a.seeds)
        for f in feats:
            free = generated_clip(f, lock=False)
            first = generated_clip(f, lock=True).copy(contacts=None, paw_targets=None)
            for name in TARGETS:
                rest = model.rest_joints(name)
                for key, src in (("two locks (before)", first), ("one lock (now)", free)):
                    rot, root = clip_onto_skeleton(src, rest, lock=True)
                    rows[key].append(judge(MotionClip.from_matrices(src.fps, rot, root, rest)))
    print(f"{len(PROMPTS)} prompts x {a.seeds} seeds x {len(TARGETS)} skeletons ({', '.join(TARGETS)})")
    print("| path | skating bl/s (mean / worst) | under the floor, bl (worst) | paw jitter bl/s² |")
    print("|---|---|---|---|")
    for key, r in rows.items():
        r = np.array(r)
        print(f"| {key} | {r[:, 0].mean():.3f} / {r[:, 0].max():.3f} | {r[:, 1].max():.4f} | {r[:, 2].mean():.2f} |")


if __name__ == "__main__":
    main()
