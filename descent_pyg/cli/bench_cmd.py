"""``descent bench latency --agents 32 64 128 [--json]`` and ``descent bench train --batch-size 128``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="benchmarks (latency, training throughput)")
    bsub = p.add_subparsers(dest="bench", required=True)
    lat = bsub.add_parser("latency", help="forward latency for batches of focal agents with PRS context")
    lat.add_argument("--agents", type=int, nargs="+", default=[32, 64, 128])
    lat.add_argument("--data-root", default=None, help="data root (default: simulate one hour at --airport)")
    lat.add_argument("--airport", default="KMDW")
    lat.add_argument("--repeats", type=int, default=20)
    lat.add_argument("--device", default="cpu")
    lat.add_argument("--config", default=None, help="experiment YAML (default: paper settings)")
    lat.add_argument("--json", action="store_true")
    lat.set_defaults(func=run_latency)
    tr = bsub.add_parser("train", help="training samples per second on real scene batches")
    tr.add_argument("--batch-size", type=int, default=128)
    tr.add_argument("--steps", type=int, default=3)
    tr.add_argument("--data-root", default=None)
    tr.add_argument("--airport", default="KMDW")
    tr.add_argument("--config", default=None, help="experiment YAML (default: paper settings)")
    tr.set_defaults(func=run_train)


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
