"""Running the suite (:func:`run_suite`: each species' cases and the non-quadrupeds with the template built
without it) and its command, ``kirin eval rig --suite [--quick] [--json]`` (:func:`cli_suite`)."""
from __future__ import annotations

import os
import sys
import time
from typing import Callable

from .cases import QUICK_CASES, QUICK_NON_QUADRUPEDS, QUICK_SPECIES, generate_cases, non_quadruped_cases
from .reporting import format_markdown, to_json
from .scoring import SuiteRow, evaluate_case
from .templates import default_cache_dir, template_without


Progress = Callable[[float, str], None]


def run_suite(species: tuple[str, ...] | None = None, cases: tuple[str, ...] | None = None,
              non_quadrupeds: tuple[str, ...] | None = None, quick: bool = False,
              cache_dir: str | os.PathLike | None = None, progress: Progress | None = None) -> list[SuiteRow]:
    """Generate and rig the suite: for each species its cases with the template built without it, then the
    non-quadrupeds with each of those templates. ``quick``: :data:`QUICK_SPECIES`, :data:`QUICK_CASES` (one
    rotation case) and the sphere — one template build, well under a minute."""
    from ...data import quaternius
    if quick:
        species = species or QUICK_SPECIES
        cases = cases or QUICK_CASES
        non_quadrupeds = non_quadrupeds or QUICK_NON_QUADRUPEDS
    species = tuple(species or quaternius.SPECIES)
    report = progress or (lambda f, m: None)
    rows: list[SuiteRow] = []
    nq = non_quadruped_cases(non_quadrupeds)
    for i, sp in enumerate(species):
        report(i / len(species), f"template without {sp}")
        model = template_without(sp, cache_dir)
        todo = generate_cases(sp, cases, quick=quick) + nq
        for k, c in enumerate(todo):
            row = evaluate_case(c, model, template=f"without {sp}")
            rows.append(row)
            report((i + (k + 1) / len(todo)) / len(species), f"{c.name}: {_brief(row)}")
    return rows


def _brief(r: SuiteRow) -> str:
    bits = [f"conf {r.confidence:.2f}", "refused" if r.refused else "rigged"]
    if r.orientation_ok is not None:
        bits += [f"orient {'ok' if r.orientation_ok else 'WRONG'}", f"joint err {r.joint_error_pct:.1f} %"]
    return ", ".join(bits) + f", {r.seconds:.1f} s"


def cli_suite(args) -> int:
    """`kirin eval rig --suite [--quick] [--json]`: print the suite's markdown (or JSON). Templates are cached under
    ``.cache/rig_suite``; progress goes to stderr."""
    quick = bool(getattr(args, "quick", False))

    def progress(f, m):
        print(f"[{100 * f:5.1f} %] {m}", file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    rows = run_suite(quick=quick, cache_dir=default_cache_dir(), progress=progress)
    if getattr(args, "json", False):
        print(to_json(rows))
    else:
        print(format_markdown(rows))
        print(f"\n{len(rows)} cases in {time.perf_counter() - t0:.0f} s.")
    return 0
