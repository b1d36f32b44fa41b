"""The dataset builder and its commands (DESIGN.md §5): ``kirin data build / stats / check``.

A dataset folder holds ``dataset.json`` (format, version, the settings that define it), ``clips/<id>.npz`` (motion
clips) with a ``clips/<id>.json`` side file each, ``index.jsonl`` (one JSON object per clip: id, split, captions (6),
category, source, licence, behaviours, gaits, segments with measured turn/speed, frames, fps, seconds, file, images)
and ``stats.npz`` (:class:`kirin_core.motion.features.FeatureStats` over the train split only). With ``--mirror``
(the default; ``--no-mirror`` turns it off) each training clip also has its mirror image ``<id>-m`` (``mirror_of``
in its entry), so left and right turns, leads and sides are balanced; test clips are not mirrored.

Clip i is a pure function of (seed, i, clip count): its category (the 23 categories of the paper's data, dealt out
evenly), shape preset, program and seed; so a stopped build resumes where it stopped (clips whose files exist are
kept), and a folder built with other settings is refused. Splits: per category the first ``test_fraction`` of its
clips (at least one when the category has two or more) form the test split, never trained on (nor used for stats).

Extra clip sources (Quaternius retargets, reconstructed video…) plug in through :data:`SOURCES` (name →
``"module:function"``) or the ``extra_sources`` argument of :func:`build`: a source is a callable taking the seed and
yielding ``(MotionClip, meta)`` pairs, the clip carrying its six captions and category; ``meta`` may add index fields
(e.g. ``{"images": ["images/cow_03.png"], "behaviours": ["eat"]}``). Their clips get ids ``<source>-<k>``.
"""
from __future__ import annotations

import hashlib
import importlib
import json
import os
from collections import Counter
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from ..errors import KirinError
from ..fileio import atomic_path
from ..motion.clip import MotionClip, load_clip
from ..motion.features import FEATURE_DIM, FeatureStats, encode, load_stats

FORMAT_NAME = "kirin-dataset"
FORMAT_VERSION = 1
GENERATOR = "kirin-synth-10"  # 10: the pushed-off heel eases out after lift-off, the body lowered only where a leg needs it (not held low through a gait); 9: the scratching hind paw stays up for the whole bout (it eased back to the floor from the raise on); 8: the wag swings a hanging tail sideways (about the axis square to it) and 1.2x wider; 7: a turn takes its own time within the segment (turn_start, turn_seconds); 6: the scratch brings the hind paw up to the neck; 3: captions also say "runs"/"jogs" (captions._PLAIN); 4: "leaps", run-ups
CATEGORIES = ("deer", "fox", "horse", "boar", "moose", "bear", "cow", "wolf", "rabbit", "panther", "leopard",
              "elephant", "tiger", "racoon", "cougar", "goat", "pig", "sheep", "hippo", "rhino", "zebra", "cat", "dog")
ClipSource = Callable[[int], Iterable[tuple[MotionClip, dict]]]
# Registered extra sources: name → "module:function" (imported only when asked for with --source NAME).
SOURCES: dict[str, str] = {"quaternius": "kirin_core.data.quaternius_clips:dataset_clips"}

_MODEL = None
_RESTS: dict[str, tuple[np.ndarray, np.ndarray]] = {}


def _rest_for(category: str) -> tuple[np.ndarray, np.ndarray]:
    global _MODEL
    if category not in _RESTS:
        if _MODEL is None:
            from ..body.model import load_default_model
            _MODEL = load_default_model()
        beta = _MODEL.preset(category)
        _RESTS[category] = (_MODEL.rest_joints(beta), beta)
    return _RESTS[category]


# ---- what clip i is -----------------------------------------------------------------------------------------
def clip_plan(seed: int, i: int, n: int, test_fraction: float) -> dict:
    perm = np.random.default_rng([seed, 7]).permutation(len(CATEGORIES))
    cat = CATEGORIES[int(perm[i % len(CATEGORIES)])]
    rank = i // len(CATEGORIES)
    n_cat = len(range(i % len(CATEGORIES), n, len(CATEGORIES)))
    k_test = 0 if n_cat < 2 else max(1, int(round(test_fraction * n_cat)))
    return {"id": f"synth-{i:06d}", "index": i, "category": cat, "split": "test" if rank < k_test else "train"}


def feature_moments(features: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """(frames, mean, sum of squared deviations) of a (T, D) feature block, for :func:`combine_moments`."""
    m = features.mean(0)
    d = features - m
    return features.shape[0], m, (d * d).sum(0)


def combine_moments(acc, part):
    """Two blocks' :func:`feature_moments` merged (Chan et al.'s parallel update); ``acc`` None starts a sum."""
    if acc is None:
        return part
    n1, m1, s1 = acc
    n2, m2, s2 = part
    n = n1 + n2
    delta = m2 - m1
    return n, m1 + delta * (n2 / n), s1 + s2 + delta * delta * (n1 * n2 / n)


def write_json(path: Path, obj) -> None:
    """``obj`` as UTF-8 JSON at ``path``, written atomically."""
    with atomic_path(path, overwrite=True) as tmp:
        tmp.write_text(json.dumps(obj, ensure_ascii=False), encoding="utf-8")


def save_clip_entry(clip: MotionClip, meta: dict, clips_dir: Path) -> tuple[dict, tuple | None]:
    """Save a clip and its side file; return the index entry and (for train clips) feature moments."""
    clip.save(clips_dir / f"{meta['id']}.npz", overwrite=True)
    meta = dict(meta, file=f"clips/{meta['id']}.npz", frames=clip.num_frames, fps=clip.fps,
                seconds=round(clip.duration, 3), captions=list(clip.captions), category=clip.category,
                source=clip.source, licence=clip.licence)
    meta.setdefault("images", [])
    write_json(clips_dir / f"{meta['id']}.json", meta)
    return meta, (feature_moments(encode(clip)) if meta["split"] == "train" else None)


def make_clip(seed: int, i: int, n: int, test_fraction: float = 0.05) -> tuple[MotionClip, dict]:
    """Synthesise clip i of a dataset (captions included) and its index entry (without file fields)."""
    from .synth import sample_program
    plan = clip_plan(seed, i, n, test_fraction)
    rng = np.random.default_rng([seed, i, 1])
    return clip_from_program(sample_program(rng, plan["category"]), plan, rng)


def clip_from_program(program: list, plan: dict, rng: np.random.Generator) -> tuple[MotionClip, dict]:
    """Synthesise a program on the plan's category (its shape preset) with captions, and its index entry (``plan``:
    id, index, category, split; without file fields)."""
    from .captions import make_captions, measure
    from .synth import synthesize
    rest, beta = _rest_for(plan["category"])
    res = synthesize(program, rest, category=plan["category"], seed=int(rng.integers(2 ** 31)), beta=beta,
                     name=plan["id"])
    clip = res.clip
    clip.captions = make_captions(clip, res.segments, rng, species=plan["category"])
    meas = measure(clip, res.segments)
    meta = dict(plan, behaviours=[s["name"] for s in res.segments if s["kind"] == "behaviour"],
                gaits=sorted({s["name"] for s in res.segments if s["kind"] == "gait"}),
                segments=[{k: (round(v, 3) if isinstance(v, float) else v) for k, v in m.items()} for m in meas])
    for m, s in zip(meta["segments"], res.segments):
        if s.get("lead") and s["kind"] == "gait":
            m["lead"] = s["lead"]
    return clip, meta


_SIDE = {"left": "right", "right": "left"}
_MIRROR_NAME = {"look_left": "look_right", "look_right": "look_left"}


def mirror_entry(clip: MotionClip, meta: dict) -> tuple[MotionClip, dict]:
    """The left↔right mirror image of a clip and its index entry: captions with left/right (and clockwise) swapped,
    look_left ↔ look_right, leads and sides swapped, turns measured again on the mirrored motion. Id ``<id>-m``."""
    from ..motion.mirror import mirror
    from .captions import measure
    mclip = mirror(clip)
    mclip.name = f"{meta['id']}-m"
    segs = []
    for sg in meta.get("segments", []):
        d = dict(sg, name=_MIRROR_NAME.get(sg["name"], sg["name"]))
        if "lead" in d:
            d["lead"] = _SIDE.get(d["lead"], d["lead"])
        if "facts" in d:
            d["facts"] = {k: (_SIDE.get(v, v) if k in ("side", "first") else v) for k, v in d["facts"].items()}
        segs.append(d)
    meas = measure(mclip, segs) if segs else []
    for m, d in zip(meas, segs):
        if "lead" in d and d["kind"] == "gait":
            m["lead"] = d["lead"]
    out = dict(meta, id=f"{meta['id']}-m", mirror_of=meta["id"],
               behaviours=[_MIRROR_NAME.get(b, b) for b in meta.get("behaviours", [])],
               segments=[{k: (round(v, 3) if isinstance(v, float) else v) for k, v in m.items()} for m in meas])
    return mclip, out


def _job(args) -> list[tuple[dict, tuple | None]]:
    """Make clip i (and its mirror image for a training clip); only the files that are missing are written."""
    seed, i, n, tf, clips_dir, mirrored = args
    clips_dir = Path(clips_dir)
    have = lambda cid: (clips_dir / f"{cid}.npz").is_file() and (clips_dir / f"{cid}.json").is_file()  # noqa: E731
    clip, meta = make_clip(seed, i, n, tf)
    out = [] if have(meta["id"]) else [save_clip_entry(clip, meta, clips_dir)]
    if mirrored and meta["split"] == "train" and not have(f"{meta['id']}-m"):
        out.append(save_clip_entry(*mirror_entry(clip, meta), clips_dir))
    return out


# ---- build ----------------------------------------------------------------------------------------------------
def _config(seed: int, clips: int, test_fraction: float, sources: list[str], mirror: bool = True) -> dict:
    return {"format": FORMAT_NAME, "version": FORMAT_VERSION, "generator": GENERATOR, "seed": int(seed),
            "clips": int(clips), "test_fraction": float(test_fraction), "sources": sorted(sources), "fps": 20.0,
            "mirror": bool(mirror)}


def _load_source(name: str) -> ClipSource:
    if name not in SOURCES:
        raise KirinError(f"Unknown clip source {name!r}; known sources: {', '.join(SOURCES)}.")
    module, func = SOURCES[name].split(":")
    try:
        return getattr(importlib.import_module(module), func)
    except (ImportError, AttributeError):
        raise KirinError(f"The clip source {name!r} ({SOURCES[name]}) is not available in this Kirin.") from None


def open_dataset_folder(out: Path, config: dict, match: tuple[str, ...] | None = None) -> Path:
    """The clips folder of a dataset being written to ``out``, made with ``dataset.json`` = ``config`` when new.

    A folder that already holds this dataset (the same config, or the same ``match`` keys of it) is resumed; one that
    holds another dataset, anything else, or a file in its place is refused with one sentence."""
    cfg_path = out / "dataset.json"
    if out.exists() and not out.is_dir():
        raise KirinError(f"{out} exists and is not a folder.")
    if cfg_path.is_file():
        try:
            old = json.loads(cfg_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            old = None
        same = isinstance(old, dict) and (old == config if match is None
                                          else all(old.get(k) == config.get(k) for k in match))
        if not same:
            desc = ("unreadable settings" if not isinstance(old, dict) else
                    f"seed {old.get('seed')}, {old.get('clips')} clips" if "seed" in old else
                    f"made by {old.get('generator')}")
            raise KirinError(f"{out} already holds a different dataset ({desc}); choose another folder or the same "
                             f"settings to resume it.")
    elif out.is_dir() and any(out.iterdir()):
        raise KirinError(f"{out} is not empty and holds no Kirin dataset; choose an empty or new folder.")
    clips_dir = out / "clips"
    clips_dir.mkdir(parents=True, exist_ok=True)
    if not cfg_path.is_file():
        write_json(cfg_path, config)
    return clips_dir


def split_for(clip_id: str, test_fraction: float) -> str:
    """"train" or "test" for a clip id, by its hash: stable across runs, machines and resumed builds."""
    h = int(hashlib.sha1(clip_id.encode()).hexdigest()[:8], 16) / 0xFFFFFFFF
    return "test" if h < test_fraction else "train"


def build(out: str | os.PathLike, clips: int, seed: int = 0, workers: int = 1, test_fraction: float = 0.05,
          sources: list[str] | None = None, extra_sources: dict[str, ClipSource] | None = None,
          progress: bool = True, mirror: bool = True) -> dict:
    """Build (or resume) a dataset folder; returns a summary dict.

    ``mirror``: every training clip also gets its left↔right mirror image (``<id>-m``, captions with left/right
    swapped, :func:`mirror_entry`), so turns and sides are balanced in what is trained on; test clips are never
    mirrored (the test split stays the held-out originals). ``N`` counts the original clips."""
    out = Path(out)
    if int(clips) < 1:
        raise KirinError(f"A dataset needs at least one clip; {clips} were asked for.")
    if not 0.0 <= test_fraction < 1.0:
        raise KirinError(f"The test fraction {test_fraction} must be in [0, 1).")
    sources = list(sources or [])
    extra = {name: _load_source(name) for name in sources}
    extra.update(extra_sources or {})
    config = _config(seed, clips, test_fraction, list(extra), mirror)
    clips_dir = open_dataset_folder(out, config)

    def done(cid: str) -> bool:
        return (clips_dir / f"{cid}.npz").is_file() and (clips_dir / f"{cid}.json").is_file()

    def clip_done(i: int) -> bool:
        cid = f"synth-{i:06d}"
        if not done(cid):
            return False
        if mirror and not done(f"{cid}-m"):
            return clip_plan(seed, i, clips, test_fraction)["split"] != "train"
        return True

    pending = [i for i in range(clips) if not clip_done(i)]
    acc = None
    fresh: set[str] = set()
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=clips, initial=clips - len(pending), desc="clips", unit="clip", dynamic_ncols=True)
    jobs = [(seed, i, clips, test_fraction, str(clips_dir), mirror) for i in pending]
    if workers > 1 and len(jobs) > 1:
        import multiprocessing as mp
        ctx = mp.get_context("fork") if hasattr(os, "fork") else mp.get_context()
        with ctx.Pool(workers) as pool:
            for made in pool.imap_unordered(_job, jobs, chunksize=4):
                for meta, mom in made:
                    fresh.add(meta["id"])
                    acc = combine_moments(acc, mom) if mom is not None else acc
                if bar:
                    bar.update(1)
    else:
        for j in jobs:
            for meta, mom in _job(j):
                fresh.add(meta["id"])
                acc = combine_moments(acc, mom) if mom is not None else acc
            if bar:
                bar.update(1)
    if bar:
        bar.close()
    for name, source in extra.items():
        for k, (clip, extra_meta) in enumerate(source(seed)):
            cid = f"{name}-{k:06d}"
            if done(cid):
                continue
            meta = {"id": cid, "category": clip.category, "split": split_for(cid, test_fraction),
                    "behaviours": [], "gaits": [], "segments": []}
            meta.update(extra_meta or {})
            made = [(clip, meta)]
            if mirror and meta["split"] == "train" and not done(f"{cid}-m"):
                made.append(mirror_entry(clip, meta))
            for c, mt in made:
                mt, mom = save_clip_entry(c, mt, clips_dir)
                fresh.add(mt["id"])
                acc = combine_moments(acc, mom) if mom is not None else acc

    entries = [json.loads(f.read_text(encoding="utf-8")) for f in sorted(clips_dir.glob("*.json"))]
    n = write_index_and_stats(out, entries, acc, counted=fresh)
    originals = [e for e in entries if "mirror_of" not in e]
    return {"clips": len(originals), "entries": len(entries), "new": len(fresh),
            "mirrored": len(entries) - len(originals), "train": sum(e["split"] == "train" for e in originals),
            "test": sum(e["split"] == "test" for e in originals), "frames": int(n)}


def write_index_and_stats(out: Path, entries: list[dict], acc, counted: set[str] = frozenset()) -> int:
    """Write ``out/index.jsonl`` (``entries`` in order) and ``out/stats.npz`` over the training split: ``acc``
    holds the feature moments of the clips in ``counted``, the other training clips are read and added here.
    Returns the number of training frames."""
    for e in entries:
        if e["split"] == "train" and e["id"] not in counted:
            acc = combine_moments(acc, feature_moments(encode(load_clip(out / e["file"]))))
    with atomic_path(out / "index.jsonl", overwrite=True) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            for e in entries:
                fh.write(json.dumps(e, ensure_ascii=False) + "\n")
    if acc is None:
        raise KirinError("The dataset has no training clips, so no statistics can be computed; ask for more clips.")
    n, mean, m2 = acc
    FeatureStats(mean=mean, std=np.maximum(np.sqrt(m2 / n), 1e-2), count=int(n)).save(out / "stats.npz",
                                                                                    overwrite=True)
    return int(n)


def read_index(root: str | os.PathLike) -> list[dict]:
    root = Path(root)
    if root.is_file():
        raise KirinError(f"{root} is a file; give the dataset folder (the one holding index.jsonl).")
    if not root.is_dir():
        raise KirinError(f"The dataset folder {root} does not exist.")
    f = root / "index.jsonl"
    if not f.is_file():
        raise KirinError(f"{root} has no index.jsonl; build it with `kirin data build --out {root} --clips N`.")
    entries = []
    try:
        lines = f.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise KirinError(f"{f} cannot be read as UTF-8 text ({type(exc).__name__}).") from None
    for n, ln in enumerate(lines, 1):
        if not ln.strip():
            continue
        try:
            e = json.loads(ln)
        except ValueError as exc:
            raise KirinError(f"Line {n} of {f} is not valid JSON ({exc}).") from None
        if not isinstance(e, dict):
            raise KirinError(f"Line {n} of {f} is not a JSON object.")
        if not isinstance(e.get("file"), str) or not e["file"].strip():
            raise KirinError(f"Line {n} of {f} has no \"file\" (the clip's .npz path inside the dataset).")
        entries.append(e)
    return entries


# ---- stats ------------------------------------------------------------------------------------------------------
_LENGTHS = ((2, "<2 s"), (4, "2–4 s"), (6, "4–6 s"), (8, "6–8 s"), (1e9, "≥8 s"))


def dataset_stats(root: str | os.PathLike) -> dict:
    root = Path(root)
    from .mdm import is_mdm_layout, load_mdm_dataset
    if not (root / "index.jsonl").is_file() and is_mdm_layout(root):
        ds = load_mdm_dataset(root)
        return {"layout": "mdm", "splits": {k: len(v) for k, v in ds.splits.items()}, "motions": len(ds.motion_files),
                "captions": sum(len(v) for v in ds.texts.values())}
    entries = read_index(root)
    def length(e):
        return next(lbl for lim, lbl in _LENGTHS if e["seconds"] < lim)
    mirrored = sum("mirror_of" in e for e in entries)
    entries = [e for e in entries if "mirror_of" not in e]        # counts are of the original clips
    return {"layout": "kirin", "clips": len(entries), "mirrored": mirrored,
            "split": dict(Counter(e["split"] for e in entries)),
            "behaviour": dict(Counter(b for e in entries for b in e.get("behaviours", [])).most_common()),
            "gait": dict(Counter(g for e in entries for g in e.get("gaits", [])).most_common()),
            "category": dict(Counter(e["category"] for e in entries).most_common()),
            "length": {lbl: sum(length(e) == lbl for e in entries) for _, lbl in _LENGTHS},
            "source": dict(Counter(e.get("source", "") for e in entries)),
            "frames": int(sum(e["frames"] for e in entries)), "captions": int(sum(len(e["captions"]) for e in entries))}


# ---- check ------------------------------------------------------------------------------------------------------
def check_dataset(root: str | os.PathLike, limit: int | None = None) -> dict:
    """Footfall phase errors per gait, stance-foot skating, penetration and caption/turn agreement (also mirrored)."""
    from ..motion.mirror import mirror
    from .captions import measure, turns_agree
    from .motion_checks import clip_contacts, footfall_error, pair_phases, penetration, relative_phases, skating
    root = Path(root)
    entries = read_index(root)[: limit or None]
    foot: dict[str, list[float]] = {}
    pairs: dict[str, list[dict]] = {}
    skate: list[np.ndarray] = []
    pens = []
    agree = {"turning": 0, "agree": 0, "mirrored_agree": 0}
    for e in entries:
        clip = load_clip(root / e["file"])
        con, pos = clip_contacts(clip)
        pens.append(penetration(clip, pos))
        loco = np.zeros(clip.num_frames, dtype=bool)
        for s in e.get("segments", []):
            if s["kind"] != "gait":
                continue
            a, b = int(round(s["start"] * clip.fps)), int(round(s["end"] * clip.fps))
            loco[a:b] = True
            a2, b2 = a + int(0.5 * clip.fps), b - int(0.5 * clip.fps)       # away from transitions
            if b2 - a2 >= int(2.0 * clip.fps) and not s.get("backward"):
                ph = relative_phases(con, slice(a2, b2))
                if ph is not None:
                    err, _ = footfall_error(s["name"], ph)
                    foot.setdefault(s["name"], []).append(err)
                    pairs.setdefault(s["name"], []).append(pair_phases(ph))
        if loco.any():
            skate.append(skating(clip, con, pos, loco))
        if e.get("segments") and e.get("source", "procedural") == "procedural":
            meas = measure(clip, e["segments"])
            ok = turns_agree(e["captions"], meas)
            if ok is not None:
                agree["turning"] += 1
                agree["agree"] += bool(ok)
                mc = mirror(clip.copy(captions=e["captions"]))
                agree["mirrored_agree"] += bool(turns_agree(mc.captions, measure(mc, e["segments"])))
    sk = np.concatenate(skate) if skate else np.zeros(0)
    return {
        "clips": len(entries),
        "footfall": {g: {"segments": len(v), "mean_error": float(np.mean(v)), "max_error": float(np.max(v)),
                         "diagonal_pair_diff": float(np.mean([p["diagonal"] for p in pairs[g]])),
                         "lateral_pair_diff": float(np.mean([p["lateral"] for p in pairs[g]]))}
                     for g, v in sorted(foot.items())},
        "skating_median_pct_bl_per_s": float(np.median(sk) * 100) if len(sk) else 0.0,
        "skating_p95_pct_bl_per_s": float(np.percentile(sk, 95) * 100) if len(sk) else 0.0,
        "penetration_max_pct_bl": float(np.max(pens) * 100) if pens else 0.0,
        "caption_turn_agreement": {**agree, "rate": agree["agree"] / max(agree["turning"], 1),
                                   "mirrored_rate": agree["mirrored_agree"] / max(agree["turning"], 1)},
        "targets": {"footfall_error": 0.05, "skating_pct_bl_per_s": 2.0, "penetration_pct_bl": 0.5},
    }


# ---- CLI --------------------------------------------------------------------------------------------------------
def cli_build(args) -> int:
    if not 1 <= args.workers <= 256:
        raise KirinError(f"--workers must be from 1 to 256; got {args.workers}.")
    summary = build(args.out, args.clips, seed=args.seed, workers=args.workers, sources=args.source or [],
                    mirror=getattr(args, "mirror", True))
    print(f"{args.out}: {summary['clips']} clips ({summary['train']} train, {summary['test']} test) and "
          f"{summary['mirrored']} mirrored training copies, {summary['new']} files new; stats over "
          f"{summary['frames']} training frames.")
    return 0


def cli_stats(args) -> int:
    st = dataset_stats(args.dir)
    if getattr(args, "json", False):
        print(json.dumps(st, indent=1, ensure_ascii=False))
        return 0
    for key, val in st.items():
        if isinstance(val, dict):
            print(f"{key}:")
            for k, v in val.items():
                print(f"  {k:<20} {v}")
        else:
            print(f"{key}: {val}")
    return 0


def cli_check(args) -> int:
    if args.limit is not None and args.limit < 1:
        raise KirinError(f"--limit must be a number of clips, 1 or more; got {args.limit} (leave it out to check "
                         f"every clip).")
    rep = check_dataset(args.dir, limit=args.limit)
    if args.json:
        print(json.dumps(rep, indent=1))
        return 0
    print(f"{rep['clips']} clips")
    print("footfall phase error per gait (cycles; target < 0.05):")
    for g, v in rep["footfall"].items():
        print(f"  {g:<18} n={v['segments']:<5} mean {v['mean_error']:.3f}  max {v['max_error']:.3f}  "
              f"diagonal pairs {v['diagonal_pair_diff']:.3f}  lateral pairs {v['lateral_pair_diff']:.3f}")
    print(f"stance-foot skating: median {rep['skating_median_pct_bl_per_s']:.3f} % body length/s "
          f"(p95 {rep['skating_p95_pct_bl_per_s']:.3f}; target < 2)")
    print(f"penetration: max {rep['penetration_max_pct_bl']:.3f} % body length (target ≤ 0.5)")
    a = rep["caption_turn_agreement"]
    print(f"caption/turn agreement: {a['agree']}/{a['turning']} turning clips ({a['rate']:.1%}), mirrored "
          f"{a['mirrored_rate']:.1%}")
    return 0
