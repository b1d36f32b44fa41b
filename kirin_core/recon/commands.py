"""``kirin recon`` (one video folder → clip) and ``kirin recon-dataset`` (many → a training dataset).

``recon-dataset --videos LIST --captions FILE --out DATASET``: LIST is a text file of video folders (one per line,
relative to the list's folder unless absolute; ``#`` comments); FILE holds captions per video name (the folder's
meta.json ``name``, else the folder name) as a JSON object ``{"name": ["caption", …]}`` or JSON lines
``{"name": …, "captions": […]}``; a video without captions there uses its meta.json captions. The output is the
dataset layout of :mod:`kirin_core.data.dataset` (``dataset.json``, ``clips/<id>.npz`` + ``.json``, ``index.jsonl``,
``stats.npz`` over the train split), ids ``recon-<name>``, split by a hash of the id (5 % test). It resumes: videos
whose clip exists are kept; a video that fails is reported (``failures.json`` and stderr) and skipped.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from ..errors import KirinError

GENERATOR = "kirin-recon-1"


def _model(path):
    if path:
        from ..body.model import load_body_model
        from ..body.smal import load_smal_pickle
        return load_smal_pickle(path) if str(path).lower().endswith(".pkl") else load_body_model(path)
    from ..body.model import load_default_model
    return load_default_model()


def cli_recon(args) -> int:
    from ..fileio import check_writable
    from .inputs import load_video_dir
    from .pipeline import reconstruct
    from .refine import RefineConfig
    _check_iters(args.iters_per_epoch)
    _check_clip_out(args.out)
    check_writable(args.out, args.overwrite)
    model = _model(args.model)
    inp = load_video_dir(args.video_dir, model.num_shapes)
    cfg = RefineConfig(iters_per_epoch=args.iters_per_epoch, method=_method(args))
    from tqdm import tqdm
    bar = tqdm(total=cfg.epochs if cfg.method == "paper" else 10, desc="refine", unit="epoch" if cfg.method == "paper"
               else "tenth", dynamic_ncols=True, file=sys.stderr)

    def progress(e, n, loss):
        bar.update(1)
        bar.set_postfix(loss=f"{loss:.1f}")
    try:
        clip, rep = reconstruct(inp, model, cfg, progress)
    finally:
        bar.close()
    for w in rep["warnings"]:
        print(f"kirin: warning: {w}.", file=sys.stderr)
    clip.save(args.out, overwrite=args.overwrite)
    terms = ", ".join(f"{k} {v:.3g}" for k, v in rep["loss_terms"].items())
    print(f"{args.out}: {clip.num_frames} frames at {clip.fps:g} fps, {rep['seconds_per_frame']:.2f} s/frame, "
          f"final loss {rep['loss'][-1]:.1f} ({terms}), up from the {rep['up']}.")
    return 0


MAX_ITERS_PER_EPOCH = 10_000


def _method(args) -> str:
    """The refinement: Kirin's (:mod:`.prior`) unless the command line asks for the paper's (``--method paper``)."""
    m = getattr(args, "method", None) or "kirin"
    if m not in ("kirin", "paper"):
        raise KirinError(f"--method must be 'kirin' or 'paper'; got {m!r}.")
    return m


def _check_iters(n: int) -> None:
    if not 1 <= n <= MAX_ITERS_PER_EPOCH:
        raise KirinError(f"--iters-per-epoch must be from 1 to {MAX_ITERS_PER_EPOCH}; got {n}.")


def _check_clip_out(out) -> None:
    if Path(out).suffix.lower() != ".npz" and not Path(out).is_dir():
        raise KirinError(f"--out must name a clip .npz file, got {Path(out).name}.")


def _read_captions(path: Path) -> dict[str, list[str]]:
    from ..fileio import check_input_file
    check_input_file(path, "captions")
    text = path.read_text(encoding="utf-8")
    try:
        obj = json.loads(text)
        if isinstance(obj, dict):
            return {str(k): [str(c) for c in v] for k, v in obj.items()}
    except ValueError:
        pass
    out = {}
    for i, ln in enumerate(text.splitlines()):
        if not ln.strip():
            continue
        try:
            e = json.loads(ln)
            out[str(e["name"])] = [str(c) for c in e["captions"]]
        except (ValueError, KeyError, TypeError):
            raise KirinError(f"{path} line {i + 1} is not a JSON object with name and captions.") from None
    return out


def build_dataset(videos: list[Path], captions: dict[str, list[str]], out: Path, model, config=None,
                  progress: bool = True, test_fraction: float = 0.05) -> dict:
    import numpy as np
    from ..data.dataset import (FORMAT_NAME, FORMAT_VERSION, combine_moments, feature_moments, open_dataset_folder,
                                save_clip_entry, split_for, write_json)
    from ..motion.clip import load_clip
    from ..motion.features import FeatureStats, encode
    from ..fileio import atomic_path
    from .inputs import load_video_dir
    from .pipeline import reconstruct
    cfg_obj = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "generator": GENERATOR,
               "test_fraction": test_fraction, "fps": None}
    clips_dir = open_dataset_folder(out, cfg_obj, match=("generator",))
    failures, new = [], 0
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(videos), desc="videos", unit="video", dynamic_ncols=True, file=sys.stderr)
    for vdir in videos:
        name = vdir.name
        try:
            meta = json.loads((vdir / "meta.json").read_text(encoding="utf-8"))
            name = str(meta.get("name") or vdir.name)
        except (OSError, ValueError):
            pass
        cid = "recon-" + "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in name)
        if (clips_dir / f"{cid}.npz").is_file() and (clips_dir / f"{cid}.json").is_file():
            if bar:
                bar.update(1)
            continue
        try:
            inp = load_video_dir(vdir, model.num_shapes)
            caps = captions.get(name) or inp.captions
            if not caps:
                raise KirinError(f"no captions for video {name!r} in the captions file or its meta.json")
            inp.captions = caps
            clip, rep = reconstruct(inp, model, config)
            clip.licence = clip.licence or "as the source video"
            meta_e = {"id": cid, "category": clip.category, "split": split_for(cid, test_fraction), "behaviours": [],
                      "gaits": [], "segments": [], "video": str(vdir), "warnings": rep["warnings"]}
            save_clip_entry(clip, meta_e, clips_dir)
            new += 1
        except KirinError as exc:
            failures.append({"video": str(vdir), "error": str(exc)})
            print(f"kirin: skipped {vdir}: {exc}", file=sys.stderr)
        if bar:
            bar.update(1)
    if bar:
        bar.close()
    entries = [json.loads(f.read_text(encoding="utf-8")) for f in sorted(clips_dir.glob("*.json"))]
    acc = None
    for e in entries:
        if e["split"] == "train":
            acc = combine_moments(acc, feature_moments(encode(load_clip(out / e["file"]))))
    with atomic_path(out / "index.jsonl", overwrite=True) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            for e in entries:
                fh.write(json.dumps(e, ensure_ascii=False) + "\n")
    write_json(out / "failures.json", failures)
    if acc is not None:
        n, mean, m2 = acc
        FeatureStats(mean=mean, std=np.maximum(np.sqrt(m2 / n), 1e-2), count=int(n)).save(out / "stats.npz",
                                                                                           overwrite=True)
    return {"clips": len(entries), "new": new, "failed": len(failures), "train": sum(e["split"] == "train" for e in entries),
            "stats": acc is not None}


def cli_recon_dataset(args) -> int:
    from .refine import RefineConfig
    from ..fileio import check_input_file
    _check_iters(args.iters_per_epoch)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise KirinError(f"The output {out} is a file; --out takes the dataset folder.")
    lst = check_input_file(args.videos, "video list")
    videos = []
    for ln in lst.read_text(encoding="utf-8").splitlines():
        ln = ln.split("#", 1)[0].strip()
        if ln:
            p = Path(ln)
            videos.append(p if p.is_absolute() else lst.parent / p)
    if not videos:
        raise KirinError(f"The video list {lst} names no video folders.")
    summary = build_dataset(videos, _read_captions(Path(args.captions)), Path(args.out), _model(args.model),
                            RefineConfig(iters_per_epoch=args.iters_per_epoch, method=_method(args)))
    print(f"{args.out}: {summary['clips']} clips ({summary['new']} new, {summary['failed']} failed, "
          f"{summary['train']} train)" + ("" if summary["stats"] else "; no training clips yet, so no stats.npz") + ".")
    return 1 if summary["failed"] else 0
