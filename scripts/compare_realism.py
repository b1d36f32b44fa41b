"""Two `kirin eval realism --out DIR` results side by side: per case and measure the value (share of clips in band),
and the overall share of (case, measure) cells in band — the figure MODEL_CARD quotes as "in band".

    python scripts/compare_realism.py .cache/eval/realism_a .cache/eval/realism_b [--source model]
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path


def cells(rows: list[dict]) -> dict[tuple[str, str], tuple[float, float]]:
    """{(case, measure): (value, share of clips in band)} for every measure a row reports with an ``ok`` share."""
    out = {}
    for r in rows:
        case = f"{r['species']} {r['what']}"
        for k, v in r.items():
            if k.endswith(" ok") and isinstance(v, (int, float)):
                m = k[:-3]
                out[(case, m)] = (r.get(m), float(v))
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--source", default="model")
    args = ap.parse_args()
    a = cells(json.loads((Path(args.a) / "realism.json").read_text())[args.source])
    b = cells(json.loads((Path(args.b) / "realism.json").read_text())[args.source])
    keys = sorted(set(a) & set(b))
    for k in keys:
        if a[k][1] != b[k][1]:
            va, vb = a[k][0], b[k][0]
            f = (lambda v: f"{v:.3g}" if isinstance(v, (int, float)) else str(v))
            print(f"{k[0]:14s} {k[1]:24s} {f(va):>8s} ({100 * a[k][1]:3.0f} %) -> {f(vb):>8s} ({100 * b[k][1]:3.0f} %)")
    sa = sum(a[k][1] for k in keys) / len(keys)
    sb = sum(b[k][1] for k in keys) / len(keys)
    print(f"in band: {100 * sa:.1f} % -> {100 * sb:.1f} % over {len(keys)} cells")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
