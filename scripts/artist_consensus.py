"""How much do the seven Quaternius artists' skin weights agree with each other? The ceiling of `kirin eval rig`'s
dominant-joint agreement (issue #3).

Every species is registered onto the procedural template mesh exactly as ``kirin template build`` does it (the same
canonical skeleton, base mesh, procedural weights and registration: :func:`~kirin_core.data.template.base_template`,
:func:`~kirin_core.data.template.register_species`); each artist's weights, summed into the auto-rig evaluation's
:data:`~kirin_core.rig.skin_groups.SHARED_GROUPS`, are carried to the template vertices by
:func:`~kirin_core.data.template.artist_votes` and combined by :func:`~kirin_core.data.template.vote_consensus` (the
code the template build uses). On the template's vertices, with dominant group = argmax of a vertex's group weights,
it measures by surface area:

(a) leave-one-out: artist s against the consensus of the other six: their mean votes, where an artist votes on a
    vertex only if its rig has bones for the group the fully-resolved artists among the six give it (as the template
    build does: the cow does not vote on the ears); groups artist s's rig lacks are compared as the group they merge
    into on its rig (:func:`~kirin_core.rig.skin_groups.resolved_group_map`: the cow's ears count as its head);
(b) pairwise: artist a against artist b, groups either rig lacks merged as in (a);
(c) for the ``--detail`` species, the largest disagreements of (a): artist says X, consensus says Y, % of area.

Area: ``--area species`` (default) gives each template vertex its area on species s's registered in-place mesh in (a)
and (c), and the mean of a's and b's per-vertex area fractions in (b) (so the matrix is symmetric); ``--area mean``
uses the mean of the seven in-place meshes (the template geometry up to mirror symmetrisation) everywhere.

Caveat: the auto-rig metric is measured on each asset's own mesh, this on the template's vertices after the 4-nearest
transfer (which slightly smooths each artist's boundaries), so the numbers are comparable, not identical.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/artist_consensus.py [--area species|mean] [--detail wolf cow]
        [--top 6] [--json] [--cache /tmp/registered.npz]

The registrations take most of the time (seven non-rigid ICPs); ``--cache`` stores them and reuses them later.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from kirin_core.body.skeleton import JOINT_INDEX
from kirin_core.data import quaternius as qz
from kirin_core.data.template import artist_votes, base_template, register_species, vote_consensus
from kirin_core.rig.skin_groups import SHARED_GROUPS, resolved_group_map, vertex_areas

GROUP_NAMES = ["+".join(g) for g in SHARED_GROUPS]


def register_all(assets: list[qz.QuaterniusAsset], cache: Path | None = None,
                 log=print) -> tuple[np.ndarray, np.ndarray]:
    """(S, V, 3) in-place registrations of the template base mesh onto each asset, and the faces (as in ``build``)."""
    species = [a.species for a in assets]
    if cache is not None and cache.exists():
        z = np.load(cache)
        if list(z["species"]) == species:
            log(f"registrations from {cache}")
            return z["in_place"], z["faces"]
    base = base_template(assets, log=lambda m: None)
    in_place = np.stack([X for X, _ in register_species(base, assets, log)])
    F = base.faces
    if cache is not None:
        np.savez(cache, in_place=in_place, faces=F, species=np.array(species))
    return in_place, F


def merge_map(has: np.ndarray) -> np.ndarray:
    """(G,) the group each shared group is compared as on a rig that has bones for the groups ``has`` (G,) marks:
    :func:`resolved_group_map` applied to an indicator weight matrix with one row per group the rig has."""
    ind = np.zeros((len(SHARED_GROUPS), len(JOINT_INDEX)))
    for g in np.flatnonzero(has):
        ind[g, JOINT_INDEX[SHARED_GROUPS[g][0]]] = 1.0
    return resolved_group_map(ind)


def _pct(mask: np.ndarray, area: np.ndarray) -> float:
    return 100.0 * float((area * mask).sum() / area.sum())


def measure(votes: np.ndarray, resolved: np.ndarray, areas: np.ndarray, species: list[str], detail: list[str],
            top: int) -> dict:
    """(a), (b), (c) of the module docstring. ``areas`` (S, V): the per-vertex area used for species s."""
    S = len(species)
    frac = areas / areas.sum(1, keepdims=True)
    dom = np.argmax(votes, axis=2)                                                        # (S, V)
    loo, loo_plain, disagree = {}, {}, {}
    for s in range(S):
        others = np.arange(S) != s
        cdom = np.argmax(vote_consensus(votes[others], resolved[others]), axis=1)
        m = merge_map(resolved[s])
        mine, theirs = m[dom[s]], m[cdom]
        loo[species[s]] = _pct(mine == theirs, frac[s])
        loo_plain[species[s]] = _pct(dom[s] == cdom, frac[s])
        if species[s] in detail:
            G = len(SHARED_GROUPS)
            pair = np.bincount(mine * G + theirs, weights=frac[s], minlength=G * G).reshape(G, G)
            np.fill_diagonal(pair, 0.0)
            order = np.argsort(pair, axis=None)[::-1][:top]
            disagree[species[s]] = [{"artist": GROUP_NAMES[k // G], "consensus": GROUP_NAMES[k % G],
                                     "area_pct": 100.0 * float(pair.flat[k])} for k in order if pair.flat[k] > 0]
    pairwise = np.full((S, S), 100.0)
    for a in range(S):
        for b in range(a + 1, S):
            m = merge_map(resolved[a] & resolved[b])
            pairwise[a, b] = pairwise[b, a] = _pct(m[dom[a]] == m[dom[b]], 0.5 * (frac[a] + frac[b]))
    return {"leave_one_out_pct": loo, "leave_one_out_unmerged_pct": loo_plain,
            "pairwise_pct": {species[a]: {species[b]: float(pairwise[a, b]) for b in range(S)} for a in range(S)},
            "pairwise_mean_pct": {species[a]: float(pairwise[a, np.arange(S) != a].mean()) for a in range(S)},
            "disagreements": disagree,
            "resolved_missing": {species[s]: [GROUP_NAMES[g] for g in np.flatnonzero(~resolved[s])] for s in range(S)}}


def markdown(res: dict, area_desc: str) -> str:
    sp = list(res["leave_one_out_pct"])
    out = [f"Area: {area_desc}.", "",
           "(a) artist vs the other six artists' consensus (dominant shared group; groups the artist's rig lacks "
           "merged into their parent group)", "",
           "| species | agreement % | unmerged % | mean pairwise % | groups the rig lacks |", "|---|---|---|---|---|"]
    for s in sp:
        out.append(f"| {s} | {res['leave_one_out_pct'][s]:.1f} | {res['leave_one_out_unmerged_pct'][s]:.1f} | "
                   f"{res['pairwise_mean_pct'][s]:.1f} | {', '.join(res['resolved_missing'][s]) or '–'} |")
    out += ["", "(b) pairwise agreement % (groups either rig lacks merged)", "",
            "| | " + " | ".join(sp) + " |", "|---|" + "---|" * len(sp)]
    for a in sp:
        out.append(f"| {a} | " + " | ".join(f"{res['pairwise_pct'][a][b]:.1f}" for b in sp) + " |")
    for s, rows in res["disagreements"].items():
        out += ["", f"(c) {s}: largest disagreements with the consensus of the other six", "",
                "| artist says | consensus says | % of area |", "|---|---|---|"]
        out += [f"| {r['artist']} | {r['consensus']} | {r['area_pct']:.2f} |" for r in rows]
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--area", choices=("species", "mean"), default="species",
                   help="per-vertex area from species s's registered mesh (default) or the mean registered mesh")
    p.add_argument("--detail", nargs="*", default=["wolf", "cow"], help="species for the disagreement tables (c)")
    p.add_argument("--top", type=int, default=6, help="rows per disagreement table")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of markdown")
    p.add_argument("--cache", type=Path, default=None, help="npz to store / reuse the registrations")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    log = lambda m: print(m, file=sys.stderr)  # noqa: E731
    assets = [qz.load_asset(s) for s in qz.SPECIES]
    species = [a.species for a in assets]
    unknown = sorted(set(args.detail) - set(species))
    if unknown:
        p.error(f"unknown species {unknown}; choose from {species}")
    in_place, F = register_all(assets, args.cache, log)
    votes, resolved = artist_votes(list(in_place), assets)
    if args.area == "species":
        areas = np.stack([vertex_areas(X, F) for X in in_place])
        area_desc = ("template vertex areas on species s's registered in-place mesh in (a)/(c); mean of a's and b's "
                     "area fractions in (b)")
    else:
        areas = np.broadcast_to(vertex_areas(in_place.mean(0), F), in_place.shape[:2])
        area_desc = "template vertex areas on the mean of the seven registered in-place meshes"
    res = measure(votes, resolved, areas, species, args.detail, args.top)
    res.update(area=args.area, vertices=int(votes.shape[1]), seconds=time.perf_counter() - t0)
    if args.json:
        print(json.dumps(res, indent=1))
    else:
        print(markdown(res, area_desc))
        print(f"\n{res['vertices']} template vertices, {res['seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
