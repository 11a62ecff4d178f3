"""``descent calibrate --checkpoint C --data-root R [--out F.pt] [--split val]``.

Fits the mode-confidence temperatures of a checkpoint (one per speed band of the focal agent,
``model/mode_calibration.py``) on a split of a data root and writes the checkpoint with them. ``descent train``
does this on its own validation split when ``model.calibration_speeds_mps`` is set (off by default); this command
adds the calibration to any checkpoint, or re-fits it on other data (another airport's validation days, the real
Amelia-10 download).
The modes, and so every displacement metric, are unchanged; only the probabilities move.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from descent_pyg.core.config import Config
from descent_pyg.core.errors import DescentInputError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="fit a checkpoint's mode-probability temperatures on held-out scenes")
    p.add_argument("--checkpoint", required=True, help="checkpoint to calibrate (written by descent train)")
    p.add_argument("--data-root", required=True, help="Amelia-layout data root whose --split scenes to fit on")
    p.add_argument("--out", default=None, help="where to write the calibrated checkpoint (default: over --checkpoint)")
    p.add_argument("--split", default="val", choices=("train", "val", "test"),
                   help="the scenes to fit on (default val; test would score the figures on the fitting scenes)")
    p.add_argument("--speeds", type=float, nargs="*", default=None, metavar="MPS",
                   help="speed-band edges in m/s (default: the checkpoint's, or 1 15 where it has none)")
    p.add_argument("--batch-size", type=int, default=64, help="scenes per forward pass")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from descent_pyg.data.dataset import AmeliaSceneDataset
    from descent_pyg.model.mode_calibration import DEFAULT_SPEED_EDGES_MPS
    from descent_pyg.training.calibration import calibrate_into, load_for_calibration
    from descent_pyg.training.checkpoints import load_checkpoint, save_checkpoint
    from descent_pyg.training.evaluate import checkpoint_config
    from descent_pyg.training.run import build_model

    path = Path(args.checkpoint)
    if args.batch_size < 1:
        raise DescentInputError(f"--batch-size must be >= 1, got {args.batch_size}", field="--batch-size")
    ckpt = load_checkpoint(path)
    cfg = checkpoint_config(ckpt["config"], source=str(path))
    if cfg.model.calibration_speeds_mps is None or args.speeds is not None:
        speeds = list(args.speeds) if args.speeds is not None else list(DEFAULT_SPEED_EDGES_MPS)
        raw = cfg.to_dict()
        try:
            cfg = Config.from_dict({**raw, "model": {**raw["model"], "calibration_speeds_mps": speeds}})
        except DescentInputError as exc:
            raise DescentInputError(exc.message, field="--speeds") from None
    model = build_model(cfg)
    load_for_calibration(model, ckpt["model"], path)
    ds = AmeliaSceneDataset(cfg, args.split, data_root=Path(args.data_root))
    if len(ds) == 0:
        raise DescentInputError(f"no {args.split} scenes of {cfg.data.airports}", file=args.data_root)
    record = calibrate_into(ckpt, model, ds, args.batch_size)
    ckpt["config"] = cfg.to_dict()  # the keys of BEFORE_KEYS now written out, with the calibration's bands
    out = Path(args.out) if args.out else path
    save_checkpoint(out, ckpt)
    print(json.dumps({"checkpoint": str(out), "split": args.split, "data_root": str(args.data_root), **record}))
    return 0
