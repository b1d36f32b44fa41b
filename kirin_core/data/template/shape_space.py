"""Step 5 of the build: the shape space.

``v_template`` is the mean of the registered species; :data:`SPECIES_DIRS` PCA directions of the species
(unit-variance β, every species reproduced exactly, :func:`species_directions`), ``size`` (+10 % per unit, scaling
about the ground point under the root), and the named proportion modes of :data:`MODES` built by skeleton-driven
deformations of the template (front/hind leg length, body length, neck length, head size, snout length, tail length,
girth, ear size, leg thickness, tail thickness) and three target modes that reach a shape at 1 (``ear_length``: a
rabbit's ear, ``ear_flap``: an elephant's ear, ``trunk``).
"""
from __future__ import annotations

import numpy as np

from ...body.skeleton import JOINT_NAMES, NUM_JOINTS
from .skeleton import JI, LEGS, TAIL, TORSO, leaf_tails, skeleton_warp

SPECIES_DIRS = 6
SIZE_UNIT = 0.10
MODES = ("front_leg_length", "hind_leg_length", "body_length", "neck_length", "head_size", "snout_length",
         "tail_length", "girth", "ear_size", "leg_thickness", "tail_thickness", "ear_length", "ear_flap", "trunk")


def species_directions(regs: np.ndarray, mean: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The species' PCA about ``mean``: directions (SPECIES_DIRS, V, 3) scaled to unit-variance β, and each
    registered species' β (S, SPECIES_DIRS). With fewer species than directions (a held-out build) the missing
    directions are zero and unused."""
    D = (regs - mean).reshape(len(regs), -1)
    U, S, Vt = np.linalg.svd(D, full_matrices=False)
    n_dirs = min(SPECIES_DIRS, len(regs) - 1)
    Vt = np.concatenate([Vt[:n_dirs], np.zeros((SPECIES_DIRS - n_dirs, Vt.shape[1]))])
    std = np.concatenate([S[:n_dirs] / np.sqrt(len(regs)), np.ones(SPECIES_DIRS - n_dirs)])
    pcs = (Vt[:SPECIES_DIRS] * std[:, None]).reshape(SPECIES_DIRS, -1, 3)
    betas = np.stack([(D[i] @ Vt[:SPECIES_DIRS].T) / std for i in range(len(regs))])
    return pcs, betas


def proportion_modes(V: np.ndarray, W: np.ndarray, J: np.ndarray, T: np.ndarray,
                     label: np.ndarray) -> dict[str, np.ndarray]:
    """Named proportion modes (V, 3) each, built by skeleton-driven deformations of the template."""
    out = {}
    tail = lambda j: T[j]  # noqa: E731
    front = [JI[n] for n in ("Neck", "Head", "Mouth", "LEar", "REar")]

    def warp(dJ, radial=None, dT=None):
        J1 = J + dJ
        T1 = leaf_tails(J1, 1.0, {j: (T[j] - J[j]) for j in range(NUM_JOINTS)})
        if dT is not None:
            T1 = T1 + dT
        return skeleton_warp(V, W, J, T, J1, T1, 1.0 if radial is None else radial) - V

    y_f, y_h = J[JI["spine3"], 1], J[JI["root"], 1]
    tilt = lambda y: np.clip((y - y_h) / (y_f - y_h), 0, 1)  # noqa: E731  1 at the shoulders, 0 at the hips
    for which, legs in (("front", ("LF", "RF")), ("hind", ("LH", "RH"))):
        dJ = np.zeros((NUM_JOINTS, 3))
        lift = 0.2 * (J[JI[LEGS[legs[0]][0]], 2] - J[JI[LEGS[legs[0]][-1]], 2])
        for j in range(NUM_JOINTS):
            t = tilt(J[j, 1]) if which == "front" else 1 - tilt(J[j, 1])
            dJ[j, 2] = lift * t
        for lg in ("LF", "RF", "LH", "RH"):
            chain = [JI[n] for n in LEGS[lg]]
            top = dJ[chain[0], 2]
            foot_z = J[chain[-1], 2]
            for j in chain:  # the chain stretches between the lifted top and the fixed paw
                f = (J[j, 2] - foot_z) / max(J[chain[0], 2] - foot_z, 1e-9)
                dJ[j, 2] = top * f if (lg[1] == ("F" if which == "front" else "H")) else top
        out[f"{which}_leg_length"] = warp(dJ)
    dJ = np.zeros((NUM_JOINTS, 3))
    for j in range(NUM_JOINTS):
        dJ[j, 1] = 0.2 * (min(J[j, 1], y_h) - y_h) if JOINT_NAMES[j] in TORSO else 0.0
    for j in front + [JI[n] for n in LEGS["LF"] + LEGS["RF"]]:
        dJ[j, 1] = dJ[JI["spine3"], 1]
    out["body_length"] = warp(dJ)
    dJ = np.zeros((NUM_JOINTS, 3))
    dJ[JI["Neck"]] = 0.25 * (J[JI["Neck"]] - J[JI["spine3"]])
    for j in front[1:]:
        dJ[j] = 0.25 * (J[JI["Head"]] - J[JI["spine3"]])
    out["neck_length"] = warp(dJ)
    head = [JI[n] for n in ("Head", "Mouth", "LEar", "REar")]
    radial = np.ones(NUM_JOINTS)
    radial[head] = 1.2
    dJ = np.zeros((NUM_JOINTS, 3))
    for j in head:
        dJ[j] = 0.2 * (J[j] - J[JI["Head"]])
    out["head_size"] = warp(dJ, radial, dT=0.2 * (T - J[JI["Head"]]) * np.isin(np.arange(NUM_JOINTS), head)[:, None]
                            - dJ * np.isin(np.arange(NUM_JOINTS), head)[:, None])
    dJ = np.zeros((NUM_JOINTS, 3))
    dJ[JI["Mouth"]] = 0.25 * (J[JI["Mouth"]] - J[JI["Head"]])
    out["snout_length"] = warp(dJ)
    dJ = np.zeros((NUM_JOINTS, 3))
    for n in TAIL:
        dJ[JI[n]] = 0.25 * (J[JI[n]] - J[JI["Tail1"]])
    dT = np.zeros((NUM_JOINTS, 3))
    dT[JI["Tail7"]] = 0.25 * (T[JI["Tail7"]] - J[JI["Tail1"]]) - dJ[JI["Tail7"]]
    out["tail_length"] = warp(dJ, dT=dT)
    radial = np.ones(NUM_JOINTS)
    radial[[JI[n] for n in TORSO + ("Neck",)]] = 1.15
    dJ = np.zeros((NUM_JOINTS, 3))
    for lg, chain in LEGS.items():
        for n in chain:
            dJ[JI[n], 0] = 0.15 * J[JI[chain[0]], 0]
    out["girth"] = warp(dJ, radial)
    radial = np.ones(NUM_JOINTS)
    radial[[JI["LEar"], JI["REar"]]] = 1.3
    dT = np.zeros((NUM_JOINTS, 3))
    for n in ("LEar", "REar"):
        dT[JI[n]] = 0.3 * (T[JI[n]] - J[JI[n]])
    out["ear_size"] = warp(np.zeros((NUM_JOINTS, 3)), radial, dT=dT)
    radial = np.ones(NUM_JOINTS)
    radial[[JI[n] for v in LEGS.values() for n in v]] = 1.25
    out["leg_thickness"] = warp(np.zeros((NUM_JOINTS, 3)), radial)
    radial = np.ones(NUM_JOINTS)
    radial[[JI[n] for n in TAIL]] = 1.25
    out["tail_thickness"] = warp(np.zeros((NUM_JOINTS, 3)), radial)
    out.update(ear_modes(V, J, T, label))
    out["trunk"] = trunk_mode(V, J, T, label)
    return out


def smoothstep(x: np.ndarray) -> np.ndarray:
    """3x² − 2x³ on [0, 1], clamped."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def ear_modes(V: np.ndarray, J: np.ndarray, T: np.ndarray, label: np.ndarray) -> dict[str, np.ndarray]:
    """``ear_length`` (at 1: a long upright spoon-shaped ear, a rabbit's) and ``ear_flap`` (at 1: a large rounded flat
    ear hanging down and out beside the head, an elephant's).

    Each ear vertex is given coordinates (ρ along the ear from base to tip, φ around its axis); the target ear is a
    flat leaf ρ·length along a direction, cos φ·width(ρ) across and sin φ·thickness(ρ) through it. The base ring stays
    attached to the head (the target is blended in over the lowest 30 % of the ear)."""
    H, M = J[JI["Head"]], J[JI["Mouth"]]
    head_len = np.linalg.norm(M - H)
    out = {"ear_length": np.zeros_like(V), "ear_flap": np.zeros_like(V)}
    for name, part, sign in (("LEar", "earL", 1.0), ("REar", "earR", -1.0)):
        j = JI[name]
        idx = np.flatnonzero(label == part)
        b = J[j]
        a = (T[j] - b) / (np.linalg.norm(T[j] - b) + 1e-12)
        fwd = np.array([0.0, -1.0, 0.0]) - a * (-a[1])
        fwd /= np.linalg.norm(fwd)
        side = np.cross(a, fwd) * sign  # mirrored per side
        q = V[idx] - b
        u, w, t = q @ a, q @ side, q @ fwd
        rho = np.clip(u / max(u.max(), 1e-9), 0, 1)
        phi = np.arctan2(t / (t.std() + 1e-12), (w - w.mean()) / (w.std() + 1e-12))
        blend = smoothstep(rho / 0.3)[:, None]

        def leaf(base, along, across, length, width, thick, shift=0.0):
            nrm = np.cross(along, across)
            rr = 0.12 + 0.88 * rho
            prof = np.sqrt(np.clip(rr * (1.0 - rr) / 0.25, 0, 1)) ** 0.8
            return (base + (rho * length)[:, None] * along
                    + (width * (shift + prof * np.cos(phi)))[:, None] * across
                    + (thick * prof * np.sin(phi))[:, None] * nrm)
        # rabbit: upright (tilted a little back), 1.1× the head length, a third as wide, broad side forward
        up = a + np.array([0.0, 0.25, 0.0])
        up /= np.linalg.norm(up)
        acr = np.array([0.35 * sign, 1.0, 0.0]) - up * up[1]
        acr /= np.linalg.norm(acr)
        Lr = 1.1 * head_len
        tgt = leaf(b, up, acr, np.full(len(idx), Lr), 0.17 * Lr, 0.04 * Lr)
        out["ear_length"][idx] = blend * (tgt - V[idx])
        # elephant: hanging down, back and out beside the head, as long as the head, round
        dn = np.array([0.75 * sign, 0.3, -1.0])
        dn /= np.linalg.norm(dn)
        dw = np.array([0.0, 1.0, 0.0]) - dn * dn[1]
        dw /= np.linalg.norm(dw)
        Lf = 1.5 * head_len
        tgt = leaf(b, dn, dw, np.full(len(idx), Lf), 0.42 * Lf, 0.04 * Lf, shift=0.3)
        out["ear_flap"][idx] = blend * (tgt - V[idx])
    return out


def trunk_mode(V: np.ndarray, J: np.ndarray, T: np.ndarray, label: np.ndarray) -> np.ndarray:
    """``trunk`` (at 1: the snout drawn out into a trunk about 3× its length that bends down to hang vertically)."""
    H, M = J[JI["Head"]], J[JI["Mouth"]]
    head = np.flatnonzero(label == "head")
    a = (M - H) / np.linalg.norm(M - H)
    s = (V[head] - H) @ a
    smax = s.max()
    s0 = 0.45 * smax
    sel = head[s > s0]
    ss = s[s > s0]
    tpar = (ss - s0) / (smax - s0)
    d = np.array([0.0, 0.0, -1.0]) - a * (-a[2])
    d /= np.linalg.norm(d)
    ex = np.cross(a, d)
    q = V[sel] - H - ss[:, None] * a
    qx, qd = q @ ex, q @ d
    Lt = 3.2 * (smax - s0)
    theta_max = np.arccos(np.clip(a @ np.array([0.0, 0.0, -1.0]), -1, 1)) * 0.95
    R = Lt / theta_max
    # Radius profile: keep the base's section, taper to 45 % before the tip cap.
    bins = np.linspace(0, 1, 11)
    r_orig = np.array([np.percentile(np.hypot(qx, qd)[(tpar >= lo) & (tpar <= hi)], 90) if np.any(
        (tpar >= lo) & (tpar <= hi)) else np.nan for lo, hi in zip(bins[:-1], bins[1:])])
    tc = 0.75
    r_at = np.interp(np.minimum(tpar, tc), 0.5 * (bins[:-1] + bins[1:]), r_orig)
    r_want = r_orig[0] * (1 - 0.45 * np.minimum(tpar, tc) / tc)
    k = np.where(tpar < tc, r_want / np.maximum(r_at, 1e-9), r_want / np.maximum(r_at, 1e-9))
    # Arc length: the cap (t > tc) keeps its own length, the rest is stretched.
    cap = (1 - tc) * (smax - s0)
    l = np.where(tpar < tc, tpar / tc * (Lt - cap), (Lt - cap) + (tpar - tc) * (smax - s0))
    th = theta_max * np.minimum(l / Lt, 1.0)
    P0 = H + s0 * a
    C = P0 + (R * np.sin(th))[:, None] * a + (R * (1 - np.cos(th)))[:, None] * d
    nrm = np.cos(th)[:, None] * d - np.sin(th)[:, None] * a
    tan = np.cos(th)[:, None] * a + np.sin(th)[:, None] * d
    extra = np.maximum(l - Lt, 0)  # beyond the arc (the cap): straight on
    target = C + extra[:, None] * tan + k[:, None] * (qx[:, None] * ex + qd[:, None] * nrm)
    out = np.zeros_like(V)
    out[sel] = target - V[sel]
    return out
