"""``descent maps list|stats|render``: the airport registry and the airfield maps."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from descent_pyg.core.airports import AIRPORTS, get_airport, parse_airports
from descent_pyg.core.config import MapConfig


def _cfg(args: argparse.Namespace) -> MapConfig:
    return MapConfig(cache_dir=args.cache_dir) if args.cache_dir else MapConfig()


def cmd_list(args: argparse.Namespace) -> int:
    for icao in AIRPORTS:
        ap = get_airport(icao)
        row = {"airport": icao, "ref_lat": ap.ref_lat, "ref_lon": ap.ref_lon, "max_alt_ft": ap.max_alt_ft,
               "fence_vertices": int(sum(len(f) for f in ap.fences))}
        print(json.dumps(row) if args.json else f"{icao}  ref ({ap.ref_lat:.6f}, {ap.ref_lon:.6f})  "
              f"max alt {ap.max_alt_ft:.0f} ft  fence {row['fence_vertices']} vertices")
    return 0


def cmd_stats(args: argparse.Namespace) -> int:
    from descent_pyg.core.config import SamplerConfig
    from descent_pyg.maps.airfield import load_airfield
    from descent_pyg.maps.stats import airfield_stats
    from descent_pyg.sampling.stats import prs_stats

    for icao in parse_airports(args.airport):
        af = load_airfield(icao, args.data_root, _cfg(args), use_cache=not args.no_cache)
        st = airfield_stats(af)
        st["prs"] = prs_stats(af, SamplerConfig(), use_cache=not args.no_cache)
        if args.json:
            print(json.dumps(st), flush=True)
        else:
            print(f"{st['airport']}: {st['num_segments']} segments {st['by_type']}, runways {st['runway_names']}, "
                  f"{st['num_succ_edges']} succ edges, build {st['build_seconds']} s (cached {st['cached']}); "
                  f"PRS size mean {st['prs']['mean']} median {st['prs']['median']} p95 {st['prs']['p95']} "
                  f"max {st['prs']['max']} ({st['prs']['fraction_of_map']:.1%} of map), "
                  f"precompute {st['prs']['precompute_seconds']} s")
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from descent_pyg.maps.airfield import load_airfield
    from descent_pyg.maps.stats import render_airfield

    icao = parse_airports(args.airport)[0]
    out = render_airfield(load_airfield(icao, args.data_root, _cfg(args)), Path(args.out))
    print(json.dumps({"airport": icao, "out": str(out)}))
    return 0


def register(subparsers: "argparse._SubParsersAction") -> None:
    """Add ``maps`` with its sub-subcommands, each setting ``func``."""
    parser = subparsers.add_parser("maps", help="airport registry and airfield maps")
    sub = parser.add_subparsers(dest="maps_command", required=True)
    p = sub.add_parser("list", help="registry airports")
    p.add_argument("--json", action="store_true", help="one JSON object per airport per line")
    p.set_defaults(func=cmd_list)
    for name, func, helptext in (("stats", cmd_stats, "segment graph statistics"), ("render", cmd_render, "draw a map")):
        p = sub.add_parser(name, help=helptext)
        p.add_argument("--airport", default="all" if name == "stats" else "KSFO", help="ICAO code, list or 'all'")
        p.add_argument("--data-root", default=None, help="Amelia data root (semantic_graph.pkl + limits.json)")
        p.add_argument("--cache-dir", default=None,
                       help="map cache folder (default $DESCENT_CACHE, else ~/.cache/descent_pyg)")
        p.set_defaults(func=func)
    stats = sub.choices["stats"]
    stats.add_argument("--json", action="store_true", help="one JSON object per airport per line")
    stats.add_argument("--no-cache", action="store_true", help="rebuild, do not read or write the cache")
    sub.choices["render"].add_argument("--out", required=True, help="output PNG")
