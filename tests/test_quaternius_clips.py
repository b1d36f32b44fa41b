"""Quaternius clips: retarget agreement (foot and head paths), clip names and counts, loops, captions."""
import numpy as np
import pytest

from kirin_core.body.skeleton import JOINT_INDEX
from kirin_core.data import quaternius_clips as qc
from kirin_core.data.quaternius_clips.asset_source import _AssetSource
from kirin_core.data.quaternius import data_dir

pytestmark = pytest.mark.skipif(not (data_dir() / "Husky.glb").is_file(), reason="shared Quaternius data missing")

HUSKY = ["Attack", "Death", "Eating", "Gallop", "Gallop_Jump", "Idle", "Idle_2", "Idle_2_HeadLow", "Idle_HitReact1",
         "Idle_HitReact2", "Jump_ToIdle", "Walk"]


def test_clip_names_and_count():
    assert qc.clip_names("husky") == HUSKY
    assert len(qc.clip_names("horse")) == 13


@pytest.mark.parametrize("species,clip", [("husky", "Walk"), ("horse", "Gallop")])
def test_retarget_follows_source_paths(species, clip):
    # Thresholds (percent of the hip-to-foot leg length): on the asset's own skeleton the only error left is what the
    # 35-joint tree cannot express (shoulder/hip bones, a 3-bone neck) — the table gives 0.1-0.9 % mean for these
    # clips, so 1.5 % mean / 5 % worst frame catches any frame, scale or axis mistake (those give tens of percent).
    # On the template the path shapes (mean removed) must agree within 5 % (table: 1.8 and 2.4 %).
    row = qc.check_source(_AssetSource(species).sample(clip))
    assert row["asset_feet_mean_pct"] < 1.5 and row["asset_feet_max_pct"] < 5.0
    assert row["asset_head_mean_pct"] < 1.0
    assert row["tmpl_feet_path_mean_pct"] < 5.0 and row["tmpl_head_path_mean_pct"] < 5.0
    # the retarget adds (almost) no foot skating to what the artist's in-place animation has
    assert row["skate_out_pct_s"] < row["skate_src_pct_s"] * 1.2 + 1.0


def test_alpaca_ik_targets_made_consistent():
    # The alpaca's bind pose has its IK targets (fetlock references, parents of the hoof bones) 12-51 % of the leg
    # length off the ends of its leg chains; every animation frame has them on the lower leg bones' tails. Corrected,
    # our FK follows them like on the other species (was 7.7 % mean even in Idle); the other assets need nothing.
    a = _AssetSource("alpaca")
    assert len(a.ik_corrections) == 4 and min(a.ik_corrections.values()) > 10
    assert _AssetSource("horse").ik_corrections == {}
    for clip in ("Idle", "Walk"):
        row = qc.check_source(a.sample(clip))
        assert row["asset_feet_mean_pct"] < 1.5 and row["asset_feet_max_pct"] < 5.0, row


def test_walk_loops_seamlessly_and_travels_forward():
    clip = next(qc.quaternius_clips("husky", clips=["Walk"]))
    assert clip.fps == 20.0 and clip.name == "quaternius_husky_walk" and clip.category == "dog"
    src = _AssetSource("husky").sample("Walk")
    assert src.cycles >= 2 and clip.num_frames == int(round(src.cycles * src.period * 20))
    pos = clip.joint_positions()
    # forward is −Y: the root travels that way at the stance feet's speed
    assert pos[-1, 0, 1] - pos[0, 0, 1] < -0.5 * src.speed * clip.duration
    # seamless joins: no frame-to-frame jump (root motion removed) larger than the clip's own largest step
    rel = pos - pos[:, :1]
    steps = np.linalg.norm(np.diff(rel, axis=0), axis=-1).max(1)
    k = int(round(src.period * 20))
    assert steps.max() < 3.0 * np.median(steps) + 1e-3
    assert np.all(np.isfinite(pos))
    # feet on the ground: the lowest foot reaches z≈0 and never goes much below
    feet = pos[:, [JOINT_INDEX[f] for f in qc.FEET], 2]
    assert feet.min() > -0.02 * clip.body_length()
    assert k > 0


def test_one_shot_kept_once_and_template_skeleton():
    clip = next(qc.quaternius_clips("wolf", skeleton="template", clips=["Death"]))
    assert clip.num_frames == 21 and clip.beta is not None
    assert clip.name.endswith("_template")
    from kirin_core.body.model import load_default_model
    m = load_default_model()
    assert np.allclose(clip.rest_joints, m.rest_joints(m.preset("wolf")))


@pytest.mark.parametrize("species", qc.SPECIES)
def test_captions_six_and_name_species(species):
    for clip in qc.clip_names(species):
        caps = qc.captions_for(species, clip)
        assert len(caps) == 6 and len(set(caps)) == 6
        word, alt = qc.SPECIES_WORDS[species]
        assert all(word in c.lower() or alt in c.lower() for c in caps)
        assert sum(word in c.lower() for c in caps) >= 5
    assert "eats grass" in " ".join(qc.captions_for(species, "Eating"))


def test_dataset_source_builds_the_quaternius_clips(tmp_path):
    """`kirin data build --source quaternius` (the source the builder has always advertised had no function behind
    it): every Quaternius clip enters the dataset on its species' template skeleton, captioned, its training copies
    mirrored, and the check reads them."""
    from kirin_core.data.dataset import build, check_dataset, read_index
    s = build(tmp_path / "q", 1, seed=0, workers=1, progress=False, sources=["quaternius"])
    entries = [e for e in read_index(tmp_path / "q") if e["id"].startswith("quaternius-")]
    originals = [e for e in entries if "mirror_of" not in e]
    assert s["clips"] == 1 + len(originals) and len(originals) >= 7 * 5
    assert {e["category"] for e in originals} == {"alpaca", "cow", "deer", "horse", "dog", "wolf"}
    assert all(e["source"].startswith("quaternius:") and e["licence"].startswith("CC0") and len(e["captions"]) == 6
               for e in originals)
    assert sum("mirror_of" in e for e in entries) == sum(e["split"] == "train" for e in originals)
    from kirin_core.motion.clip import load_clip
    clip = load_clip(tmp_path / "q" / originals[0]["file"])
    assert clip.beta is not None                                   # the template skeleton of the species preset
    assert check_dataset(tmp_path / "q")["clips"] == len(read_index(tmp_path / "q"))


def test_template_clips_keep_the_paws_on_the_floor():
    """On the template skeleton a clip is set so its lowest paw is as far from that paw's rest height as the source's:
    matching absolute heights sank every paw by the template's paw height (walks 4-6 % of a body length under
    the floor). Standing clips stay on it; walks and gallops dip at most 2.5 % (the artists' own foot roll)."""
    from kirin_core.data.motion_checks import clip_contacts, penetration
    for sp in ("alpaca", "horse", "husky"):
        for clip in qc.quaternius_clips(sp, skeleton="template", clips=["Walk", "Gallop", "Idle"]):
            _, pos = clip_contacts(clip)
            depth = penetration(clip, pos)
            assert depth <= (0.005 if clip.name.endswith("idle_template") else 0.025), (clip.name, depth)
