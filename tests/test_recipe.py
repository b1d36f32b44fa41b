"""A model's recipe run by one command (`kirin train --config RECIPE.json`, kirin_core/diffusion/recipe.py): the data
step runs once, stage 1 goes on from stage 0's checkpoint (its step, not a warm restart), the export records the
sampler; bad recipes are one sentence. Tiny configs only (seconds)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("torch")
pytest.importorskip("onnx")

ROOT = Path(__file__).resolve().parents[1]


def _tiny(folder: Path, name: str, steps: int) -> str:
    cfg = json.loads((ROOT / "configs" / "tiny.json").read_text())
    cfg.update(dataset="../ds", out=f"../runs/{name}", steps=steps, checkpoint_every=2, keep_checkpoints=8)
    (folder / "configs" / f"{name}.json").write_text(json.dumps(cfg))
    return f"{name}.json"


def test_recipe_builds_data_chains_stages_and_exports(tmp_path):
    from kirin_core.cli import main
    from kirin_core.diffusion.train import load_checkpoint
    (tmp_path / "configs").mkdir()
    recipe = tmp_path / "configs" / "recipe.json"
    recipe.write_text(json.dumps({
        "data": [{"out": "ds", "run": ["data", "build", "--out", "ds", "--clips", "24", "--workers", "1"]}],
        "stages": [{"config": _tiny(tmp_path, "a", 4)},
                   {"config": _tiny(tmp_path, "b", 6), "continue_from": 0, "continue_step": 2}],
        "export": {"stage": 1, "out": "models/den.onnx", "method": "ddim"}}))
    assert main(["train", "--config", str(recipe), "--quiet"]) == 0
    assert (tmp_path / "ds" / "index.jsonl").is_file()
    b = load_checkpoint(tmp_path / "runs" / "b" / "latest.pt")
    assert b["step"] == 6
    logged = [json.loads(x)["step"] for x in (tmp_path / "runs" / "b" / "log.jsonl").read_text().splitlines()]
    assert min(logged) > 2                           # stage b went on from stage a's step 2, not from 0
    meta = json.loads((tmp_path / "models" / "den.json").read_text())
    assert meta["schedule"]["method"] == "ddim" and meta["recipe"] == "recipe.json"
    assert meta["provenance"]["step"] == 6
    from kirin_core.diffusion.onnx_model import load_model
    assert load_model(tmp_path / "models" / "den.onnx").meta["recipe"] == "recipe.json"
    # run again: the data step and both stages are done, only the export is redone
    mtime = (tmp_path / "ds" / "index.jsonl").stat().st_mtime
    assert main(["train", "--config", str(recipe), "--quiet"]) == 0
    assert (tmp_path / "ds" / "index.jsonl").stat().st_mtime == mtime
    assert load_checkpoint(tmp_path / "runs" / "b" / "latest.pt")["step"] == 6


def test_bad_recipes_are_one_sentence(tmp_path, capsys):
    from kirin_core.cli import main
    (tmp_path / "configs").mkdir()
    bad = tmp_path / "configs" / "r.json"
    bad.write_text(json.dumps({"start": {"git": "0123456789abcdef0123456789abcdef01234567"}, "stages": []}))
    assert main(["train", "--config", str(bad)]) == 2
    assert "which git cannot show here" in capsys.readouterr().err
    bad.write_text(json.dumps({"stages": [{"config": _tiny(tmp_path, "a", 2)},
                                          {"config": _tiny(tmp_path, "b", 2), "continue_from": 1}]}))
    (tmp_path / "ds").mkdir()
    assert main(["train", "--config", str(bad), "--steps", "3"]) == 2
    assert "not to a recipe's stages" in capsys.readouterr().err
    assert main(["train", "--config", str(bad)]) == 2
    assert "continues from stage 1, which does not come before it" in capsys.readouterr().err
    # carried onto a dataset with other statistics: refused before any stage trains
    for name, stats in (("ds", b"one"), ("ds2", b"two")):
        (tmp_path / name).mkdir(exist_ok=True)
        (tmp_path / name / "stats.npz").write_bytes(stats)
    cfg = json.loads((tmp_path / "configs" / "b.json").read_text())
    (tmp_path / "configs" / "b.json").write_text(json.dumps({**cfg, "dataset": "../ds2"}))
    bad.write_text(json.dumps({"stages": [{"config": "a.json"}, {"config": "b.json", "continue_from": 0}]}))
    assert main(["train", "--config", str(bad)]) == 2
    assert "on a dataset with other statistics" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()


def test_the_shipped_recipe_names_configs_that_load():
    """configs/shipped.json is the shipped denoiser's chain: a recipe whose stage configs all load, whose first stage
    starts from the model the recipe takes from git, and whose export records the sampler the model card evaluated."""
    from kirin_core.diffusion.recipe import _stage_configs, is_recipe
    path = ROOT / "configs" / "shipped.json"
    raw = json.loads(path.read_text())
    assert is_recipe(raw)
    cfgs = _stage_configs(raw, path)
    assert len(cfgs) == len(raw["stages"]) >= 1
    assert Path(cfgs[0].init_from) == (ROOT / raw["start"]["to"]).resolve()
    shipped = json.loads((ROOT / "models" / "kirin_denoiser.json").read_text())
    assert shipped["schedule"]["method"] == raw["export"]["method"]
