"""Quick semantic and morphology probes of a denoiser through the run-time path (not the evaluator, which is
``kirin eval motion``): turn direction, walk < trot < gallop speed, and the leg/body ratio with and without a
reference image. Everything is measured from the generated features themselves.

    python scripts/probe_denoiser.py [--model models/kirin_denoiser.onnx] [--k 8] [--json]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from kirin_core.body.model import body_length, load_default_model  # noqa: E402
from kirin_core.body.skeleton import JOINT_INDEX as J  # noqa: E402
from kirin_core.data.images import default_folder  # noqa: E402
from kirin_core.diffusion.generate import Generator  # noqa: E402
from kirin_core.motion.generated import rest_from_features  # noqa: E402
from kirin_core.motion.features import SLICES  # noqa: E402

SPECIES = ("dog", "horse", "cat")
LONG_LEGGED = ("deer", "moose", "horse")


def leg_ratio(rest: np.ndarray) -> float:
    leg = sum(np.linalg.norm(rest[J[a]] - rest[J[b]]) for a, b in (("LLeg1", "LLeg2"), ("LLeg2", "LLeg3"),
                                                                     ("LLeg3", "LFoot")))
    return float(leg / body_length(rest))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default=None)
    ap.add_argument("--k", type=int, default=8)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    gen = Generator(a.model, a.threads)

    def feats(prompt, img=None, seconds=4.0, seed=0):
        return gen.features(gen.conditions(prompt, img, say=lambda m: None), seconds, seed=seed, variations=a.k)

    out: dict = {"k": a.k}
    right = total = 0
    for sp in SPECIES:
        for side, sign in (("left", 1), ("right", -1)):
            f = feats(f"The {sp} walks ahead and then turns to its {side}.", seed=1)
            yaw = np.degrees(f[:, :-1, SLICES["root_yaw_velocity"]][..., 0].sum(1) / 20.0)
            right += int(np.sum(np.sign(yaw) == sign))
            total += len(yaw)
    out["turn_direction_right"] = right / total
    ok = n = 0
    speeds = {}
    for sp in SPECIES:
        v = {}
        for gait in ("walking", "trotting", "galloping"):
            f = feats(f"A {sp} is {gait} straight ahead.", seed=2)
            v[gait] = -f[:, :, SLICES["root_velocity"]][..., 1].mean(1)
        ok += int(np.sum((v["walking"] < v["trotting"]) & (v["trotting"] < v["galloping"])))
        n += a.k
        speeds[sp] = {g: float(np.mean(x)) for g, x in v.items()}
    out["speed_order_right"] = ok / n
    out["mean_forward_speed_m_s"] = speeds
    bm = load_default_model()
    mean_rest = bm.rest_joints(None)
    morph = {}
    for cat in LONG_LEGGED:
        img = default_folder() / cat / f"{cat}_000.png"
        ft = feats("An animal walks forward.", None, seed=3)
        fi = feats("An animal walks forward.", img, seed=3)
        target = leg_ratio(bm.rest_joints(cat))
        rt = float(np.mean([leg_ratio(rest_from_features(f, mean_rest)) for f in ft]))
        ri = float(np.mean([leg_ratio(rest_from_features(f, mean_rest)) for f in fi]))
        morph[cat] = {"target": target, "text_only": rt, "text_image": ri, "image_closer": abs(ri - target) < abs(rt - target)}
    out["leg_body_ratio"] = morph
    if a.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"turn direction right: {out['turn_direction_right']:.1%}; speed order right: "
              f"{out['speed_order_right']:.1%}")
        for sp, v in speeds.items():
            print(f"  {sp}: " + ", ".join(f"{g} {x:.2f} m/s" for g, x in v.items()))
        for cat, m in morph.items():
            print(f"leg/body {cat}: target {m['target']:.3f}, text only {m['text_only']:.3f}, "
                  f"text+image {m['text_image']:.3f} ({'closer' if m['image_closer'] else 'NOT closer'} with the image)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
