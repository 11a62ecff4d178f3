"""Every shipped config loads; unknown keys and non-finite numbers are refused naming the file and key."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from descent_pyg.core.config import Config, load_config
from descent_pyg.core.errors import DescentInputError
from descent_pyg.reliability.nonfinite import float_settings

REPO = Path(__file__).resolve().parents[1]
SHIPPED = sorted((REPO / "configs" / "paper").glob("*.yaml")) + [REPO / "configs" / "cpu" / "quickstart_query.yaml"]


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_shipped_config_loads(path: Path) -> None:
    raw = yaml.safe_load(path.read_text())
    cfg = load_config(path)
    assert cfg.data.airports and cfg.to_dict()["train"]["lr"] == cfg.train.lr > 0.0
    for section, values in raw.items():  # what the file says is what the config holds
        if isinstance(values, dict):
            for key, value in values.items():
                assert getattr(getattr(cfg, section), key) == value, (path.name, section, key)


def test_every_shipped_paper_config_is_tested() -> None:
    assert len(SHIPPED) >= 13 and {p.name for p in SHIPPED} >= {"default.yaml", "ksfo.yaml", "quickstart_query.yaml"}


@pytest.mark.parametrize("where, raw", [("train.lrr", {"train": {"lrr": 1e-3}}), ("modell", {"modell": {}}),
                                        ("model.hidden", {"model": {"hidden": 8}})])
def test_unknown_key_is_refused_naming_it(tmp_path: Path, where: str, raw: dict) -> None:
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(DescentInputError, match="unknown key") as info:
        load_config(path)
    assert info.value.field == where and str(path) in str(info.value)


def test_the_float_keys_cover_every_section() -> None:
    keys = float_settings()
    assert len(keys) >= 40 and {s for s, _ in keys} == {"maps", "sampler", "routes", "scenes", "model", "loss", "train"}


@pytest.mark.parametrize("value", [float("nan"), float("inf"), float("-inf")])
def test_non_finite_float_settings_are_refused_naming_the_key(value: float) -> None:
    for section, key in float_settings():
        raw = {section: {key: value}}
        with pytest.raises(DescentInputError, match=r"finite") as info:
            Config.from_dict(raw, source="exp.yaml")
        assert info.value.field == f"{section}.{key}" and "exp.yaml" in str(info.value)


def test_non_finite_list_entry_is_refused() -> None:
    with pytest.raises(DescentInputError, match="finite") as info:
        Config.from_dict({"model": {"calibration_speeds_mps": [1.0, math.nan]}}, source="exp.yaml")
    assert info.value.field == "model.calibration_speeds_mps[1]"


def test_nan_lr_through_the_cli_names_the_key(tmp_path: Path) -> None:
    """``descent train`` in a subprocess: ``lr: .nan`` in the YAML file, or ``--set train.lr=.inf``, exits 2 with one
    line naming the file and ``train.lr``, before anything is written."""
    path = tmp_path / "exp.yaml"
    path.write_text(f"data:\n  airports: [KMDW]\ntrain:\n  lr: .nan\n  out_dir: {tmp_path / 'run'}\n")
    base = [sys.executable, "-m", "descent_pyg.cli.main", "train", "--config", str(path)]
    for extra in ([], ["--set", "train.lr=.inf"]):
        proc = subprocess.run(base + extra, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, proc.stdout[-2000:] + proc.stderr[-2000:]
        line = proc.stderr.strip().splitlines()[-1]
        assert f"file {path}" in line and "'train.lr'" in line and "finite" in line, proc.stderr[-2000:]
        assert ("inf" if extra else "nan") in line
    assert not (tmp_path / "run").exists()
