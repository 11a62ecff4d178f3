"""``descent bench latency --agents 32 64 128 [--json]``, ``descent bench train --batch-size 128``,
``descent bench live --agents 10 20 40`` and ``descent bench scenes --data-root R --airport KSFO --amelia-scenes DIR``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="benchmarks (latency, training throughput)")
    bsub = p.add_subparsers(dest="bench", required=True)
    lat = bsub.add_parser("latency", help="forward latency for batches of focal agents with PRS context")
    lat.add_argument("--agents", type=int, nargs="+", default=[32, 64, 128], help="focal agents per batch, one row each")
    lat.add_argument("--data-root", default=None, help="data root (default: simulate one hour at --airport)")
    lat.add_argument("--airport", default="KMDW", help="ICAO code (default KMDW)")
    lat.add_argument("--repeats", type=int, default=20, help="timed forward passes per row")
    lat.add_argument("--device", default="cpu", help="torch device (default cpu)")
    lat.add_argument("--config", default=None, help="experiment YAML (default: paper settings)")
    lat.add_argument("--json", action="store_true", help="print JSON instead of text")
    lat.set_defaults(func=run_latency)
    tr = bsub.add_parser("train", help="training samples per second on real scene batches")
    tr.add_argument("--batch-size", type=int, default=128, help="scenes per training step")
    tr.add_argument("--steps", type=int, default=3, help="timed training steps")
    tr.add_argument("--data-root", default=None, help="data root (default: simulate one hour at --airport)")
    tr.add_argument("--airport", default="KMDW", help="ICAO code (default KMDW)")
    tr.add_argument("--config", default=None, help="experiment YAML (default: paper settings)")
    tr.set_defaults(func=run_train)
    register_live(bsub)
    register_scenes(bsub)


def register_scenes(bsub: argparse._SubParsersAction) -> None:
    sc = bsub.add_parser("scenes", help="whole-process descent scenes against AmeliaScenes' SceneProcessor, side by side")
    sc.add_argument("--data-root", required=True, help="Amelia-layout root with the airport's CSVs, limits.json and pickle")
    sc.add_argument("--airport", required=True, help="ICAO code")
    sc.add_argument("--skip", type=int, default=1, help="window stride of both (default 1)")
    sc.add_argument("--repeats", type=int, default=3, help="runs of each, interleaved (medians reported)")
    sc.add_argument("--amelia-scenes", default=None, metavar="DIR",
                    help="an AmeliaScenes checkout (without it only descent scenes is timed)")
    sc.add_argument("--amelia-python", default=None, metavar="PY",
                    help="interpreter with AmeliaScenes' requirements (default: this one)")
    sc.add_argument("--json", action="store_true", help="print JSON instead of the markdown table")
    sc.set_defaults(func=run_scenes_bench)


def run_scenes_bench(args: argparse.Namespace) -> int:
    from descent_pyg.data.bench_amelia import bench_scenes_vs_amelia

    res = bench_scenes_vs_amelia(Path(args.data_root), args.airport, args.skip, args.repeats,
                                 Path(args.amelia_scenes) if args.amelia_scenes else None, args.amelia_python)
    if args.json:
        print(json.dumps(res, sort_keys=True))
        return 0
    print(f"{res['airport']}, skip {res['skip']}, {res['repeats']} runs each, scenes {res['scenes']}")
    print("| process | wall median | CPU median |\n|---|---|---|")
    for tool in ("descent", "amelia"):
        if tool in res:
            print(f"| {tool} | {res[tool]['wall_s']:.2f} s | {res[tool]['cpu_s']:.2f} s |")
    if "ratio_wall" in res:
        print(f"AmeliaScenes / descent: {res['ratio_wall']:.1f}x wall, {res['ratio_cpu']:.1f}x CPU")
    return 0


def register_live(bsub: argparse._SubParsersAction) -> None:
    lv = bsub.add_parser("live", help="per-tick latency of the live path (scenes, predictor, alerts) for N agents")
    lv.add_argument("--agents", type=int, nargs="+", default=[10, 20, 40], help="agents per tick, one row each")
    lv.add_argument("--configs", nargs="+", default=["cpu/quickstart.yaml", "paper/default.yaml"],
                    help="experiment YAMLs (paths or shipped config names), each built untrained")
    lv.add_argument("--checkpoint", default=None, help="also time this trained checkpoint")
    lv.add_argument("--data-root", default=None, help="recorded root (default: simulate one hour at --airport)")
    lv.add_argument("--airport", default="KSFO", help="ICAO code (default KSFO)")
    lv.add_argument("--repeats", type=int, default=10, help="timed ticks per row")
    lv.add_argument("--window-s", type=int, default=3600, help="seconds of the first CSV the tick windows come from")
    lv.add_argument("--context-agents", type=int, nargs="+", default=[16],
                    help="most agents in each agent's scene, the nearest (0: every agent); one row per value")
    lv.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    lv.add_argument("--serve", action="store_true",
                    help="also time each tick with the live display publishing it to a reading client (side by side)")
    lv.add_argument("--json", action="store_true", help="print JSON instead of the markdown table")
    lv.set_defaults(func=run_live_bench)


def run_live_bench(args: argparse.Namespace) -> int:
    import torch

    from descent_pyg.core.config import load_config
    from descent_pyg.live.bench import bench_live, untrained
    from descent_pyg.training.evaluate import model_from_checkpoint

    torch.set_num_threads(args.threads)
    models = {Path(c).stem + " (untrained)": untrained(load_config(c)) for c in args.configs}
    if args.checkpoint:
        models[Path(args.checkpoint).name] = model_from_checkpoint(Path(args.checkpoint))
    res = bench_live(args.agents, models, Path(args.data_root) if args.data_root else None, args.airport.upper(),
                     args.repeats, args.window_s, args.context_agents, serve=args.serve)
    if args.json:
        print(json.dumps(res, sort_keys=True))
        return 0
    print(f"{res['airport']}: busiest recorded second {res['busiest_second_agents']} agents, {args.threads} thread(s)")
    print("| model | agents | seconds pooled | context agents | tick median | tick p95 | p95 / 1 s tick |\n"
          "|---|---|---|---|---|---|---|")
    for r in res["rows"]:
        print(f"| {r['model']} | {r['agents']} | {r['seconds_pooled']} | {r['context_agents'] or 'all'} | "
              f"{r['tick_median_s']:.3f} s | "
              f"{r['tick_p95_s']:.3f} s | {r['ratio_to_tick_p95']:.2f} |")
    if args.serve:
        print("\n| model | agents | tick median | with --serve | ratio | p95 | p95 with --serve |\n|---|---|---|---|---|---|---|")
        for r in res["rows"]:
            print(f"| {r['model']} | {r['agents']} | {r['tick_median_s']:.3f} s | {r['serve_tick_median_s']:.3f} s | "
                  f"{r['serve_ratio_median']:.3f} | {r['tick_p95_s']:.3f} s | {r['serve_tick_p95_s']:.3f} s |")
    return 0


def run_latency(args: argparse.Namespace) -> int:
    from descent_pyg.core.config import Config, load_config
    from descent_pyg.reports.latency import bench_latency

    cfg = load_config(args.config) if args.config else Config()
    res = bench_latency(args.agents, Path(args.data_root) if args.data_root else None, args.airport.upper(),
                        args.repeats, device=args.device, cfg=cfg)
    if args.json:
        print(json.dumps(res, sort_keys=True))
    else:
        print(f"device {res['device']}, {res['parameters']} parameters, sample build {res['sample_build_ms']:.2f} ms")
        for r in res["rows"]:
            print(f"{r['focal_agents']:4d} focal agents: sparse {r['transformer_conv_ms']:.1f} ms, dense "
                  f"{r['dense_attention_ms']:.1f} ms (x{r['dense_over_sparse']:.2f}), {r['tokens_per_scene']:.0f} tokens/scene")
    return 0


def run_train(args: argparse.Namespace) -> int:
    from descent_pyg.core.config import Config, load_config
    from descent_pyg.reports.latency import bench_train

    cfg = load_config(args.config) if args.config else Config()
    res = bench_train(args.batch_size, args.steps, Path(args.data_root) if args.data_root else None, args.airport.upper(), cfg)
    print(json.dumps(res, sort_keys=True))
    return 0
