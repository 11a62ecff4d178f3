"""NaN and inf where the experiment config and the checkpoint readers must refuse them, naming the key.

Each mutator follows :data:`~descent_pyg.reliability.mutators.Mutator` and expects ``{"error": True, "field": ...}``:
the reader must raise :class:`~descent_pyg.core.errors.DescentInputError` naming the file and exactly that field.
YAML: any float setting of any section written as ``.nan``/``.inf``/``-.inf``. Checkpoints: a weight tensor, an
optimiser moment or the config's ``train.lr`` holding NaN or ±inf (one element or all).
"""

from __future__ import annotations

import dataclasses
import io
from typing import Dict, List, Tuple

import numpy as np
import torch
import yaml

from descent_pyg.core.config import Config
from descent_pyg.reliability.formats import _torch_bytes
from descent_pyg.reliability.mutators import Mutation, Mutator

YAML_NON_FINITE = (".nan", ".NaN", ".inf", "-.inf", "+.inf", ".Inf")
NON_FINITE = (float("nan"), float("inf"), float("-inf"))


def float_settings() -> List[Tuple[str, str]]:
    """``(section, key)`` of every float (or optional float) setting of :class:`~descent_pyg.core.config.Config`."""
    cfg, out = Config(), []
    for section in dataclasses.fields(cfg):
        part = getattr(cfg, section.name)
        if dataclasses.is_dataclass(part):
            out += [(section.name, f.name) for f in dataclasses.fields(part)
                    if "float" in str(f.type) and "List" not in str(f.type)]
    return out


def yaml_nonfinite_setting(data: bytes, rng: np.random.Generator) -> Mutation:
    """One float setting of any section set to a YAML NaN or infinity."""
    obj = yaml.safe_load(data)
    settings = float_settings()
    section, key = settings[int(rng.integers(len(settings)))]
    obj.setdefault(section, {})[key] = "@@"
    text = YAML_NON_FINITE[int(rng.integers(len(YAML_NON_FINITE)))]
    return Mutation(yaml.safe_dump(obj).replace("'@@'", text).encode(), {"error": True, "field": f"{section}.{key}"})


def _poison(tensor: torch.Tensor, rng: np.random.Generator) -> torch.Tensor:
    """``tensor`` with one element, or all, set to NaN or ±inf."""
    value = NON_FINITE[int(rng.integers(len(NON_FINITE)))]
    out = tensor.clone()
    if rng.random() < 0.5:
        out.view(-1)[int(rng.integers(out.numel()))] = value
    else:
        out.fill_(value)
    return out


def ckpt_nonfinite_values(data: bytes, rng: np.random.Generator) -> Mutation:
    """A weight tensor, an optimiser moment (an AdamW-like ``optimizer`` entry is added) or the config lr is NaN/inf."""
    state = torch.load(io.BytesIO(data), weights_only=True)
    floats = sorted(k for k, v in state["model"].items() if v.is_floating_point() and v.numel())
    name = floats[int(rng.integers(len(floats)))]
    kind = int(rng.integers(3))
    if kind == 0:
        state["model"][name] = _poison(state["model"][name], rng)
        field = f"model.{name}"
    elif kind == 1:
        weight = state["model"][name]
        moments: Dict = {"step": torch.tensor(3.0), "exp_avg": _poison(torch.zeros_like(weight), rng),
                         "exp_avg_sq": torch.zeros_like(weight)}
        state["optimizer"] = {"state": {0: moments}, "param_groups": [{"lr": 1e-3, "params": [0]}]}
        field = "optimizer.state.0.exp_avg"
    else:
        state["config"]["train"]["lr"] = NON_FINITE[int(rng.integers(len(NON_FINITE)))]
        field = "train.lr"
    return Mutation(_torch_bytes(state), {"error": True, "field": field})


NONFINITE_MUTATORS: Dict[str, Tuple[Mutator, ...]] = {
    "yaml": (yaml_nonfinite_setting,), "checkpoint": (ckpt_nonfinite_values,),
}
