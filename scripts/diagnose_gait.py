"""Does the denoiser generate a gait? Three measurements behind the MODEL_CARD's "why it skates" paragraph.

1. Paw swing from noise: the std over time of the front-left paw's fore–aft position relative to the root (heading
   frame, body lengths) for a few locomotion prompts, against the held-out data.
2. One-step denoising of a noised held-out clip at t = 500…900: correlation and amplitude ratio of the paws'
   fore–aft cycle in x̂0 against the truth (can the network see a gait at that noise level?).
3. Sampling started from a held-out trot noised to t ≈ 714, guided (g = 1.5) and unguided: the paw-cycle amplitude
   of x̂0 relative to the truth along the reverse process.
A model with the gait clock gets the sampler's clock in 1 and the clip's own clock in 2 and 3.

    .venv/bin/python scripts/diagnose_gait.py [--model models/kirin_denoiser.onnx] [--dataset .cache/ds_main]
"""
from __future__ import annotations

import argparse

import numpy as np

from kirin_core.data.dataset import read_index
from kirin_core.diffusion.gaussian import guide, make_schedule
from kirin_core.diffusion.generate import Generator
from kirin_core.diffusion.sampler import clock_feed, guided_batch
from kirin_core.motion.generated import generated_clip
from kirin_core.motion.clip import load_clip
from kirin_core.motion.features import SLICES, encode
from kirin_core.motion.gait_phase import phase_clock

PAWS = [9, 13, 19, 23]        # LFoot, RFoot, LFootBack, RFootBack in the joint-position block (root excluded)
PROMPTS = ["A horse walks forward.", "A cow walks slowly forward.", "A dog trots forward.", "A fox trots forward.",
           "A deer gallops forward."]


def paw_y(features: np.ndarray) -> np.ndarray:
    return features[:, SLICES["joint_positions"]].reshape(len(features), -1, 3)[:, PAWS, 1]


def swing(clip) -> float:
    return float(paw_y(encode(clip))[:, 0].std() / clip.body_length())


def true_clock(den, f: np.ndarray) -> dict:
    """The clip's own gait clock (both rows) for a model with the clock input; nothing for one without."""
    if not getattr(den, "takes_phase", False):
        return {}
    ph = phase_clock(f[:, SLICES["foot_contacts"]][:, 0] > 0.5, 20.0)
    return clock_feed(ph[None], (~np.isnan(ph))[None])


def true_flight(den, f: np.ndarray) -> dict:
    """The clip's own flight clock (both rows) for a model with the flight input; nothing for one without."""
    if not getattr(den, "takes_flight", False):
        return {}
    from kirin_core.motion.events import feature_apexes, flight_signal
    sig = flight_signal(feature_apexes(f), len(f))[None]
    return {"flight": np.concatenate([sig, sig]), "flight_flag": np.ones((2, len(f)), np.float32)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default=None)
    ap.add_argument("--dataset", default=".cache/ds_main")
    args = ap.parse_args()
    gen = Generator(args.model, threads=1)
    den = gen.denoiser
    test = [e for e in read_index(args.dataset) if e["split"] == "test" and not e["behaviours"]]
    gt = [swing(load_clip(f"{args.dataset}/{e['file']}")) for e in test[:20]]
    print(f"1. paw swing (bl): held-out locomotion median {np.median(gt):.3f}")
    for p in PROMPTS:
        f = gen.features(gen.conditions(p, None, say=lambda m: None), 4.0, seed=1, variations=4)
        print(f"   {p:32s} " + " ".join(f"{swing(generated_clip(x, lock=False)):.3f}" for x in f))

    sched = make_schedule(1000)
    print("2. one-step x̂0 from a noised held-out clip (12 clips): t, paw-cycle correlation, amplitude ratio")
    for t in (500, 600, 700, 800, 900):
        vals = []
        for e in test[:12]:
            f = encode(load_clip(f"{args.dataset}/{e['file']}"))[:80]
            x0 = den.stats.normalise(f)
            cond = gen.conditions(e["captions"][0], None, say=lambda m: None)
            base = dict(guided_batch(cond, 1), **true_clock(den, f), **true_flight(den, f))
            xt = sched.q_sample(x0[None], np.array([t]), np.random.default_rng(t).standard_normal((1,) + x0.shape))
            feed = dict(base, x_t=np.concatenate([xt, xt]), t=np.array([t, t], np.float32),
                        frame_mask=np.ones((2, len(f)), np.float32))
            a = paw_y(f) - paw_y(f).mean(0)
            b = paw_y(den.stats.denormalise(np.asarray(den(feed), np.float64)[0]))
            b = b - b.mean(0)
            vals.append(((a * b).sum() / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-9),
                         np.linalg.norm(b) / (np.linalg.norm(a) + 1e-9)))
        print(f"   t={t}: {np.mean(vals, 0)[0]:.2f} {np.mean(vals, 0)[1]:.2f}")

    e = next(e for e in test if e["gaits"] == ["trot"])
    f = encode(load_clip(f"{args.dataset}/{e['file']}"))[:80]
    x0 = den.stats.normalise(f)
    ref = np.linalg.norm(paw_y(f) - paw_y(f).mean(0))
    base = dict(guided_batch(gen.conditions(e["captions"][0], None, say=lambda m: None), 1), **true_clock(den, f),
                **true_flight(den, f))
    sched = make_schedule(1000, 50)
    print(f"3. sampling from the noised truth ({e['captions'][0]!r}) at t = {sched.timestep_map[35]}: "
          "paw-cycle amplitude of x̂0 / truth, every 5th step")
    for g in (1.5, 0.0):
        rng = np.random.default_rng(0)
        x = (np.sqrt(sched.alphas_cumprod[35]) * x0[None]
             + np.sqrt(1 - sched.alphas_cumprod[35]) * rng.standard_normal((1,) + x0.shape))
        line = []
        for i in range(35, -1, -1):
            tt = np.full((2,), sched.timestep_map[i], np.float32)
            out = np.asarray(den(dict(base, x_t=np.concatenate([x, x]), t=tt,
                                      frame_mask=np.ones((2, len(f)), np.float32))), np.float64)
            xh = guide(out[:1], out[1:], g)
            y = paw_y(den.stats.denormalise(xh[0]))
            if i % 5 == 0:
                line.append(f"{sched.timestep_map[i]}:{np.linalg.norm(y - y.mean(0)) / ref:.2f}")
            x = sched.ddpm_step(xh, x, i, rng.standard_normal(x.shape))
        print(f"   g={g}: " + " ".join(line))


if __name__ == "__main__":
    main()
