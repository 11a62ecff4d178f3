"""Shipped configs are found by name (core/config_files.py), from any working directory."""

from __future__ import annotations

from pathlib import Path

import pytest

from descent_pyg.core.config import load_config
from descent_pyg.core.config_files import config_path, resolve_config, shipped_configs
from descent_pyg.core.errors import DescentInputError

REPO_CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def test_every_yaml_of_configs_is_shipped_and_loads():
    names = sorted(p.relative_to(REPO_CONFIGS).as_posix() for p in REPO_CONFIGS.glob("*/*.yaml"))
    assert names and shipped_configs() == names
    for name in names:
        assert config_path(name).read_text() == (REPO_CONFIGS / name).read_text()
        load_config(config_path(name))


def test_unknown_config_names_itself():
    with pytest.raises(DescentInputError, match="cpu/nope.yaml") as err:
        config_path("cpu/nope.yaml")
    assert "cpu/quickstart.yaml" in str(err.value)
    for bad in ("../setup.py", "/etc/hostname"):
        with pytest.raises(DescentInputError):
            config_path(bad)


def test_config_argument_resolves_outside_the_checkout(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert resolve_config("configs/cpu/quickstart.yaml") == config_path("cpu/quickstart.yaml")
    assert load_config("configs/paper/ksfo.yaml").data.airports == ["KSFO"]
    own = tmp_path / "configs" / "cpu" / "quickstart.yaml"  # a file of that path here wins
    own.parent.mkdir(parents=True)
    own.write_text("name: mine\n")
    assert resolve_config("configs/cpu/quickstart.yaml") == Path("configs/cpu/quickstart.yaml")
    assert load_config("configs/cpu/quickstart.yaml").name == "mine"
    with pytest.raises(DescentInputError, match="missing.yaml"):
        load_config("missing.yaml")
