"""``descent inspect``: statistics, picture and GraphML of one scene's context subgraph.

Picks the scene by ``--file/--frame/--agent`` (Frame value at the last history step) or, without them,
the airport's most critical scene (highest scene critical score) and its most critical valid agent.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Optional, Tuple

import numpy as np

from descent_pyg.core.errors import DescentInputError
from descent_pyg.data.criticality import scoring_hold_lines_km

SAMPLER_NAMES = ("prs", "radius", "topk")


def locate_scene(index, hist_len: int, file: Optional[str], frame: Optional[int],
                 agent: Optional[int]) -> Tuple[int, int, str]:
    """``(scene id, focal row, how it was chosen)`` in ``index``.

    Raises:
        DescentInputError: unknown file, no scene ending its history at ``frame``, agent not in it.
    """
    if file is None and frame is None and agent is None:
        if len(index.scene_scores) == 0:
            raise DescentInputError("the airport has no scenes", field="airport")
        sid = int(np.argmax(index.scene_scores[:, 3]))
        lo, hi = int(index.ptr[sid]), int(index.ptr[sid + 1])
        score = np.where(index.agent_valid[lo:hi], index.agent_scores[lo:hi, 2], -np.inf)
        return sid, int(np.argmax(score)), "most critical scene, most critical valid agent"
    if file is None or frame is None or agent is None:
        raise DescentInputError("give all of --file, --frame and --agent, or none of them", field="file")
    names = [p.name for p in index.paths] + [p.stem for p in index.paths]
    if file not in names:
        raise DescentInputError(f"no track file {file!r} for this airport", file=file, field="file")
    fidx = names.index(file) % len(index.paths)
    frames = index.track(fidx).frames
    cand = np.flatnonzero(index.scene_file == fidx)
    ends = frames[index.scene_start[cand] + hist_len - 1]
    hit = cand[ends == frame]
    if len(hit) == 0:
        raise DescentInputError(f"no scene whose last history Frame is {frame}", file=file, field="frame")
    sid = int(hit[0])
    ids = index.scene(sid).agent_ids
    rows = np.flatnonzero(ids == agent)
    if len(rows) == 0:
        raise DescentInputError(f"agent {agent} not in the scene at Frame {frame} (present: {ids.tolist()})",
                                file=file, field="agent")
    return sid, int(rows[0]), "given"


def cmd_inspect(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from descent_pyg.core.airports import parse_airports
    from descent_pyg.core.config import Config
    from descent_pyg.data.scene_index import build_airport_index
    from descent_pyg.data.scene_items import AirportScenes, build_scene_items
    from descent_pyg.maps.airfield import load_airfield
    from descent_pyg.sampling.samplers import build_sampler
    from descent_pyg.viz.subgraph import plot_scenes, subgraph_stats, write_graphml

    icao = parse_airports(args.airport)[0]
    cfg = Config.from_dict({"data": {"data_root": str(args.data_root), "airports": [icao]},
                            "sampler": {"name": args.sampler}})
    af = load_airfield(icao, data_root=Path(args.data_root), cfg=cfg.maps)
    index = build_airport_index(Path(args.data_root), icao, cfg.scenes, scoring_hold_lines_km(Path(args.data_root), icao, af))
    sid, focal, how = locate_scene(index, cfg.scenes.hist_len, args.file, args.frame, args.agent)
    names = SAMPLER_NAMES if args.compare else (args.sampler,)
    part = AirportScenes(icao, af, build_sampler(af, cfg.sampler), index, np.array([sid]), np.array([focal]))
    scenes = {n: build_scene_items(part, [sid], [focal], cfg, build_sampler(af, replace(cfg.sampler, name=n)))[0]
              for n in names}
    out = Path(args.out)
    main = scenes[args.sampler] if args.sampler in scenes else scenes[names[0]]
    tag = f"{icao}_{Path(main.file).stem}_{main.frame}_{main.agent_id}"
    png = plot_scenes([(f"{n}: {scenes[n]['segment'].num_nodes} segments", d) for n, d in scenes.items()],
                      af.segments, out / f"{tag}.png")
    graphml = {n: str(write_graphml(d, out / f"{tag}_{n}.graphml")) for n, d in scenes.items()}
    result = {"airport": icao, "file": main.file, "frame": main.frame, "agent_id": main.agent_id, "chosen": how,
              "scene_critical_score": round(float(index.scene_scores[sid, 3]), 4),
              "samplers": {n: subgraph_stats(d, af.segments) for n, d in scenes.items()},
              "png": str(png), "graphml": graphml}
    print(json.dumps(result, indent=None if args.json else 2))
    return 0


def register(subparsers: "argparse._SubParsersAction") -> None:
    """Add ``inspect`` (sets ``func``)."""
    p = subparsers.add_parser("inspect", help="statistics, PNG and GraphML of one scene's context subgraph")
    p.add_argument("--data-root", required=True, help="Amelia-layout data root")
    p.add_argument("--airport", required=True, help="ICAO code")
    p.add_argument("--file", default=None, help="track CSV name (with or without .csv)")
    p.add_argument("--frame", type=int, default=None, help="Frame value at the last history step")
    p.add_argument("--agent", type=int, default=None, help="focal agent ID")
    p.add_argument("--sampler", default="prs", choices=SAMPLER_NAMES, help="context sampler of the main panel (default prs)")
    p.add_argument("--compare", action="store_true", help="PRS, radius and top-K side by side")
    p.add_argument("--out", required=True, help="output directory (PNG, GraphML)")
    p.add_argument("--json", action="store_true", help="compact one-line JSON")
    p.set_defaults(func=cmd_inspect)
