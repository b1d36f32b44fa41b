"""A dataset folder = another's clips + each clip's captions and one more, its :func:`plain_caption`
(`python scripts/add_plain_captions.py SRC DST`). The clips folder is linked, not copied; the statistics and
dataset.json are copied (dataset.json records ``plain_captions``); a plain caption that is one of the held-out
prompts (data/eval/heldout_prompts.jsonl) is left out, so the held-out set stays held out."""
import json
import shutil
import sys
from pathlib import Path

from kirin_core.data.captions import plain_caption
from kirin_core.eval.heldout import load_set


def main(src: str, dst: str) -> None:
    src, dst = Path(src), Path(dst)
    if dst.exists():
        raise SystemExit(f"{dst} exists; remove it first.")
    held = {" ".join(p["prompt"].lower().rstrip(".").split()) for p in load_set()}
    dst.mkdir(parents=True)
    (dst / "clips").symlink_to((src / "clips").resolve())
    shutil.copy2(src / "stats.npz", dst / "stats.npz")
    meta = json.loads((src / "dataset.json").read_text())
    meta["plain_captions"] = True
    (dst / "dataset.json").write_text(json.dumps(meta, indent=1))
    added = dropped = 0
    with open(src / "index.jsonl") as fin, open(dst / "index.jsonl", "w") as fout:
        for line in fin:
            e = json.loads(line)
            cap = plain_caption(e.get("segments", []), e.get("category", "animal"))
            if cap and " ".join(cap.lower().rstrip(".").split()) in held:
                dropped += 1
            elif cap and cap not in e["captions"]:
                e["captions"] = list(e["captions"]) + [cap]
                added += 1
            fout.write(json.dumps(e) + "\n")
    print(f"{dst}: {added} plain captions added, {dropped} left out (held-out prompts)")


if __name__ == "__main__":
    main(*sys.argv[1:3])
