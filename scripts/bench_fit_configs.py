"""A/B of auto-rig fit configurations, interleaved in one process (so load affects both alike): fit time and joint
error against the artist rigs on the 7 Quaternius meshes.

`python scripts/bench_fit_configs.py [JSON of {name: {FitConfig field: value}}] [--species a,b] [--repeat N]`

Every variant rigs every mesh in turn (variant order rotated per mesh), ``--repeat`` times; reported: `rig_mesh`'s
CPU time (process time: on a loaded machine wall time mostly measures the neighbours) and wall time, each summed over
the meshes (median over repeats) and as a ratio to ``default`` (today's FitConfig), and the joint error (mean distance
of the 35 fitted joints to the artist rig's, % of its body length; mean and max over the meshes).
"""
import argparse
import json
import time

import numpy as np

from kirin_core.body.model import body_length, load_default_model
from kirin_core.data import quaternius
from kirin_core.rig.autorig import rig_mesh
from kirin_core.rig.fit import FitConfig
from kirin_core.rig.mesh_io import check_mesh

ap = argparse.ArgumentParser()
ap.add_argument("variants", nargs="?", default="{}")
ap.add_argument("--species", default=",".join(quaternius.SPECIES))
ap.add_argument("--repeat", type=int, default=1)
args = ap.parse_args()
m = load_default_model()
variants = {"default": FitConfig()}
for k, v in json.loads(args.variants).items():
    variants[k] = FitConfig(**{**FitConfig().__dict__, **v})
names = list(variants)
res = {k: {} for k in names}
for rep in range(args.repeat):
    for i, sp in enumerate(args.species.split(",")):
        a = quaternius.load_asset(sp)
        mesh = check_mesh(a.vertices, a.faces, sp)
        bl = body_length(a.joints)
        for name in names[(i + rep) % len(names):] + names[:(i + rep) % len(names)]:
            c, w = time.process_time(), time.perf_counter()
            r = rig_mesh(mesh, m, fit_config=variants[name])
            c, w = time.process_time() - c, time.perf_counter() - w
            err = 100 * float(np.linalg.norm(r.fit.joints - a.joints, axis=1).mean() / bl)
            res[name].setdefault(sp, []).append((c, w, err))
for name in names:
    rows = res[name]
    cpu = sum(np.median([x[0] for x in v]) for v in rows.values())
    wall = sum(np.median([x[1] for x in v]) for v in rows.values())
    cpu0 = sum(np.median([x[0] for x in v]) for v in res["default"].values())
    wall0 = sum(np.median([x[1] for x in v]) for v in res["default"].values())
    errs = np.array([v[0][2] for v in rows.values()])
    print(f"{name:10s} cpu {cpu:6.2f} s (ratio {cpu / cpu0:.2f})  wall {wall:6.2f} s (ratio {wall / wall0:.2f})  "
          f"joint err mean {errs.mean():.2f} max {errs.max():.2f}  per: {np.round(errs, 2).tolist()}", flush=True)
