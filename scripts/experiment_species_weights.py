"""Experiment (not shipped): skin weights that follow the artist of the species nearest in shape.

For each species s the template's artist-informed weights are rebuilt from s's artist alone where s's rig resolves
the group (mixed LAM : 1 − LAM with the seven-artist consensus), and a mesh is skinned with the blend of those
per-species weights by its fitted β's closeness to each species preset (Gaussian, σ = SIG in whitened β units).
`insample` rigs the seven meshes with the shipped-equivalent build; `heldout` rebuilds the template without the
rigged species (as `kirin eval rig --held-out`). Result (MODEL_CARD, template section): in-sample agreement 90–97 %,
held out no better than the consensus weights — it memorises the artists, it does not generalise — so not kept.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/experiment_species_weights.py LAM SIG insample|heldout [SPECIES,...]
"""
import sys
import time

import numpy as np
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import kirin_core.data.template as T
import kirin_core.rig.autorig as AR
from kirin_core.eval import rig_benchmarks as E
from kirin_core.data import quaternius as qz

LAM = float(sys.argv[1]); SIG = float(sys.argv[2]); MODE = sys.argv[3]   # MODE: insample | heldout
SPS = sys.argv[4].split(',') if len(sys.argv) > 4 else list(qz.SPECIES)

def build_with_species_weights(species):
    """The template built from ``species``, each species' own-artist weights (S, V, 35) and the species' β."""
    quiet = lambda m: None  # noqa: E731
    assets = [qz.load_asset(s) for s in species]
    base = T.base_template(assets, log=quiet)
    registered = T.register_species(base, assets, log=quiet)
    model, _ = T.assemble(base, registered, assets, log=quiet)
    in_place = [X for X, _ in registered]
    votes, resolved = T.artist_votes(in_place, assets)
    cons = T.vote_consensus(votes, resolved)
    Ws = []
    for s in range(len(species)):
        own = resolved[s][np.argmax(cons, 1)]            # this artist resolves the vertex's group
        G = np.where(own[:, None], LAM * votes[s] + (1 - LAM) * cons, cons)
        Ws.append(T.artist_informed_weights(base.weights, base.faces, base.label, base.mirror, in_place, assets,
                                            consensus=G))
    betas = np.stack([model.presets[sp][:T.SPECIES_DIRS] for sp in species])
    return model, np.stack(Ws), betas

STATE = {}
orig_fit = AR.fit_template
orig_tw = AR.transfer_weights
def fit_template(*a, **k):
    f = orig_fit(*a, **k); STATE['beta'] = f.beta; return f
def transfer_weights(v, fv, w, **k):
    b = STATE['beta'][:T.SPECIES_DIRS]
    d2 = ((STATE['betas'] - b) ** 2).sum(1)
    a = np.exp(-(d2 - d2.min()) / (2 * SIG ** 2)); a /= a.sum()
    STATE.setdefault('aff', []).append(np.round(a, 2).tolist())
    W = np.einsum('s,svj->vj', a, STATE['Ws'])
    return orig_tw(v, fv, W, **k)
AR.fit_template = fit_template
AR.transfer_weights = transfer_weights

rows = []
t0 = time.time()
if MODE == 'insample':
    model, Ws, betas = build_with_species_weights(qz.SPECIES)
    STATE.update(Ws=Ws, betas=betas)
    rows = E.real_benchmark(model, species=tuple(SPS))
else:
    for sp in SPS:
        model, Ws, betas = build_with_species_weights([s for s in qz.SPECIES if s != sp])
        STATE.update(Ws=Ws, betas=betas)
        rows += E.real_benchmark(model, species=(sp,))
for r, a in zip(rows, STATE['aff']):
    print(f"{r.species:10s} joints {r.joint_error_pct:.2f} agree {r.dominant_agreement_pct:.1f} "
          f"resolved {r.dominant_agreement_resolved_pct:.1f} leg {r.cross_leg_bleed_pct:.2f} "
          f"tail {r.tail_hind_bleed_pct:.2f} affinity {a}")
res = [r.dominant_agreement_resolved_pct for r in rows]
print(f"mean resolved {np.mean(res):.2f}, min {min(res):.2f} ({time.time() - t0:.0f} s)")
