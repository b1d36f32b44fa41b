"""A dataset folder = another's clips + each clip's captions and a few more with unrelated words put in
(`python scripts/add_distractor_captions.py SRC DST [--per-clip 2] [--seed 0]`).

Why: a prompt with words our captions never use ("… through the woods", "… across the paddock") made the
denoiser stand still (MODEL_CARD, fourth round): it had only ever seen caption-grammar tokens, so an unknown token
steered the cross-attention anywhere. Each added caption is one of the clip's own captions with one to three words
put in at random places; the words are drawn from the text encoder's tokenizer vocabulary (whole alphabetic words of
three letters or more) minus every word any caption of SRC uses, so no word that our captions give a meaning is ever
taught as noise, and no list of ours (nor the held-out prompts, which this script never reads) picks them.

The clips folder is linked, not copied; stats and dataset.json are copied (dataset.json records
``distractor_captions``). When SRC already holds its training-split text cache, only the new captions are encoded and
the caches are written under DST's digest, so training starts without re-encoding every caption.
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from kirin_core.diffusion.conditions import MAX_TOKENS, encoder_tag, get_encoders  # noqa: E402
from kirin_core.diffusion.training_data import index_digest  # noqa: E402

TOKENIZER = Path(__file__).resolve().parents[1] / "models" / "text_tokenizer.json"
WORD = re.compile(r"[a-z]+")


def distractor_words(captions: list[str]) -> list[str]:
    """The tokenizer's whole alphabetic words (≥ 3 letters) that no caption uses."""
    used = {w for c in captions for w in WORD.findall(c.lower())}
    vocab = json.loads(TOKENIZER.read_text(encoding="utf-8"))["model"]["vocab"]
    return sorted(w for w in vocab if w.isalpha() and w.isascii() and len(w) >= 3 and w not in used)


def with_distractors(caption: str, words: list[str], rng: np.random.Generator) -> str:
    """``caption`` with 1–3 of ``words`` put in: at the end (half the time), the start, or between two words."""
    toks = caption.rstrip(".").split()
    extra = [words[i] for i in rng.integers(0, len(words), int(rng.integers(1, 4)))]
    where = rng.random()
    if where < 0.5 or len(toks) < 2:
        toks = toks + extra
    elif where < 0.7:
        toks = [extra[0].capitalize()] + extra[1:] + [toks[0].lower()] + toks[1:]
    else:
        i = int(rng.integers(1, len(toks)))
        toks = toks[:i] + extra + toks[i:]
    return " ".join(toks) + "."


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("src")
    ap.add_argument("dst")
    ap.add_argument("--per-clip", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--encoders", default="onnx")
    a = ap.parse_args()
    src, dst = Path(a.src), Path(a.dst)
    if dst.exists():
        raise SystemExit(f"{dst} exists; remove it first.")
    entries = [json.loads(l) for l in (src / "index.jsonl").read_text(encoding="utf-8").splitlines() if l.strip()]
    words = distractor_words([c for e in entries for c in e.get("captions", [])])
    rng = np.random.default_rng(a.seed)
    added: list[list[str]] = []
    for e in entries:
        caps = list(e.get("captions", []))
        new = [with_distractors(caps[int(rng.integers(0, len(caps)))], words, rng) for _ in range(a.per_clip)] \
            if caps else []
        e["captions"] = caps + new
        added.append(new)
    dst.mkdir(parents=True)
    (dst / "clips").symlink_to((src / "clips").resolve())
    shutil.copy2(src / "stats.npz", dst / "stats.npz")
    meta = json.loads((src / "dataset.json").read_text())
    meta["distractor_captions"] = {"per_clip": a.per_clip, "seed": a.seed, "words": len(words)}
    (dst / "dataset.json").write_text(json.dumps(meta, indent=1))
    (dst / "index.jsonl").write_text("".join(json.dumps(e) + "\n" for e in entries), encoding="utf-8")
    print(f"{dst}: {sum(map(len, added))} captions added from {len(words)} distractor words; e.g. "
          f"{next((n[0] for n in added if n), '')!r}")
    _carry_caches(src, dst, entries, added, a.encoders)


def _carry_caches(src: Path, dst: Path, entries: list[dict], added: list[list[str]], encoders: str) -> None:
    """The training caches under DST's digest: motion and images copied, text = SRC's tokens + the new captions'."""
    old_d, new_d, tag = index_digest(src), index_digest(dst), encoder_tag(encoders)
    sc, dc = src / "cache", dst / "cache"
    text = sc / f"text_{tag}_train_{old_d}.npz"
    if not text.is_file():
        print("no training text cache in SRC: training will encode every caption")
        return
    dc.mkdir()
    for name in (f"motion_train_{old_d}.npz", f"image_{tag}_train_{old_d}.npz"):
        if (sc / name).is_file():
            shutil.copy2(sc / name, dc / name.replace(old_d, new_d))
    d = np.load(text)
    tokens, tok_off, cap_off = d["tokens"], d["tok_offsets"], d["cap_offsets"]
    train = [i for i, e in enumerate(entries) if e.get("split") == "train"]
    if len(train) != len(cap_off) - 1:
        raise SystemExit("SRC's text cache does not match its training split; delete it and let training encode.")
    enc, _ = get_encoders(encoders)
    flat = [c for i in train for c in added[i]]
    from tqdm import tqdm
    new_toks: list[np.ndarray] = []
    for i in tqdm(range(0, len(flat), 64), desc="encoding new captions", unit="batch"):
        new_toks.extend(t[:MAX_TOKENS].astype(np.float16) for t in enc.encode_tokens(flat[i:i + 64]))
    out_toks, out_caps = [], [0]
    k = 0
    for j, i in enumerate(train):
        for c in range(cap_off[j], cap_off[j + 1]):
            out_toks.append(tokens[tok_off[c]:tok_off[c + 1]])
        out_toks.extend(new_toks[k:k + len(added[i])])
        k += len(added[i])
        out_caps.append(out_caps[-1] + (cap_off[j + 1] - cap_off[j]) + len(added[i]))
    lens = [len(t) for t in out_toks]
    np.savez(dc / f"text_{tag}_train_{new_d}.npz", tokens=np.concatenate(out_toks, axis=0),
             tok_offsets=np.concatenate([[0], np.cumsum(lens)]).astype(np.int64),
             cap_offsets=np.asarray(out_caps, np.int64))
    print(f"text cache carried: {len(out_toks)} captions ({len(flat)} newly encoded)")


if __name__ == "__main__":
    main()
