"""``kirin eval motion``: the paper's Table 1 on the held-out test split, plus physical metrics and semantic probes.

Rows: Ground truth (test clips), Retrieval (the training clip whose caption is nearest to the test caption by the
mean-pooled MiniLM feature, cosine), Kirin text, Kirin image (the category's reference render), Kirin text+image.
One test caption per clip (seeded). Generation runs once (seed = clip index, the clip's own length, the shipped
ONNX denoiser and sampler); the repeats redraw R-precision pools, FID subsets (80 % of the row against the full
ground-truth set), diversity pairs and MModality pairs. Motion features are normalised with the dataset statistics
before the evaluator sees them; physical metrics use the decoded clips (ground truth: the clip files).
"""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from ..errors import KirinError
from . import metrics as M

ROWS = ("Ground truth", "Retrieval", "Kirin text", "Kirin image", "Kirin text+image")
SPECIES = ("dog", "horse", "cat")


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _split(td, i: int):
    a, b = int(td.offsets[i]), int(td.offsets[i + 1])
    return td.features[a:b].astype(np.float32)


def _caps(td, i: int) -> list[np.ndarray]:
    c0, c1 = int(td.cap_offsets[i]), int(td.cap_offsets[i + 1])
    return [td.tokens[td.tok_offsets[c]:td.tok_offsets[c + 1]].astype(np.float32) for c in range(c0, c1)]


def get_evaluator(train, path: Path, seconds: float, retrain: bool = False):
    from .evaluator import Evaluator, train_evaluator
    if path.is_file() and not retrain:
        return Evaluator.load(path)
    _say(f"kirin: training the evaluator on {len(train)} training clips ({seconds:.0f} s) → {path}")
    motions = [_split(train, i) for i in range(len(train))]
    caps = [_caps(train, i) for i in range(len(train))]
    ev = train_evaluator(motions, caps, seconds=seconds, say=_say)
    ev.meta["dataset"] = str(train.root)
    ev.save(path)
    return ev


def _decode_gen(f: np.ndarray, lock: bool = True):
    """What ``kirin generate`` writes for these features (the generated skeleton, foot-locked unless ``lock``)."""
    from ..motion.generated import generated_clip
    return generated_clip(f, lock=lock)


def _item_conditions(test, i: int, caption: int) -> tuple[int, list]:
    """The test item's length (frames, clamped to 1–10 s) and its (row, Conditions) per Kirin mode; an item without
    a reference image has None in the image row (the image-only row cannot run without one)."""
    from ..diffusion.sampler import Conditions
    tok = _caps(test, i)[caption]
    zt, tm = tok[None], np.ones((1, len(tok)), np.float32)
    lst = test.img_lists[i]
    zi = test.img_feats[lst[0]] if len(lst) else None
    frames = int(np.clip(len(_split(test, i)), 20, 200))
    rows = [("Kirin text", Conditions(zt, tm, None)), ("Kirin image", Conditions(None, None, zi)),
            ("Kirin text+image", Conditions(zt, tm, zi))]
    return frames, [(row, cond if cond.mode != "none" else None) for row, cond in rows]


def generate_rows(gen, test, items, caption_idx, steps: int | None, say=_say) -> dict:
    """Denormalised generated features per Kirin row, one per test item."""
    out = {"Kirin text": [], "Kirin image": [], "Kirin text+image": []}
    t0 = time.time()
    for n, i in enumerate(items):
        frames, rows = _item_conditions(test, i, caption_idx[n])
        for row, cond in rows:
            cond = cond or rows[0][1]
            out[row].append(gen.denoiser.sample(cond, frames, seed=int(i), steps=steps)[0])
        if (n + 1) % 16 == 0:
            say(f"generated {n + 1}/{len(items)} test items × 3 modes ({time.time() - t0:.0f} s)")
    return out


def mm_groups(gen, test, items, caption_idx, k: int, steps: int | None) -> dict:
    out = {"Kirin text": [], "Kirin image": [], "Kirin text+image": []}
    for n, i in enumerate(items):
        frames, rows = _item_conditions(test, i, caption_idx[n])
        for row, cond in rows:
            if cond is not None:
                out[row].append(gen.denoiser.sample(cond, frames, seed=1000 + int(i), variations=k, steps=steps))
    return out


# ---- semantic probes ---------------------------------------------------------------------------------------------
def probe_prompts() -> dict[str, list[tuple[str, str, str]]]:
    """(prompt, species, expected) per probe."""
    p: dict[str, list] = {"turn": [], "speed": [], "sit": [], "lie": [], "jump": [], "back_up": []}
    for sp in SPECIES:
        for side in ("left", "right"):
            p["turn"].append((f"The {sp} walks on for a while and then turns towards its {side}.", sp, side))
        for gait in ("walking", "trotting", "galloping"):
            p["speed"].append((f"Here a {sp} is {gait} straight on.", sp, gait))
        p["sit"].append((f"The {sp} stands quietly and then sits down on its haunches.", sp, "sit"))
        p["lie"].append((f"The {sp} stands quietly and then lies down to rest.", sp, "lie"))
        p["jump"].append((f"The {sp} takes a run and jumps forward over something.", sp, "jump"))
        p["back_up"].append((f"The {sp} stops and slowly backs up a few steps.", sp, "back"))
    return p


def run_probes(gen, k: int, steps: int | None, training_captions: set[str], seconds: float = 4.0) -> dict:
    from ..diffusion.sampler import Conditions
    from ..motion.features import SLICES
    from ..data.motion_checks import heading
    from ..motion.events import FLIGHT_LIFT, FLIGHT_RISE
    prompts = probe_prompts()
    verbatim = sorted({pr for lst in prompts.values() for pr, _, _ in lst
                       if pr.lower().strip() in training_captions})
    frames = int(seconds * 20)

    def sample(prompt, seed):
        toks, _ = gen.text_enc.encode_with_truncation([prompt])
        t = toks[0]
        return gen.denoiser.sample(Conditions(t[None], np.ones((1, len(t)), np.float32), None), frames, seed=seed,
                                   variations=k, steps=steps)

    res: dict = {"k": k, "seconds": seconds, "verbatim_in_training": verbatim}
    ok = n = 0
    for pr, sp, side in prompts["turn"]:
        f = sample(pr, 1)
        clips = [_decode_gen(x) for x in f]
        turn = np.array([np.degrees(heading(c)[-1] - heading(c)[0]) for c in clips])
        ok += int(np.sum(np.sign(turn) == (1 if side == "left" else -1)))
        n += len(turn)
    res["turn_direction"] = ok / n
    ok = n = 0
    speeds = {}
    for sp in SPECIES:
        v = {}
        for pr, s2, gait in prompts["speed"]:
            if s2 != sp:
                continue
            f = sample(pr, 2)
            v[gait] = -f[:, :, SLICES["root_velocity"]][..., 1].mean(1)
        ok += int(np.sum((v["walking"] < v["trotting"]) & (v["trotting"] < v["galloping"])))
        n += k
        speeds[sp] = {g: float(np.mean(x)) for g, x in v.items()}
    res["speed_order"] = ok / n
    res["forward_speed_m_s"] = speeds
    for name in ("sit", "lie", "jump", "back_up"):
        ok = n = 0
        vals = []
        for pr, sp, _ in prompts[name]:
            f = sample(pr, 3)
            for x in f:
                val, good = probe_value(name, _decode_gen(x), x)
                vals.append(val)
                ok += int(good)
                n += 1
        res[name] = ok / n
        res[name + "_values"] = [round(v, 3) for v in vals]
    res["criteria"] = {"turn": "sign of the total heading change", "speed": "mean forward root speed, per sample "
                       "triple walk<trot<gallop", "sit": "lowest pelvis height < 0.8× the clip's first-0.5-s "
                       "pelvis height", "lie": "same < 0.7×", "jump": f"a flight: some frame with the pelvis > "
                       f"{FLIGHT_RISE} body length above the clip's median and all four paws > {FLIGHT_LIFT} above "
                       "theirs",
                       "back_up": "some 1-s window with forward speed < −0.05 m/s"}
    return res


def probe_value(name: str, clip, features: np.ndarray | None = None) -> tuple[float, bool]:
    """The probe measure of one clip and whether it passes (the criteria in :func:`run_probes`)."""
    from ..motion.features import SLICES, encode
    # self-referenced heights: the generated skeleton's rest root height does not always match the generated root
    # heights (see the penetration column), so compare with the clip's own standing pelvis height
    h = clip.root_positions()[:, 2]
    if name in ("sit", "lie"):
        stand = float(np.median(h[:10]))
        val = float(np.min(h) / stand) if stand > 1e-6 else 1.0
        return val, val < (0.8 if name == "sit" else 0.7)
    if name == "jump":
        # a jump has a flight (:func:`kirin_core.motion.events.flight_frames`; the peak height alone passed 42 % of
        # the training clips that only sit down: they start higher than their median)
        from ..motion.events import flight_frames
        from ..motion.features import FOOT_INDICES
        rise, flight = flight_frames(h, clip.joint_positions()[:, FOOT_INDICES, 2], clip.body_length())
        return float(rise.max()), bool(np.any(flight))
    x = encode(clip) if features is None else features
    fwd = -x[:, SLICES["root_velocity"]][:, 1]
    val = float(np.min(np.convolve(fwd, np.ones(20) / 20, mode="valid"))) if len(fwd) >= 20 else float(fwd.mean())
    return val, val < -0.05


def gt_probe_rates(root: Path, entries: list[dict]) -> dict:
    """How often the probe criteria pass on held-out ground-truth clips that contain the behaviour (whole clip)."""
    from ..motion.clip import load_clip
    want = {"sit": ("sit",), "lie": ("lie_down",), "jump": ("jump_forward", "jump_over", "jump_up")}
    out = {}
    for name, behs in want.items():
        es = [e for e in entries if any(b in e.get("behaviours", []) for b in behs)]
        ok = [probe_value(name, load_clip(root / e["file"]))[1] for e in es]
        out[name] = {"clips": len(es), "pass": float(np.mean(ok)) if ok else None}
    es = [e for e in entries if any(sg.get("backward") for sg in e.get("segments", []))]
    ok = [probe_value("back_up", load_clip(root / e["file"]))[1] for e in es]
    out["back_up"] = {"clips": len(es), "pass": float(np.mean(ok)) if ok else None}
    return out


# ---- the table ---------------------------------------------------------------------------------------------------
def evaluate(dataset: str = ".cache/ds_main", model: str | None = None, evaluator: str | None = None,
             out: str = ".cache/eval", quick: bool = False, repeats: int | None = None, n_test: int | None = None,
             mm_texts: int | None = None, mm_k: int | None = None, steps: int | None = None,
             train_seconds: float | None = None, probe_k: int | None = None, retrain: bool = False,
             threads: int | None = None) -> dict:
    from ..diffusion.training_data import TrainingData
    from ..diffusion.generate import Generator
    from ..data.dataset import read_index
    from ..motion.clip import load_clip
    t_start = time.time()
    root = Path(dataset)
    if quick:
        repeats, n_test = repeats or 3, n_test or 16
        mm_texts, mm_k, steps = mm_texts or 2, mm_k or 3, steps or 10
        train_seconds, probe_k = train_seconds or 15.0, probe_k or 1
    repeats, mm_texts, mm_k = repeats or 10, mm_texts if mm_texts is not None else 16, mm_k or 10
    train_seconds, probe_k = train_seconds or 180.0, probe_k or 4
    outdir = Path(out)
    outdir.mkdir(parents=True, exist_ok=True)
    ev_path = Path(evaluator) if evaluator else (outdir / ("evaluator_quick.pt" if quick else "evaluator.pt"))
    if quick and not evaluator and not ev_path.is_file() and (Path(".cache/eval/evaluator.pt")).is_file():
        ev_path = Path(".cache/eval/evaluator.pt")
    _say("kirin: loading the training and test splits (cached features)")
    train = TrainingData(root, "onnx", split="train", progress=False)
    test = TrainingData(root, "onnx", split="test", progress=False)
    ev = get_evaluator(train, ev_path, train_seconds, retrain)
    gen = Generator(model, threads)
    stats = train.stats

    rng = np.random.default_rng(0)
    n_all = len(test)
    items = np.arange(n_all) if not n_test or n_test >= n_all else np.sort(rng.choice(n_all, n_test, replace=False))
    caption_idx = [int(rng.integers(0, len(_caps(test, i)))) for i in items]
    text_tok = [_caps(test, i)[c] for i, c in zip(items, caption_idx)]
    text_emb = ev.text(text_tok)

    # retrieval baseline: nearest training caption by mean-pooled MiniLM feature (cosine)
    tr_pooled, tr_owner = [], []
    for j in range(len(train)):
        for c in _caps(train, j):
            tr_pooled.append(c.mean(0))
            tr_owner.append(j)
    tr_pooled = np.stack(tr_pooled)
    tr_pooled /= np.linalg.norm(tr_pooled, axis=1, keepdims=True) + 1e-9
    q = np.stack([t.mean(0) for t in text_tok])
    q /= np.linalg.norm(q, axis=1, keepdims=True) + 1e-9
    retrieved = [tr_owner[int(np.argmax(tr_pooled @ v))] for v in q]

    feats = {"Ground truth": [_split(test, i) for i in items], "Retrieval": [_split(train, j) for j in retrieved]}
    _say(f"kirin: generating {len(items)} test items × 3 modes ({steps or gen.denoiser.meta['schedule']['sample_steps']}"
         f" steps each)")
    gen_feats = generate_rows(gen, test, items, caption_idx, steps)
    for row, fs in gen_feats.items():
        feats[row] = [stats.normalise(f).astype(np.float32) for f in fs]
    emb = {row: ev.motion(fs) for row, fs in feats.items()}

    mm_items = items[:mm_texts]
    _say(f"kirin: MModality: {len(mm_items)} texts × {mm_k} samples × 3 modes")
    mm = mm_groups(gen, test, mm_items, caption_idx[:mm_texts], mm_k, steps) if mm_texts and mm_k > 1 else {}
    mm_emb = {row: [ev.motion([stats.normalise(x).astype(np.float32) for x in g]) for g in gs]
              for row, gs in mm.items()}

    # physical metrics
    test_entries = test.entries
    loco = np.array([not test_entries[i].get("behaviours") for i in items])
    clips = {"Ground truth": [load_clip(root / test_entries[i]["file"]) for i in items],
             "Retrieval": [load_clip(root / train.entries[j]["file"]) for j in retrieved]}
    raw = {}
    for row, fs in gen_feats.items():
        raw[row] = [_decode_gen(f, lock=False) for f in fs]
        clips[row] = [_decode_gen(f) for f in fs]

    gt = emb["Ground truth"]
    rows = {}
    for row in ROWS:
        e = emb[row]
        r1, r2, r3, fd, dv, mmod = [], [], [], [], [], []
        for r in range(repeats):
            g = np.random.default_rng(100 + r)
            rp = M.r_precision(e, text_emb, g, pool=32)
            r1.append(rp[0]); r2.append(rp[1]); r3.append(rp[2])
            sub = g.choice(len(e), max(2, int(0.8 * len(e))), replace=False)
            fd.append(M.fid(e[sub], gt))
            dv.append(M.diversity(e, g, 300))
            if row in mm_emb:
                mmod.append(M.mmodality(mm_emb[row], g, 10))
        phys = M.physical_summary(clips[row])
        phys_loco = M.physical_summary([c for c, lo in zip(clips[row], loco) if lo]) if loco.any() else {}
        rows[row] = {"R1": M.mean_ci(r1), "R2": M.mean_ci(r2), "R3": M.mean_ci(r3), "FID": M.mean_ci(fd),
                     "MM-Dist": (M.mm_dist(e, text_emb), 0.0), "Diversity": M.mean_ci(dv),
                     "MModality": M.mean_ci(mmod) if mmod else None, **phys,
                     "skating_loco": phys_loco.get("skating")}
        if row in raw:      # the network's own output, before foot locking
            pr = M.physical_summary(raw[row])
            pr_loco = M.physical_summary([c for c, lo in zip(raw[row], loco) if lo]) if loco.any() else {}
            rows[row]["unlocked"] = {"skating": pr["skating"], "skating_loco": pr_loco.get("skating"),
                                     "penetration": pr["penetration"], "jitter": pr["jitter"]}
    probes = run_probes(gen, probe_k, steps, {c.lower().strip() for e in read_index(root) for c in e.get("captions", [])})
    probes["criteria_on_ground_truth"] = gt_probe_rates(root, test.entries)
    gt_r3 = rows["Ground truth"]["R3"][0]
    claims = {
        "Kirin text+image beats Retrieval on FID": rows["Kirin text+image"]["FID"][0] < rows["Retrieval"]["FID"][0],
        "Kirin text+image beats Retrieval on MM-Dist":
            rows["Kirin text+image"]["MM-Dist"][0] < rows["Retrieval"]["MM-Dist"][0],
        "Kirin text beats Retrieval on FID": rows["Kirin text"]["FID"][0] < rows["Retrieval"]["FID"][0],
        "Kirin text beats Retrieval on MM-Dist": rows["Kirin text"]["MM-Dist"][0] < rows["Retrieval"]["MM-Dist"][0],
        "text+image beats text-only on FID": rows["Kirin text+image"]["FID"][0] < rows["Kirin text"]["FID"][0],
        "R-Precision top-3 of text+image >= 80 % of ground truth": rows["Kirin text+image"]["R3"][0] >= 0.8 * gt_r3,
        "foot skating of generated locomotion <= 1.5x data":
            (rows["Kirin text+image"]["skating_loco"] or 0) <= 1.5 * (rows["Ground truth"]["skating_loco"] or 0),
        "bone-length variance 0 (generated rows; float64 rounding, < 1e-20)":
            all(rows[r]["bone_var"] < 1e-20 for r in ROWS[2:]),
    }
    result = {"rows": rows, "probes": probes, "claims": claims,
              "setup": {"dataset": str(root), "test_items": int(len(items)), "test_clips": int(n_all),
                        "repeats": repeats, "pool": 32, "mm_texts": int(len(mm_items)), "mm_k": mm_k,
                        "sample_steps": steps or gen.denoiser.meta["schedule"]["sample_steps"],
                        "guidance": gen.denoiser.meta.get("guidance"), "evaluator": str(ev_path),
                        "evaluator_meta": ev.meta, "quick": quick, "probe_k": probe_k,
                        "locomotion_items": int(loco.sum()), "seconds": round(time.time() - t_start, 1)}}
    md = to_markdown(result)
    (outdir / ("motion_eval_quick" if quick else "motion_eval")).with_suffix(".md").write_text(md, encoding="utf-8")
    (outdir / ("motion_eval_quick" if quick else "motion_eval")).with_suffix(".json").write_text(
        json.dumps(result, indent=1, default=float), encoding="utf-8")
    return result


def _fmt(v, digits=3) -> str:
    if v is None:
        return "—"
    if isinstance(v, (tuple, list)):
        m, c = v
        return f"{m:.{digits}f} ± {c:.{digits}f}" if c else f"{m:.{digits}f}"
    return f"{v:.{digits}g}" if abs(v) < 1e-3 and v != 0 else f"{v:.{digits}f}"


def to_markdown(res: dict) -> str:
    s = res["setup"]
    lines = [f"Test items {s['test_items']} of {s['test_clips']} held-out clips; {s['repeats']} repeats (mean ± 95 % CI); "
             f"R-Precision pools of {s['pool']}; MModality {s['mm_texts']} texts × {s['mm_k']} samples; "
             f"{s['sample_steps']} sampling steps, guidance {s['guidance']}; {s['seconds']:.0f} s.", "",
             "| Row | R@1 ↑ | R@2 ↑ | R@3 ↑ | FID ↓ | MM-Dist ↓ | Diversity → | MModality ↑ | Skating (all / loco) bl/s | "
             "Penetration bl | Jitter bl/s² | Bone-len var |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for row, r in res["rows"].items():
        lines.append(f"| {row} | {_fmt(r['R1'])} | {_fmt(r['R2'])} | {_fmt(r['R3'])} | {_fmt(r['FID'])} | "
                     f"{_fmt(r['MM-Dist'])} | {_fmt(r['Diversity'])} | {_fmt(r['MModality'])} | "
                     f"{r['skating']:.3f} / {_fmt(r['skating_loco'])} | {r['penetration']:.4f} | {r['jitter']:.2f} | "
                     f"{r['bone_var']:.1e} |")
    unlocked = [(row, r["unlocked"]) for row, r in res["rows"].items() if r.get("unlocked")]
    if unlocked:
        lines += ["", "Before foot locking (the network's output decoded on its skeleton; the table shows what "
                  "`kirin generate` writes): " + "; ".join(
                      f"{row} skating {u['skating']:.3f} / {_fmt(u['skating_loco'])}, penetration "
                      f"{u['penetration']:.4f}, jitter {u['jitter']:.2f}" for row, u in unlocked) + "."]
    p = res["probes"]
    lines += ["", f"Semantic probes ({p['k']} samples per prompt, text only, prompts not verbatim in training captions: "
              f"{'yes' if not p['verbatim_in_training'] else 'NO: ' + str(p['verbatim_in_training'])}): "
              f"turn direction {p['turn_direction']:.0%}, speed order walk<trot<gallop {p['speed_order']:.0%}, "
              f"sit {p['sit']:.0%}, lie down {p['lie']:.0%}, jump {p['jump']:.0%}, back up {p['back_up']:.0%}.", "",
              "Claims: " + "; ".join(f"{k}: {'holds' if v else 'FAILS'}" for k, v in res["claims"].items()) + "."]
    return "\n".join(lines) + "\n"


def cli_eval_motion(args) -> int:
    res = evaluate(dataset=args.dataset, model=args.model, evaluator=args.evaluator, out=args.out, quick=args.quick,
                   repeats=args.repeats, n_test=args.n_test, mm_texts=args.mm_texts, mm_k=args.mm_k, steps=args.steps,
                   train_seconds=args.train_seconds, probe_k=args.probe_k, retrain=args.retrain)
    if args.json:
        print(json.dumps(res, indent=1, default=float))
    else:
        print(to_markdown(res))
    return 0


__all__ = ["cli_eval_motion", "evaluate", "probe_prompts", "run_probes", "to_markdown"]
