"""Write Amelia scene pickles (docs/format.md §3) from a :class:`SceneIndex`.

Layout: ``OUT/proc_full_scenes/<icao>/<csv_stem>/NNNNNN_n-N.pkl`` (running index of written scenes per
file); files without scenes are listed in ``OUT/proc_full_scenes/blacklist/<icao>.txt``.

Agent orders follow the reference ``SceneProcessor`` (AmeliaCMU/AmeliaScenes@5b38cca,
``utils/common.py`` ``get_random_order`` / ``get_sorted_order``): ``random`` shuffles the valid agents,
then the invalid ones, with Python's ``random`` seeded with ``seed`` (the processor seeds it in
``__init__`` and first shuffles its file list with it, so files are visited in that shuffled order; the
reference shuffles ``os.listdir`` order, we shuffle the sorted file list: the same for one file);
``interactive`` / ``critical`` are descending. The reference reverses numpy's default ``argsort``, whose
tie order depends on the CPU's sort dispatch; we break ties by the higher index (``stable`` argsort
reversed, what the reference gives where ties sort stably), and ``scenes.amelia_compat`` makes the very
call of the reference.
"""

from __future__ import annotations

import datetime as dt
import pickle
import random
from pathlib import Path
from typing import Any, Dict, Optional
from zoneinfo import ZoneInfo

import numpy as np

from descent_pyg.data import amelia_compat
from descent_pyg.data.criticality import AGENT_SCORE_NAMES, SCENE_SCORE_NAMES
from descent_pyg.data.scene_index import Scene, SceneIndex

TIMEZONES = {"KBOS": "America/New_York", "KDCA": "America/New_York", "KEWR": "America/New_York",
             "KJFK": "America/New_York", "KLAX": "America/Los_Angeles", "KMDW": "America/Chicago",
             "KMSY": "America/Chicago", "KSEA": "America/Los_Angeles", "KSFO": "America/Los_Angeles",
             "PANC": "America/Anchorage"}


def time_meta(icao: str, unix_start: int, unix_epoch: int) -> Dict[str, Any]:
    """Amelia ``time_meta``: timezone, ``unix_epoch``, UTC and local ISO time of the file start."""
    tz = TIMEZONES.get(icao.upper(), "UTC")
    start = dt.datetime.fromtimestamp(unix_start, tz=dt.timezone.utc)
    return {"timezone": tz, "unix_epoch": int(unix_epoch), "utc_iso": start.isoformat(),
            "local_iso": start.astimezone(ZoneInfo(tz)).isoformat()}


def random_order(valid: np.ndarray, rng: random.Random) -> np.ndarray:
    """Valid agents shuffled, then invalid ones shuffled, as the reference draws them. ``[N] -> [N]``."""
    idx = np.arange(valid.shape[0])
    first, rest = idx[valid].tolist(), idx[~valid].tolist()
    rng.shuffle(first)
    rng.shuffle(rest)
    return np.asarray(first + rest, dtype=np.int64)


def sorted_order(scores: np.ndarray) -> np.ndarray:
    """Descending order, ties to the higher index (portable form of the reference's). ``[N] -> [N]``."""
    return np.argsort(scores, kind="stable")[::-1]


def scene_record(scene: Scene, scenario_id: int, unix_start: int, rng: random.Random,
                 compat: bool = False) -> Dict[str, Any]:
    """One scene as Amelia's pickle dict (keys and dtypes of §3; ``meta`` as in §5)."""
    order = amelia_compat.agent_order if compat else sorted_order
    meta = {"agent_scores": {name: scene.scores[:, k].copy() for k, name in enumerate(AGENT_SCORE_NAMES)},
            "agent_order": {"random": random_order(scene.valid.astype(bool), rng),
                            "interactive": order(scene.scores[:, 1]), "critical": order(scene.scores[:, 2])},
            "scene_scores": {name: scene.scene_scores[name] for name in SCENE_SCORE_NAMES}}
    return {"scenario_id": f"{scenario_id:06d}", "num_agents": scene.num_agents, "airport_id": scene.icao.lower(),
            "agent_sequences": scene.seq.astype(np.float64), "agent_ids": [int(a) for a in scene.agent_ids],
            "agent_types": [int(t) for t in scene.agent_types], "agent_masks": scene.mask.astype(bool),
            "agent_valid": scene.valid.astype(bool),
            "time_meta": time_meta(scene.icao, unix_start, scene.unix_epoch), "meta": meta}


def export_amelia(index: SceneIndex, out_dir: Path, seed: int = 42, limit: Optional[int] = None) -> Dict[str, int]:
    """Write every scene (or the first ``limit``) of the index; returns counts of pickles and blacklisted files."""
    rng = random.Random(seed)
    visit = list(range(len(index.paths)))
    rng.shuffle(visit)  # the reference shuffles its file list with the seeded generator first
    rank = np.empty(len(visit), dtype=np.int64)
    rank[visit] = np.arange(len(visit))
    root = Path(out_dir) / "proc_full_scenes"
    written: Dict[int, int] = {}
    n = len(index) if limit is None else min(limit, len(index))
    for i in np.argsort(rank[index.scene_file[:n]], kind="stable").tolist():
        fi = int(index.scene_file[i])
        tf = index.track(fi)
        k = written.get(fi, 0)
        rec = scene_record(index.scene(i), k, tf.unix_start, rng, index.cfg.amelia_compat)
        folder = root / tf.icao.lower() / tf.stem
        folder.mkdir(parents=True, exist_ok=True)
        with open(folder / f"{k:06d}_n-{rec['num_agents']}.pkl", "wb") as fh:
            pickle.dump(rec, fh, protocol=pickle.HIGHEST_PROTOCOL)
        written[fi] = k + 1
    empty = [index.paths[fi] for fi in range(len(index.paths)) if not np.any(index.scene_file == fi)]
    for path in empty:
        bl = root / "blacklist" / f"{path.stem.split('_')[0].lower()}.txt"
        bl.parent.mkdir(parents=True, exist_ok=True)
        with open(bl, "a") as fh:
            fh.write(path.stem + "\n")
    return {"pickles": int(sum(written.values())), "blacklisted": len(empty)}
