"""``kirin export behaviour-bank --dataset D [--out models/kirin_behaviour_bank.npz]``: the training captions a
prompt's behaviour is read by (:class:`kirin_core.diffusion.prompt_behaviour.BehaviourBank`), each with what its
clip does, through the shipped text encoder (numpy; minutes)."""
from __future__ import annotations

import sys
from pathlib import Path

from ..fileio import check_writable
from .prompt_behaviour import DEFAULT_PATH, build_bank


def cli_export(args) -> int:
    from ..data.dataset import read_index
    from .conditions import OnnxTextEncoder, encoder_tag
    from .train import _git_commit
    out = Path(args.out or DEFAULT_PATH)
    check_writable(out, args.overwrite, make_parents=True)          # before minutes of encoding
    entries = [e for e in read_index(args.dataset) if e.get("split") == "train"]
    print(f"kirin: reading the captions of {len(entries)} training clips of {args.dataset}")
    bank = build_bank(entries, OnnxTextEncoder(), most=args.most,
                      progress=lambda i, n: print(f"  {i}/{n} captions", file=sys.stderr, flush=True))
    bank.meta = {"dataset": str(args.dataset), "commit": _git_commit(), "clips": len(entries),
                 "captions": int(len(bank.labels)), "encoder_tag": encoder_tag("onnx"),
                 "source": "kirin export behaviour-bank"}
    bank.save(out, overwrite=args.overwrite)
    print(f"{out} written ({len(bank.labels)} captions, {len(bank.names) - 2} behaviours).")
    return 0


__all__ = ["cli_export"]
