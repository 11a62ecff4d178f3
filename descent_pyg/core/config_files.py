"""The experiment YAMLs shipped with the package (the repository's ``configs/`` folder), found by name.

In a source checkout they are read from ``configs/`` beside the package; an installed wheel carries the same
files as package data under ``descent_pyg/configs/`` (``setup.py`` maps the folder into the package, so
there is one copy of each YAML). Every part of the code that needs a shipped config asks
:func:`config_path`; a ``--config`` argument goes through :func:`resolve_config`, so
``--config configs/cpu/quickstart.yaml`` also works outside the checkout.
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Union

from descent_pyg.core.errors import DescentInputError

PACKAGE_DIR = Path(__file__).resolve().parents[1]
CONFIGS_PREFIX = "configs/"


def configs_root() -> Path:
    """The folder holding ``cpu/`` and ``paper/``: the package's copy when installed, else the checkout's."""
    packaged = PACKAGE_DIR / "configs"
    return packaged if packaged.is_dir() else PACKAGE_DIR.parent / "configs"


def config_path(name: str) -> Path:
    """Path of the shipped config ``name``, e.g. ``"cpu/quickstart.yaml"`` or ``"paper/ksfo.yaml"``.

    Raises:
        DescentInputError: no shipped config has that name (the message lists the ones there are).
    """
    rel = Path(name[len(CONFIGS_PREFIX):] if name.startswith(CONFIGS_PREFIX) else name)
    path = configs_root() / rel
    if rel.is_absolute() or ".." in rel.parts or not path.is_file():
        raise DescentInputError(f"no shipped config {name!r} (shipped: {', '.join(shipped_configs())})", file=name)
    return path


def shipped_configs() -> List[str]:
    """Names of every shipped config, ``"cpu/quickstart.yaml"`` style, sorted."""
    root = configs_root()
    return sorted(p.relative_to(root).as_posix() for p in root.glob("*/*.yaml"))


def resolve_config(path: Union[str, Path]) -> Path:
    """A ``--config`` value as a file: the path itself when it exists, else the shipped config it names
    (``configs/cpu/quickstart.yaml`` or ``cpu/quickstart.yaml``).

    Raises:
        DescentInputError: neither a file nor a shipped config.
    """
    given = Path(path)
    if given.is_file():
        return given
    try:
        return config_path(given.as_posix())
    except DescentInputError:
        raise DescentInputError("config file not found (nor a shipped config of that name)", file=given) from None
