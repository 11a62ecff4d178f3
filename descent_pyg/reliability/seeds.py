"""Valid seed files for the fuzzer, one per input kind, written by the project's own writers.

Seeds: a simulated trajectory CSV (cut to its first frames), a shipped OSM map (gunzipped), the
simulator's ``semantic_graph.pkl`` and ``limits.json``, a YAML experiment config, a tiny checkpoint, and
the live feed's two formats (:mod:`descent_pyg.reliability.feed_seeds`).
"""

from __future__ import annotations

import gzip
import logging
from pathlib import Path
from typing import Dict

import yaml

from descent_pyg.core.config import Config
from descent_pyg.maps.osm import shipped_map_path
from descent_pyg.reliability.feed_seeds import write_feed_seeds
from descent_pyg.reliability.kinds import SEED_AIRPORT
from descent_pyg.sim.simulate import simulate
from descent_pyg.training.checkpoints import save_checkpoint
from descent_pyg.training.run import build_model

log = logging.getLogger(__name__)

SEED_FRAMES = 300
TINY_MODEL = {"hidden_dim": 8, "num_heads": 2, "motion_layers": 1, "scene_layers": 1, "decoder_depth": 1}


def tiny_config_dict(data_root: str = "data/sim") -> Dict:
    """A small but complete experiment configuration (nested dict, as in a YAML file)."""
    return {"data": {"data_root": data_root, "airports": [SEED_AIRPORT], "scene_stride": 200, "max_scenes_per_split": 16},
            "model": dict(TINY_MODEL),
            "sampler": {"forward_depth": {"taxiway": 4, "runway": 4, "hold_line": 4}, "backward_depth": 1},
            "train": {"batch_size": 8, "max_epochs": 3, "num_workers": 0, "lr": 0.001}}


def _cut_csv(text: str, frames: int) -> str:
    """Keep the header and the rows of the first ``frames`` distinct Frame values."""
    lines = text.splitlines()
    out, seen = [lines[0]], set()
    for line in lines[1:]:
        frame = line.split(",", 1)[0]
        if frame not in seen and len(seen) == frames:
            break
        seen.add(frame)
        out.append(line)
    return "\n".join(out) + "\n"


def make_seed_files(work_dir: Path, seed: int = 0) -> Dict[str, Path]:
    """Write one valid file per kind under ``work_dir``; returns ``{kind: path}`` (see :data:`~descent_pyg.reliability.kinds.KINDS`)."""
    work_dir = Path(work_dir)
    root = work_dir / "sim"
    report = simulate([SEED_AIRPORT], hours=1, days=1, start_date="2023-01-01", seed=seed, out_root=root)
    csv_path = report.files[SEED_AIRPORT][0]
    seeds_dir = work_dir / "seeds"
    seeds_dir.mkdir(parents=True, exist_ok=True)
    paths = {"csv": seeds_dir / csv_path.name, "osm": seeds_dir / f"{SEED_AIRPORT.lower()}.osm",
             "pkl": seeds_dir / "semantic_graph.pkl", "limits": seeds_dir / "limits.json",
             "yaml": seeds_dir / "config.yaml", "checkpoint": seeds_dir / "last.pt"}
    paths["csv"].write_text(_cut_csv(csv_path.read_text(), SEED_FRAMES))
    paths["osm"].write_bytes(gzip.decompress(shipped_map_path(SEED_AIRPORT).read_bytes()))
    icao = SEED_AIRPORT.lower()
    paths["pkl"].write_bytes((root / "graph_data_a10v01os" / icao / "semantic_graph.pkl").read_bytes())
    paths["limits"].write_bytes((root / "assets" / icao / "limits.json").read_bytes())
    cfg_dict = tiny_config_dict(str(root))
    paths["yaml"].write_text(yaml.safe_dump(cfg_dict, sort_keys=True))
    cfg = Config.from_dict(cfg_dict)
    model = build_model(cfg)
    save_checkpoint(paths["checkpoint"], {"model": model.state_dict(), "config": cfg.to_dict(), "epoch": 1,
                                          "airports": [SEED_AIRPORT], "metrics": {"val/loss": 1.0}})
    (seeds_dir / "feed").mkdir(exist_ok=True)
    paths.update(write_feed_seeds(paths["csv"], seeds_dir / "feed"))
    log.info("fuzz seeds written to %s", seeds_dir)
    return paths
