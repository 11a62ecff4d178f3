"""Amelia train/val/test split lists (docs/format.md §4).

Entries are ``<icao>/<csv_stem>`` of the files that yield scenes. Files are natural-sorted and shuffled
with ``random.Random(seed)`` (= ``random.seed(seed); random.shuffle``). ``day``: the unique UTC
days-of-month of the files' start times (sorted, as ``np.unique`` gives them) are drawn with
``np.random.RandomState(seed).choice(days, int(0.75 * n_days), replace=False)`` (= ``np.random.seed``);
files of those days (in shuffled order) go floor(70 %) to train and the rest to val, all other files to
test. ``random``: floor(70 %) train, floor(10 %) val, the rest test.
"""

from __future__ import annotations

import datetime as dt
import random
from pathlib import Path
from typing import Dict, List, Sequence

import numpy as np

from descent_pyg.core.errors import DescentInputError
from descent_pyg.data.amelia_csv import natural_key, parse_track_name

SPLITS = ("train", "val", "test")
SPLIT_TYPES = ("day", "random")
DAY_TRAIN_VAL_FRACTION = 0.75
DAY_TRAIN_FRACTION = 0.7
RANDOM_FRACTIONS = (0.7, 0.1)


def _day_of_month(stem: str) -> int:
    _, unix = parse_track_name(Path(stem + ".csv"))
    return dt.datetime.fromtimestamp(unix, tz=dt.timezone.utc).day


def make_splits(icao: str, stems: Sequence[str], split_type: str = "day", seed: int = 42) -> Dict[str, List[str]]:
    """Split one airport's CSV stems. Returns ``{train, val, test}`` lists of ``<icao>/<stem>`` entries."""
    if split_type not in SPLIT_TYPES:
        raise DescentInputError(f"unknown split type {split_type!r}; choose from {SPLIT_TYPES}", field="split_type")
    files = sorted(stems, key=natural_key)
    random.Random(seed).shuffle(files)
    n = len(files)
    if split_type == "random":
        n_train, n_val = int(RANDOM_FRACTIONS[0] * n), int(RANDOM_FRACTIONS[1] * n)
        parts = {"train": files[:n_train], "val": files[n_train:n_train + n_val], "test": files[n_train + n_val:]}
    else:
        day = {f: _day_of_month(f) for f in files}
        days = np.unique(list(day.values())) if files else np.zeros(0, dtype=np.int64)
        chosen = set(np.random.RandomState(seed).choice(days, int(DAY_TRAIN_VAL_FRACTION * len(days)),
                                                        replace=False).tolist()) if len(days) else set()
        train_val = [f for f in files if day[f] in chosen]
        n_train = int(DAY_TRAIN_FRACTION * len(train_val))
        parts = {"train": train_val[:n_train], "val": train_val[n_train:],
                 "test": [f for f in files if day[f] not in chosen]}
    prefix = icao.lower()
    return {k: [f"{prefix}/{f}" for f in v] for k, v in parts.items()}


def split_path(root: Path, split: str, icao: str, split_type: str) -> Path:
    """``<root>/splits/<split>_splits/<icao>_<type>.txt``."""
    return Path(root) / "splits" / f"{split}_splits" / f"{icao.lower()}_{split_type}.txt"


def write_splits(root: Path, icao: str, parts: Dict[str, List[str]], split_type: str) -> List[Path]:
    """Write the three lists in Amelia's form (one entry per line)."""
    out = []
    for split in SPLITS:
        path = split_path(root, split, icao, split_type)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("".join(f"{e}\n" for e in parts[split]))
        out.append(path)
    return out


def read_split(root: Path, icaos: Sequence[str], split: str, split_type: str) -> List[str]:
    """Entries of one split over several airports (airport lists concatenated in the given order)."""
    entries: List[str] = []
    for icao in icaos:
        path = split_path(root, split, icao, split_type)
        if not path.is_file():
            raise DescentInputError("split list not found", file=path)
        entries += [ln.strip() for ln in path.read_text().splitlines() if ln.strip()]
    return entries
