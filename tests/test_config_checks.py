"""Every shipped config loads; unknown keys and non-finite numbers are refused naming the file and key."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from pathlib import Path
from typing import List, Tuple

import pytest
import yaml

from descent_pyg.core.config import Config, load_config
from descent_pyg.core.errors import DescentInputError

REPO = Path(__file__).resolve().parents[1]
SHIPPED = sorted((REPO / "configs" / "paper").glob("*.yaml")) + [REPO / "configs" / "cpu" / "quickstart_query.yaml"]


def _float_keys() -> List[Tuple[str, str]]:
    """``(section, key)`` of every float setting (plain or optional) of the default config."""
    cfg, out = Config(), []
    for section in dataclasses.fields(cfg):
        part = getattr(cfg, section.name)
        if dataclasses.is_dataclass(part):
            out += [(section.name, f.name) for f in dataclasses.fields(part) if "float" in str(f.type)
                    and "List" not in str(f.type)]
    return out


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
    keys = _float_keys()
    assert len(keys) >= 40 and {s for s, _ in keys} == {"maps", "sampler", "routes", "scenes", "model", "loss", "train"}


@pytest.mark.parametrize("value", [float("nan"), float("inf"), float("-inf")])
def test_non_finite_float_settings_are_refused_naming_the_key(value: float) -> None:
    for section, key in _float_keys():
        raw = {section: {key: value}}
        with pytest.raises(DescentInputError, match=r"finite") as info:
            Config.from_dict(raw, source="exp.yaml")
        assert info.value.field == f"{section}.{key}" and "exp.yaml" in str(info.value)


def test_non_finite_list_entry_is_refused() -> None:
    with pytest.raises(DescentInputError, match="finite") as info:
        Config.from_dict({"model": {"calibration_speeds_mps": [1.0, math.nan]}}, source="exp.yaml")
    assert info.value.field == "model.calibration_speeds_mps[1]"


@pytest.mark.parametrize("text", [".nan", ".inf", "-.inf", ".NaN"])
def test_nan_lr_in_yaml_through_the_cli_names_the_key(tmp_path: Path, text: str) -> None:
    path = tmp_path / "exp.yaml"
    path.write_text(f"data:\n  airports: [KMDW]\ntrain:\n  lr: {text}\n  out_dir: {tmp_path / 'run'}\n")
    proc = subprocess.run([sys.executable, "-m", "descent_pyg.cli.main", "train", "--config", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "train.lr" in proc.stderr and str(path) in proc.stderr and "finite" in proc.stderr, proc.stderr[-2000:]
    assert not (tmp_path / "run").exists()
