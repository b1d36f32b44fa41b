"""A/B of auto-rig fit configurations, interleaved in one process (so load affects both alike): fit time and joint
error against the artist rigs on the 7 Quaternius meshes. `python scripts/bench_fit_configs.py [JSON of {name: {FitConfig
field: value}}]`; "old" is the pre-coarse-to-fine fit (full-size fine stage, every orientation scanned)."""
import sys, time, json, numpy as np
from kirin_core.body.model import load_default_model, body_length
from kirin_core.rig.autorig import rig_mesh
from kirin_core.rig.fit import FitConfig
from kirin_core.rig.mesh_io import check_mesh
from kirin_core.data import quaternius
m = load_default_model()
variants = {"old": FitConfig(mid_template=2500, mid_samples=3000, polish_iterations=0, scan_keep=99), "new": FitConfig()}
for k, v in json.loads(sys.argv[1] if len(sys.argv) > 1 else "{}").items():
    variants[k] = FitConfig(**{**FitConfig().__dict__, **v})
res = {k: [] for k in variants}
for sp in quaternius.SPECIES:
    a = quaternius.load_asset(sp); mesh = check_mesh(a.vertices, a.faces, sp); bl = body_length(a.joints)
    for name, cfg in variants.items():
        t = time.perf_counter(); r = rig_mesh(mesh, m, fit_config=cfg); dt = time.perf_counter() - t
        err = 100 * np.linalg.norm(r.fit.joints - a.joints, axis=1).mean() / bl
        res[name].append((dt, err))
for name, rows in res.items():
    t = np.array(rows)
    ratio = t[:, 0].sum() / np.array(res["old"])[:, 0].sum()
    print(f"{name:8s} time {t[:, 0].sum():6.2f} s (ratio to old {ratio:.2f})  joint err mean {t[:, 1].mean():.2f} "
          f"max {t[:, 1].max():.2f}  per: {np.round(t[:, 1], 2).tolist()}")
