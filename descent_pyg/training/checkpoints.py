"""Checkpoints: atomic writes, safe loads.

A checkpoint is a plain dict of tensors and Python primitives (``model``, ``optimizer``, ``scheduler``
state dicts, ``epoch``, ``config`` as a dict, ``metrics``, ``rng``), so it loads with
``torch.load(weights_only=True)`` — no arbitrary code runs when reading one. It carries the resolved
configuration, so evaluation needs no config file.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Dict, Iterator, Tuple

import torch

from descent_pyg.core.errors import DescentInputError

REQUIRED_KEYS = ("model", "config", "epoch")
FINITE_KEYS = ("model", "optimizer")  # every float in these must be finite (the scheduler's ``best`` starts at inf)


def save_checkpoint(path: Path, state: Dict[str, Any]) -> None:
    """Write ``state`` to ``path`` atomically (temporary file in the same folder, fsync, rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as fh:
        torch.save(state, fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def load_checkpoint(path: Path) -> Dict[str, Any]:
    """Read a checkpoint written by :func:`save_checkpoint`.

    Raises:
        DescentInputError: the file is missing, truncated, corrupted or not a descent checkpoint, or a weight or
            optimiser value holds NaN or inf (the field names it, e.g. ``model.decoder.head.weight``).
    """
    path = Path(path)
    if not path.is_file():
        raise DescentInputError("checkpoint not found", file=path)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for corrupted zip/pickle streams
        raise DescentInputError(f"corrupted or unreadable checkpoint ({type(exc).__name__}: {exc})", file=path) from None
    if not isinstance(state, dict):
        raise DescentInputError("not a descent checkpoint (top level is not a dict)", file=path)
    for key in REQUIRED_KEYS:
        if key not in state:
            raise DescentInputError("not a descent checkpoint (missing key)", file=path, field=key)
    for key in FINITE_KEYS:
        check_finite(state.get(key), path, key)
    return state


def check_finite(tree: Any, path: Path, field: str) -> None:
    """Raise :class:`DescentInputError` naming the first tensor or float of ``tree`` (nested dicts and lists, as in a
    state dict) that holds NaN or inf; ``field`` is the dotted name of ``tree`` itself."""
    for name, value in _leaves(tree, field):
        if torch.is_tensor(value):
            bad = value.is_floating_point() and not bool(torch.isfinite(value).all())
        else:
            bad = isinstance(value, float) and not math.isfinite(value)
        if bad:
            raise DescentInputError("holds NaN or inf", file=path, field=name)


def _leaves(tree: Any, name: str) -> Iterator[Tuple[str, Any]]:
    if isinstance(tree, dict):
        for key, value in tree.items():
            yield from _leaves(value, f"{name}.{key}")
    elif isinstance(tree, (list, tuple)):
        for i, value in enumerate(tree):
            yield from _leaves(value, f"{name}[{i}]")
    else:
        yield name, tree
