"""Skin transfer: the paper's kNN formula exactly, influence limiting, and the anti-bleed region constraint."""
import numpy as np

from kirin_core.body.skeleton import JOINT_INDEX
from kirin_core.rig import skin_transfer as st


def test_knn_matches_paper_formula_brute_force():
    rng = np.random.default_rng(1)
    tv = rng.normal(size=(300, 3))
    tw = rng.dirichlet(np.full(35, 0.2), size=300)
    pts = rng.normal(size=(50, 3))
    got = st.knn_weights(pts, tv, tw)
    d2 = ((pts[:, None, :] - tv[None]) ** 2).sum(-1)
    ref = np.zeros((50, 35))
    for i in range(50):
        nn = np.argsort(d2[i])[:10]
        a = 1.0 / (d2[i, nn] + 1e-8)
        ref[i] = (a / a.sum()) @ tw[nn]
    np.testing.assert_allclose(got, ref, atol=2e-6)
    # A point on a template vertex takes (almost exactly) that vertex's weights.
    on = st.knn_weights(tv[:5], tv, tw)
    np.testing.assert_allclose(on, tw[:5], atol=1e-4)


def test_limit_influences_keeps_largest_four():
    rng = np.random.default_rng(2)
    w = rng.dirichlet(np.ones(35), size=200).astype(np.float32)
    w4 = st.limit_influences(w, 4)
    assert ((w4 > 0).sum(1) == 4).all()
    np.testing.assert_allclose(w4.sum(1), 1, atol=1e-6)
    top = np.sort(w, axis=1)[:, -4:]
    np.testing.assert_allclose(np.sort(w4, axis=1)[:, -4:], top / top.sum(1, keepdims=True), rtol=1e-5)
    kept = w4 > 0
    assert (w[kept].reshape(200, 4).min(1) >= np.sort(w, axis=1)[:, -5]).all()


def test_region_constraint_removes_bleed_between_close_legs():
    # Two parallel "legs" 2 cm apart: left leg template vertices face +X... the right leg faces −X.
    rng = np.random.default_rng(3)
    z = rng.uniform(0, 0.5, 400)
    left = np.c_[np.full(400, 0.01), rng.uniform(-0.01, 0.01, 400), z]
    right = left * [-1, 1, 1]
    tv = np.r_[left, right]
    tn = np.r_[np.tile([[-1.0, 0, 0]], (400, 1)), np.tile([[1.0, 0, 0]], (400, 1))]  # inner faces point at each other
    tw = np.zeros((800, 35))
    tw[:400, JOINT_INDEX["LLeg2"]] = 1
    tw[400:, JOINT_INDEX["RLeg2"]] = 1
    # Asset vertices on the inner face of the left leg, slightly offset towards the right one.
    pts = np.c_[np.full(100, 0.002), rng.uniform(-0.01, 0.01, 100), rng.uniform(0.05, 0.45, 100)]
    normals = np.tile([[-1.0, 0, 0]], (100, 1))
    paper = st.transfer_weights(pts, tv, tw, mode="paper", max_influences=None)
    clean = st.transfer_weights(pts, tv, tw, normals=normals, template_normals=tn, mode="clean", max_influences=None)
    labels = np.full(100, st.REGION_NAMES.index("front_left"))
    assert st.cross_leg_bleed(paper, labels) > 0.5          # the paper's formula bleeds here
    assert st.cross_leg_bleed(clean, labels) == 0.0         # the region constraint does not
    np.testing.assert_allclose(clean[:, JOINT_INDEX["LLeg2"]], 1.0, atol=1e-6)


def _two_legs_under_a_trunk():
    """A grid 5 columns × 10 rows: rows 7–9 are the trunk, columns 0–1 and 3–4 below it two legs (column 2 has no
    faces below the trunk, so the legs meet only through it)."""
    cols, rows = 5, 10
    vid = np.arange(cols * rows).reshape(rows, cols)
    faces = []
    for j in range(rows - 1):
        for i in range(cols - 1):
            if j < 7 and i not in (0, 3):
                continue
            a, b, c, d = vid[j, i], vid[j, i + 1], vid[j + 1, i + 1], vid[j + 1, i]
            faces += [(a, b, c), (a, c, d)]
    ii, jj = np.meshgrid(np.arange(cols), np.arange(rows))
    points = np.c_[ii.ravel() * 0.1, np.zeros(cols * rows), jj.ravel() * 0.1]
    left = (ii < 2) & (jj < 7)
    right = (ii > 2) & (jj < 7)
    return points, np.array(faces), left.ravel(), right.ravel(), jj.ravel()


def test_crossed_lower_legs_go_back_to_the_leg_they_hang_from():
    # The vote gave each leg's lower half (rows 0–3) to the other leg, as where a fitted template's legs cross a
    # lying animal's: each leg's surface is joined to the other only through the trunk, and the pieces go back.
    pts, faces, left, right, row = _two_legs_under_a_trunk()
    fl, fr = st.REGION_NAMES.index("front_left"), st.REGION_NAMES.index("front_right")
    voted = np.zeros(len(pts), np.int64)
    voted[left] = np.where(row[left] >= 4, fl, fr)
    voted[right] = np.where(row[right] >= 4, fr, fl)
    fixed = st.reattach_limb_pieces(voted, faces)
    assert (fixed[left] == fl).all() and (fixed[right] == fr).all()
    assert (fixed[~(left | right)] == 0).all()
    # labels that already make one piece per limb are left as they are
    np.testing.assert_array_equal(st.reattach_limb_pieces(fixed, faces), fixed)


def test_transfer_takes_a_reattached_piece_weights_from_its_own_limb():
    # Template: the same two legs, but each template leg's lower half sits in the other mesh leg (crossed).
    pts, faces, left, right, row = _two_legs_under_a_trunk()
    tv = pts.copy()
    tw = np.zeros((len(pts), 35))
    tw[:, JOINT_INDEX["spine1"]] = 1
    low = row < 4
    tw[left & ~low] = 0
    tw[left & ~low, JOINT_INDEX["LLeg2"]] = 1
    tw[right & ~low] = 0
    tw[right & ~low, JOINT_INDEX["RLeg2"]] = 1
    tw[left & low] = 0
    tw[left & low, JOINT_INDEX["RLeg3"]] = 1                   # the right leg's lower bone, in the left mesh leg
    tw[right & low] = 0
    tw[right & low, JOINT_INDEX["LLeg3"]] = 1
    normals = np.tile([[0.0, -1.0, 0.0]], (len(pts), 1))
    w = st.transfer_weights(pts, tv, tw, faces=faces, normals=normals, template_normals=normals,
                            max_influences=None)
    labels = np.zeros(len(pts), np.int64)
    labels[left], labels[right] = st.REGION_NAMES.index("front_left"), st.REGION_NAMES.index("front_right")
    assert st.cross_leg_bleed(w, labels) == 0.0
    # the left mesh leg's lower half now moves with the left leg's joints only (the nearest left-leg template part)
    lower_left = left & low
    assert w[lower_left][:, [JOINT_INDEX["LLeg1"], JOINT_INDEX["LLeg2"], JOINT_INDEX["LLeg3"],
                             JOINT_INDEX["LFoot"]]].sum(1).min() > 0.99


def test_a_base_under_the_animal_takes_no_part_in_reattaching():
    # A ground strip under the two legs, its own piece: the vote labels its middle with the left foreleg (the foot
    # is nearest) and the rest trunk, so that piece borders the trunk more than the leg does. Given the body mask,
    # the leg keeps its label and the strip keeps its vote.
    pts, faces, left, right, row = _two_legs_under_a_trunk()
    n = len(pts)
    m = 101
    strip = np.c_[np.linspace(-5.0, 5.0, m), np.full(m, 0.05), np.full(m, -0.05)]
    strip = np.r_[strip, strip + [0, 0.1, 0]]
    s = np.arange(m - 1)
    strip_faces = n + np.r_[np.c_[s, s + 1, s + m + 1], np.c_[s, s + m + 1, s + m]]
    pts2, faces2 = np.r_[pts, strip], np.r_[faces, strip_faces]
    fl, fr = st.REGION_NAMES.index("front_left"), st.REGION_NAMES.index("front_right")
    voted = np.zeros(len(pts2), np.int64)
    voted[:n][left], voted[:n][right] = fl, fr
    near_foot = np.r_[np.zeros(n, bool), np.tile(np.abs(strip[:m, 0] - 0.05) < 3.0, 2)]
    voted[near_foot] = fl
    body = np.r_[np.ones(n, bool), np.zeros(len(strip), bool)]
    fixed = st.reattach_limb_pieces(voted, faces2, keep=body)
    np.testing.assert_array_equal(fixed, voted)


def test_a_large_limb_piece_is_not_given_to_the_trunk():
    # A second piece voted to the left foreleg lies on the trunk and borders it more than the leg does, so it reads
    # as the leg's main piece. The leg itself, as large, is as likely the real one and keeps its label (giving it
    # to the trunk sank a misfitted cow's planted forefoot under the floor).
    pts, faces, left, right, row = _two_legs_under_a_trunk()
    fl, fr = st.REGION_NAMES.index("front_left"), st.REGION_NAMES.index("front_right")
    voted = np.zeros(len(pts), np.int64)
    voted[left], voted[right] = fl, fr
    voted[row >= 8] = fl
    fixed = st.reattach_limb_pieces(voted, faces)
    assert (fixed[left] == fl).all()
