"""Write Amelia scene pickles (AMELIA_FORMAT.md §3) from a :class:`SceneIndex`.

Layout: ``OUT/proc_full_scenes/<icao>/<csv_stem>/NNNNNN_n-N.pkl`` (running index of written scenes per
file); files without scenes are listed in ``OUT/proc_full_scenes/blacklist/<icao>.txt``.
``meta.agent_order.random`` is drawn from a seeded generator (Amelia uses the unseeded global RNG).
"""

from __future__ import annotations

import datetime as dt
import pickle
from pathlib import Path
from typing import Any, Dict, Optional
from zoneinfo import ZoneInfo

import numpy as np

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


def scene_record(scene: Scene, scenario_id: int, unix_start: int, rng: np.random.Generator) -> Dict[str, Any]:
    """One scene as Amelia's pickle dict (keys and dtypes of §3; ``meta`` as in §5)."""
    crit = scene.scores[:, 2]
    valid_idx, invalid_idx = np.flatnonzero(scene.valid), np.flatnonzero(~scene.valid)
    order_random = np.concatenate([rng.permutation(valid_idx), rng.permutation(invalid_idx)])
    meta = {"agent_scores": {name: scene.scores[:, k].copy() for k, name in enumerate(AGENT_SCORE_NAMES)},
            "agent_order": {"random": order_random, "interactive": np.argsort(-scene.scores[:, 1], kind="stable"),
                            "critical": np.argsort(-crit, kind="stable")},
            "scene_scores": {name: scene.scene_scores[name] for name in SCENE_SCORE_NAMES}}
    return {"scenario_id": f"{scenario_id:06d}", "num_agents": scene.num_agents, "airport_id": scene.icao.lower(),
            "agent_sequences": scene.seq.astype(np.float64), "agent_ids": [int(a) for a in scene.agent_ids],
            "agent_types": [int(t) for t in scene.agent_types], "agent_masks": scene.mask.astype(bool),
            "agent_valid": scene.valid.astype(bool),
            "time_meta": time_meta(scene.icao, unix_start, scene.unix_epoch), "meta": meta}


def export_amelia(index: SceneIndex, out_dir: Path, seed: int = 42, limit: Optional[int] = None) -> Dict[str, int]:
    """Write every scene (or the first ``limit``) of the index; returns counts of pickles and blacklisted files."""
    rng = np.random.default_rng(seed)
    root = Path(out_dir) / "proc_full_scenes"
    written: Dict[int, int] = {}
    n = len(index) if limit is None else min(limit, len(index))
    for i in range(n):
        fi = int(index.scene_file[i])
        tf = index.track(fi)
        k = written.get(fi, 0)
        rec = scene_record(index.scene(i), k, tf.unix_start, rng)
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
