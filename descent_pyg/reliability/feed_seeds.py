"""Seed files of the live feed reader's fuzz kinds: a short Amelia CSV feed and the same reports as ADS-B JSON
lines (``feed_csv``, ``feed_adsb``), cut from the fuzzer's CSV seed."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Mapping

from descent_pyg.data.amelia_csv import parse_track_name

FEED_SEED_LINES = 120


def write_feed_seeds(csv_seed: Path, out_dir: Path, lines: int = FEED_SEED_LINES) -> Mapping[str, Path]:
    """A short Amelia CSV feed and the same reports as ADS-B JSON lines (``[ORG]`` rows only)."""
    rows = csv_seed.read_text().splitlines()
    header, body = rows[0], rows[1:lines + 1]
    csv_path = Path(out_dir) / csv_seed.name
    csv_path.write_text("\n".join([header] + body) + "\n")
    base = parse_track_name(csv_seed)[1]
    out = []
    for line in body:
        c = line.split(",")
        if c[10] != "[ORG]":
            continue
        alt = float(c[2])
        out.append(json.dumps({"timestamp": base + int(c[0]), "icao24": format(int(c[1]) & 0xFFFFFF, "06x"),
                               "latitude": float(c[5]), "longitude": float(c[6]), "altitude": alt,
                               "groundspeed": float(c[3]), "track": float(c[4]), "onground": alt <= 0.0,
                               "category": "C1" if float(c[9]) == 1.0 else "A3", "callsign": f"T{c[1][-4:]}"}))
    adsb_path = Path(out_dir) / "adsb_feed.jsonl"
    adsb_path.write_text("\n".join(out) + "\n")
    return {"feed_csv": csv_path, "feed_adsb": adsb_path}
