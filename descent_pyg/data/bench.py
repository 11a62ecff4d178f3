"""Benchmark of the CSV -> scene index step (validity and criticality included).

``python -m descent_pyg.data.bench [CSV ...]`` times each file (a synthetic hour-file when none is given)
and prints JSON with the median seconds per file.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from descent_pyg.core.airports import get_airport
from descent_pyg.core.config import SceneConfig
from descent_pyg.core.keys import KNOTS_TO_MPS
from descent_pyg.data.amelia_csv import COLUMNS, read_track_file
from descent_pyg.data.scene_index import SceneIndex

SYNTH_ICAO = "KBOS"
SYNTH_UNIX = 1672531200


def write_synthetic_hour_file(path: Path, n_agents: int = 15, n_frames: int = 3600, seed: int = 0,
                              icao: str = SYNTH_ICAO) -> Path:
    """Write an Amelia CSV with ``n_agents`` concurrent agents moving on straight lines.

    Each agent keeps its slot for the whole hour but is replaced by a new track ID every 600-1200 s
    (so IDs turn over as in real data); about 10 % of the rows are ``[INT]``.
    """
    rng = np.random.default_rng(seed)
    frame = get_airport(icao).frame
    rows: List[str] = [",".join(COLUMNS)]
    t = np.arange(n_frames)
    for slot in range(n_agents):
        cuts = np.sort(rng.choice(np.arange(600, max(n_frames, 601)), size=max(n_frames // 900, 1), replace=False))
        for k, (lo, hi) in enumerate(zip(np.r_[0, cuts], np.r_[cuts, n_frames])):
            if hi <= lo:
                continue
            tt = t[lo:hi] - lo
            speed_kt = rng.uniform(0, 30) if slot % 4 else 0.0
            head = rng.uniform(0, 2 * np.pi)
            x0, y0 = rng.uniform(-1.5, 1.5, size=2)
            x = x0 + np.cos(head) * speed_kt * KNOTS_TO_MPS * tt / 1000.0
            y = y0 + np.sin(head) * speed_kt * KNOTS_TO_MPS * tt / 1000.0
            lat, lon = frame.xy_km_to_latlon(x, y)
            rng_km, brg = np.hypot(x, y), np.arctan2(y, x)
            interp = np.where(rng.random(tt.size) < 0.1, "[INT]", "[ORG]")
            agent_id = 1000 + slot * 100 + k
            typ = 0.0 if slot % 3 else 1.0
            for j in range(tt.size):
                rows.append(f"{lo + j},{agent_id},{10.0:.1f},{speed_kt:.3f},{np.degrees(head) % 360:.3f},"
                            f"{lat[j]:.7f},{lon[j]:.7f},{rng_km[j]:.6f},{brg[j]:.6f},{typ},{interp[j]},"
                            f"{x[j]:.6f},{y[j]:.6f}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(rows) + "\n")
    return path


def bench_scene_index(paths: Sequence[Path], hold_lines_km: Optional[np.ndarray] = None,
                      repeats: int = 3, cfg: Optional[SceneConfig] = None) -> Dict[str, object]:
    """Time read + index (validity, criticality) per file; median over ``repeats`` runs of each file."""
    cfg = cfg or SceneConfig()
    hold = np.zeros((0, 2)) if hold_lines_km is None else hold_lines_km
    per_file, cpu_per_file, scenes = [], [], []
    for path in paths:
        times, cpu = [], []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            index = SceneIndex.build([read_track_file(Path(path), None)], cfg, hold)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        per_file.append(statistics.median(times))
        cpu_per_file.append(statistics.median(cpu))
        scenes.append(len(index))
    return {"files": len(per_file), "median_s_per_file": statistics.median(per_file),
            "median_cpu_s_per_file": statistics.median(cpu_per_file), "per_file_s": per_file,
            "scenes_per_file": scenes}


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("csv", nargs="*", type=Path)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        paths = args.csv or [write_synthetic_hour_file(Path(tmp) / f"{SYNTH_ICAO}_1_{SYNTH_UNIX}.csv")]
        print(json.dumps(bench_scene_index(paths, repeats=args.repeats), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
