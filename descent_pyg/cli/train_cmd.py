"""``descent train --config C [--resume] [--set key=value ...]`` (also under ``torchrun``)."""

from __future__ import annotations

import argparse
import json

import yaml

from descent_pyg.core.config import load_config
from descent_pyg.core.errors import DescentInputError


def parse_overrides(items: list) -> dict:
    """``["train.lr=1e-3", ...]`` -> ``{"train.lr": 0.001}`` (values parsed as YAML scalars)."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise DescentInputError(f"override must look like key=value, got {item!r}", field="--set")
        key, value = item.split("=", 1)
        out[key.strip()] = yaml.safe_load(value)
    return out


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train DESCENT from a YAML config (single process or torchrun DDP)")
    p.add_argument("--config", required=True,
                   help="experiment YAML: a path, or a shipped config such as configs/cpu/quickstart.yaml")
    p.add_argument("--resume", action="store_true", help="continue from <out_dir>/last.pt when it exists")
    p.add_argument("--out", default=None, help="output folder (default: train.out_dir)")
    p.add_argument("--data-root", default=None, help="data root (default: data.data_root)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from descent_pyg.training.run import run_training

    overrides = parse_overrides(args.set)
    if args.data_root:
        overrides["data.data_root"] = args.data_root
    cfg = load_config(args.config, overrides)
    record = run_training(cfg, out_dir=args.out, resume=args.resume)
    print(json.dumps(record, sort_keys=True))
    return 0
