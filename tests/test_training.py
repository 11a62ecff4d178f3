"""Training loop, checkpoints, resume, evaluation CLI and DDP on a tiny simulated root (real code paths)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import yaml

from conftest import tiny_config_dict
from descent_pyg.core.config import Config
from descent_pyg.core.errors import DescentInputError
from descent_pyg.training.checkpoints import load_checkpoint
from descent_pyg.training.evaluate import checkpoint_config, model_from_checkpoint
from descent_pyg.training.run import run_training

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def trained(sim_root_4days, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    d = tiny_config_dict(sim_root_4days, out)
    d["train"]["cache_scenes"] = 1000  # the second epoch reads the cached graphs
    d["model"]["calibration_speeds_mps"] = [1.0, 15.0]  # off by default: fitted after training when set
    cfg = Config.from_dict(d)
    record = run_training(cfg)
    return cfg, out, record


def test_run_writes_checkpoints_and_log(trained):
    cfg, out, record = trained
    assert record["epoch"] == 2
    for name in ("best.pt", "last.pt", "log.jsonl"):
        assert (out / name).is_file()
    rows = [json.loads(x) for x in (out / "log.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rows] == [1, 2]
    assert all(torch.isfinite(torch.tensor(r["train/loss"])) for r in rows)
    ckpt = load_checkpoint(out / "last.pt")
    assert set(ckpt) >= {"model", "optimizer", "scheduler", "epoch", "config", "metrics"}
    assert ckpt["config"]["model"]["hidden_dim"] == 16


def test_checkpoint_alone_rebuilds_model(trained):
    _, out, _ = trained
    model, cfg = model_from_checkpoint(out / "best.pt")
    state = load_checkpoint(out / "best.pt")["model"]
    assert all(torch.equal(model.state_dict()[k], v) for k, v in state.items())
    assert cfg.model.hidden_dim == 16


def test_resume_continues_from_last_epoch(trained, tmp_path):
    cfg, out, _ = trained
    cfg.train.out_dir = str(tmp_path)
    (tmp_path / "last.pt").write_bytes((out / "last.pt").read_bytes())
    cfg.train.max_epochs = 3
    record = run_training(cfg, resume=True)
    assert record["epoch"] == 3
    assert [json.loads(x)["epoch"] for x in (tmp_path / "log.jsonl").read_text().splitlines()] == [3]


def test_resume_at_the_lr_floor_trains_no_further(trained, tmp_path):
    """A converged run (lr at ``train.min_lr``) that is resumed with a larger epoch cap stays where it stopped."""
    cfg, out, _ = trained
    cfg.train.out_dir = str(tmp_path)
    (tmp_path / "last.pt").write_bytes((out / "last.pt").read_bytes())
    cfg.train.max_epochs = 5
    cfg.train.min_lr = json.loads((out / "log.jsonl").read_text().splitlines()[-1])["lr"]
    record = run_training(cfg, resume=True)
    assert record["epoch"] == 2
    assert not (tmp_path / "log.jsonl").exists()


def test_corrupted_checkpoint_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(DescentInputError, match="bad.pt"):
        load_checkpoint(bad)


def test_evaluate_cli_json_and_export(trained, sim_root_4days, tmp_path):
    _, out, _ = trained
    npz = tmp_path / "pred.npz"
    proc = subprocess.run([sys.executable, "-m", "descent_pyg.cli.main", "evaluate", "--checkpoint", str(out / "best.pt"),
                           "--data-root", str(sim_root_4days), "--airport", "KMDW", "--focal", "random", "critical",
                           "--json", "--export-predictions", str(npz)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    res = json.loads(proc.stdout)
    for strategy in ("random", "critical"):
        node = res["KMDW"][strategy]
        assert node["count"] > 0
        for key in ("xy_2d/ade@20", "xy_2d/fde@50", "amelia_xyz/fde@50", "miss@50", "off_map"):
            assert key in node and node[key] == node[key]
    import numpy as np

    z = np.load(npz)
    n = len(z["airport"])
    assert z["loc"].shape[:2] == (n, 4) and z["gt"].shape == (n, 50, 3) and z["mask"].shape == (n, 50)
    assert z["hist"].shape == (n, 10, 2) and z["hist_mask"].shape == (n, 10) and bool(z["hist_mask"][:, -1].all())
    # The focal agent's own frame: its last history point is the origin.
    assert np.abs(z["hist"][:, -1]).max() < 1e-3
    assert set(z["focal"].tolist()) == {"random", "critical"}
    capped = subprocess.run([sys.executable, "-m", "descent_pyg.cli.main", "evaluate", "--checkpoint", str(out / "best.pt"),
                             "--data-root", str(sim_root_4days), "--focal", "random", "--json", "--max-scenes", "3"],
                            capture_output=True, text=True, timeout=300)
    assert capped.returncode == 0, capped.stderr[-2000:]
    assert json.loads(capped.stdout)["KMDW"]["random"]["count"] == 3


def test_evaluate_cli_plots(trained, sim_root_4days, tmp_path):
    """``descent evaluate --plots DIR``: one PNG per drawn sample (six, or fewer scenes), named after its agent."""
    _, out, _ = trained
    plots = tmp_path / "plots"
    proc = subprocess.run([sys.executable, "-m", "descent_pyg.cli.main", "evaluate", "--checkpoint", str(out / "best.pt"),
                           "--data-root", str(sim_root_4days), "--focal", "random", "--max-scenes", "4", "--json",
                           "--plots", str(plots)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert json.loads(proc.stdout)["KMDW"]["random"]["count"] == 4
    pngs = sorted(plots.glob("pred_*_KMDW_*.png"))
    assert [p.name[:8] for p in pngs] == [f"pred_{i:03d}" for i in range(4)]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000 for p in pngs)


def test_train_cli_out_data_root_set_and_resume(sim_root_4days, tmp_path):
    """``descent train --config --out --data-root --set`` then ``--resume`` with a larger ``--set train.max_epochs``:
    the second run continues from the first one's ``last.pt`` (epochs 1, then 2 in one log) instead of restarting."""
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(tiny_config_dict(tmp_path / "not_there", tmp_path / "not_used")))
    out = tmp_path / "run"
    base = [sys.executable, "-m", "descent_pyg.cli.main", "train", "--config", str(config), "--out", str(out),
            "--data-root", str(sim_root_4days), "--set", "data.max_scenes_per_split=8"]
    first = subprocess.run(base + ["--set", "train.max_epochs=1"], capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr[-3000:]
    assert json.loads(first.stdout.strip().splitlines()[-1])["epoch"] == 1
    assert load_checkpoint(out / "last.pt")["config"]["data"]["data_root"] == str(sim_root_4days)
    second = subprocess.run(base + ["--set", "train.max_epochs=2", "--resume"], capture_output=True, text=True,
                            timeout=300)
    assert second.returncode == 0, second.stderr[-3000:]
    assert "resumed from" in second.stderr and json.loads(second.stdout.strip().splitlines()[-1])["epoch"] == 2
    assert [json.loads(line)["epoch"] for line in (out / "log.jsonl").read_text().splitlines()] == [1, 2]
    assert not (tmp_path / "not_used").exists()


def test_selection_probe_tool_on_a_trained_route_checkpoint(trained, sim_root_4days):
    """tools/selection_probe.py in a subprocess: every class, every policy; no choice of k modes beats all
    candidates."""
    _, out, _ = trained
    proc = subprocess.run([sys.executable, str(REPO / "tools" / "selection_probe.py"), "--checkpoint", str(out / "best.pt"),
                           "--data-root", str(sim_root_4days), "--max-scenes", "16", "--json"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    res = json.loads(proc.stdout)
    assert res["all"]["coverage"]["count"] == sum(res[c]["coverage"]["count"] for c in res if c != "all") > 0
    for row in res.values():
        best = row["all_candidates"]
        for policy in ("top_k", "nms", "coverage"):
            assert best["min_fde"] <= row[policy]["min_fde"] + 1e-6
            assert best["lateral_hit"] >= row[policy]["lateral_hit"] - 1e-9


def test_checkpoints_from_before_branch_reachability_keep_their_routes(trained):
    """A checkpoint config without ``routes.reach_brake_mps2`` (written before the pruning existed) is read with the
    pruning off, so its figures reproduce; one that has the key keeps its value."""
    _, out, _ = trained
    raw = load_checkpoint(out / "best.pt")["config"]
    assert checkpoint_config(raw, "new").routes.reach_brake_mps2 == Config().routes.reach_brake_mps2
    old = {**raw, "routes": {k: v for k, v in raw["routes"].items() if not k.startswith("reach_")}}
    cfg = checkpoint_config(old, "old")
    assert cfg.routes.reach_brake_mps2 is None and cfg.routes.reach_band_mps == Config().routes.reach_band_mps
    assert "reach_brake_mps2" not in old["routes"]  # the checkpoint's own dict is left as it was
    older = {**raw, "routes": {k: v for k, v in raw["routes"].items() if k != "branch_speed_floor_mps"}}
    assert checkpoint_config(older, "older").routes.branch_speed_floor_mps == 0.0  # branch lengths by own speed
    assert checkpoint_config(raw, "new").model.route_flow is Config().model.route_flow is False
    flows = {**raw, "model": {**raw["model"], "route_flow": True}}  # trained while the flows were the default
    assert checkpoint_config(flows, "flows").model.route_flow is True
    plain = {**raw, "model": {k: v for k, v in raw["model"].items() if k != "route_flow"}}
    assert checkpoint_config(plain, "plain").model.route_flow is False  # the modules such a checkpoint holds
    assert checkpoint_config(raw, "new").model.route_goals is Config().model.route_goals is True
    no_goals = {**raw, "model": {k: v for k, v in raw["model"].items() if k != "route_goals"}}
    assert checkpoint_config(no_goals, "no_goals").model.route_goals is False  # written before the goal head existed
    assert checkpoint_config(raw, "new").model.goal_lateral_weight == Config().model.goal_lateral_weight == 2.0
    plain_sel = {**raw, "model": {k: v for k, v in raw["model"].items() if k != "goal_lateral_weight"}}
    assert checkpoint_config(plain_sel, "plain_sel").model.goal_lateral_weight == 1.0  # its goals chosen as before
    assert checkpoint_config(raw, "new").model.goal_miss_penalty_m == Config().model.goal_miss_penalty_m == 150.0
    no_pen = {**raw, "model": {k: v for k, v in raw["model"].items() if k != "goal_miss_penalty_m"}}
    assert checkpoint_config(no_pen, "no_pen").model.goal_miss_penalty_m == 0.0  # selected without the miss penalty
    assert checkpoint_config(raw, "new").model.goal_prune == Config().model.goal_prune == 128
    few = {**raw, "model": {k: v for k, v in raw["model"].items() if k != "goal_prune"}}
    assert checkpoint_config(few, "few").model.goal_prune == 64  # chosen among the 64 most probable goals
    assert checkpoint_config(raw, "new").model.goal_max_arc_m == Config().model.goal_max_arc_m == 4500.0
    short = {**raw, "model": {k: v for k, v in raw["model"].items() if k != "goal_max_arc_m"}}
    assert checkpoint_config(short, "short").model.goal_max_arc_m is None  # its goal bins stopped at the route's end


def test_checkpoint_from_before_goals_past_the_route_end_loads(trained, tmp_path):
    """A checkpoint trained with goal bins only up to the route's end, whose config predates
    ``model.goal_max_arc_m``, loads with its own (fewer) bins; today's model has more bins, reaching 4.5 km."""
    from descent_pyg.training.checkpoints import save_checkpoint
    from descent_pyg.training.run import build_model

    cfg, out, _ = trained
    ckpt = load_checkpoint(out / "best.pt")
    raw = ckpt["config"]
    before = Config.from_dict({**raw, "model": {**raw["model"], "goal_max_arc_m": None}})
    ckpt["model"] = build_model(before).state_dict()
    ckpt["config"] = {**raw, "model": {k: v for k, v in raw["model"].items() if k != "goal_max_arc_m"}}
    save_checkpoint(tmp_path / "short.pt", ckpt)
    model, loaded = model_from_checkpoint(tmp_path / "short.pt")
    route_end = (cfg.routes.num_points - 1) * cfg.routes.spacing_m
    assert loaded.model.goal_max_arc_m is None and float(model.decoder.goal_centres[-1]) == route_end
    now, _ = model_from_checkpoint(out / "best.pt")
    assert float(now.decoder.goal_centres[-1]) == 4500.0 > route_end
    assert now.decoder.goal_centres.numel() > model.decoder.goal_centres.numel()


def test_monitor_min_fde_picks_the_best_checkpoint_by_displacement(sim_root_4days, tmp_path):
    """``train.monitor: min_fde``: validation logs the output modes' minFDE, which agrees with scoring the
    checkpoint afresh on the validation split, and best.pt is the epoch where it was lowest."""
    from torch_geometric.loader import DataLoader

    from descent_pyg.data.dataset import AmeliaSceneDataset
    from descent_pyg.metrics import min_fde
    from descent_pyg.training.step import focal_targets

    d = tiny_config_dict(sim_root_4days, tmp_path)
    d["train"].update(max_epochs=3, monitor="min_fde", lr=3e-3)
    cfg = Config.from_dict(d)
    run_training(cfg)
    rows = [json.loads(x) for x in (tmp_path / "log.jsonl").read_text().splitlines()]
    fdes = [r["val/min_fde"] for r in rows]
    assert all(f > 0 for f in fdes)
    ckpt = load_checkpoint(tmp_path / "best.pt")
    assert ckpt["epoch"] == 1 + min(range(len(fdes)), key=fdes.__getitem__)
    model, cfg2 = model_from_checkpoint(tmp_path / "best.pt")
    assert "calibration" not in ckpt and model.calibration is None  # the default: the network's own probabilities
    errors = []
    with torch.no_grad():
        for batch in DataLoader(AmeliaSceneDataset(cfg2, "val"), batch_size=8):
            errors.append(min_fde(model(batch)["loc"], *focal_targets(batch)))
    fresh = torch.cat(errors)
    assert float(fresh.nanmean()) == pytest.approx(min(fdes), rel=1e-4)
    with pytest.raises(DescentInputError, match="train.monitor"):
        Config.from_dict({**d, "train": {**d["train"], "monitor": "fde"}})


def test_training_fits_the_confidence_calibration_into_best_pt(trained):
    """After training, best.pt holds the calibration fitted on the validation split (last.pt, for resuming, keeps
    the identity); the calibrated model gives the same modes with other probabilities, and a better best-mode NLL on the
    scenes it was fitted on."""
    from torch_geometric.loader import DataLoader

    from descent_pyg.data.dataset import AmeliaSceneDataset
    from descent_pyg.metrics.confidence import best_modes
    from descent_pyg.training.calibration import best_mode_nll
    from descent_pyg.training.step import focal_targets

    _, out, _ = trained
    ckpt = load_checkpoint(out / "best.pt")
    record = ckpt["calibration"]
    assert record["speed_edges_mps"] == [1.0, 15.0] and Config().model.calibration_speeds_mps is None
    assert len(record["temperature"]) == len(record["scenes"]) == 3 and sum(record["scenes"]) > 0
    assert record["nll_after"] <= record["nll_before"]
    assert ckpt["model"]["calibration.temperature"].tolist() == pytest.approx(record["temperature"])
    assert ckpt["model"]["calibration.distance_bias"].tolist() == pytest.approx(record["distance_bias"])
    last = load_checkpoint(out / "last.pt")["model"]
    assert torch.equal(last["calibration.temperature"], torch.ones(3)) and not last["calibration.distance_bias"].any()
    model, cfg = model_from_checkpoint(out / "best.pt")
    batch = next(iter(DataLoader(AmeliaSceneDataset(cfg, "val"), batch_size=64)))
    with torch.no_grad():
        calibrated = model(batch)
        model.calibration.reset()
        raw = model(batch)
    assert torch.equal(calibrated["loc"], raw["loc"])
    gt, mask = focal_targets(batch)  # the tiny validation split fits in one batch: the scenes of the fit
    keep = mask.any(-1)
    best = best_modes(raw["loc"], gt, mask)[keep]
    assert float(best_mode_nll(raw["logits"][keep], best)) == pytest.approx(record["nll_before"], rel=1e-4)
    assert float(best_mode_nll(calibrated["logits"][keep], best)) == pytest.approx(record["nll_after"], rel=1e-4)
    if any(abs(x - 1.0) > 1e-3 for x in record["temperature"]) or any(record["distance_bias"]):
        assert not torch.allclose(calibrated["logits"], raw["logits"])


def test_calibrate_cli_adds_the_calibration_to_a_checkpoint_from_before_it(trained, sim_root_4days, tmp_path):
    """``descent calibrate`` on a checkpoint without calibration (config key and buffers absent, as written before
    it existed): the output holds fitted temperatures, evaluates with the same modes, and the input is untouched."""
    from torch_geometric.loader import DataLoader

    from descent_pyg.data.dataset import AmeliaSceneDataset
    from descent_pyg.training.checkpoints import save_checkpoint

    _, out, _ = trained
    ckpt = load_checkpoint(out / "best.pt")
    ckpt["config"]["model"].pop("calibration_speeds_mps")
    ckpt["model"] = {k: v for k, v in ckpt["model"].items() if not k.startswith("calibration.")}
    ckpt.pop("calibration")
    old = tmp_path / "old.pt"
    save_checkpoint(old, ckpt)
    plain, cfg = model_from_checkpoint(old)
    assert plain.calibration is None
    cmd = [sys.executable, "-m", "descent_pyg.cli.main", "calibrate", "--checkpoint", str(old), "--data-root",
           str(sim_root_4days), "--out", str(tmp_path / "new.pt")]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    record = json.loads(proc.stdout.strip().splitlines()[-1])
    assert record["speed_edges_mps"] == [1.0, 15.0] and record["split"] == "val"
    assert record["nll_after"] <= record["nll_before"]
    model, _ = model_from_checkpoint(tmp_path / "new.pt")
    assert model.calibration.temperature.tolist() == pytest.approx(record["temperature"])
    assert "calibration" not in load_checkpoint(old)
    batch = next(iter(DataLoader(AmeliaSceneDataset(cfg, "val", data_root=sim_root_4days), batch_size=8)))
    with torch.no_grad():
        assert torch.equal(model(batch)["loc"], plain(batch)["loc"])
    first = next(k for k, v in ckpt["model"].items() if v.is_floating_point())
    nan = {**ckpt, "model": {**ckpt["model"], first: torch.full_like(ckpt["model"][first], float("nan"))}}
    save_checkpoint(tmp_path / "nan.pt", nan)
    bad_nan = subprocess.run(cmd[:5] + [str(tmp_path / "nan.pt")] + cmd[6:], capture_output=True, text=True, timeout=300)
    assert bad_nan.returncode != 0 and "NaN" in bad_nan.stderr and first in bad_nan.stderr
    ckpt["model"] = {k: v for k, v in ckpt["model"].items() if not k.startswith("decoder.")}
    save_checkpoint(tmp_path / "broken.pt", ckpt)
    bad = subprocess.run(cmd[:5] + [str(tmp_path / "broken.pt")] + cmd[6:], capture_output=True, text=True, timeout=300)
    assert bad.returncode != 0 and "broken.pt" in bad.stderr and "model" in bad.stderr
    refit = subprocess.run(cmd[:5] + [str(out / "best.pt")] + cmd[6:-1] + [str(tmp_path / "one.pt"), "--speeds"],
                           capture_output=True, text=True, timeout=300)  # other bands than the checkpoint's: one band
    assert refit.returncode == 0, refit.stderr[-2000:]
    one = json.loads(refit.stdout.strip().splitlines()[-1])
    assert one["speed_edges_mps"] == [] and len(one["temperature"]) == 1
    descending = subprocess.run(cmd + ["--speeds", "5", "1"], capture_output=True, text=True, timeout=300)
    assert descending.returncode != 0 and "'--speeds'" in descending.stderr and "ascending" in descending.stderr


def test_focal_redraw_trains_on_other_agents_each_epoch(sim_root_4days, tmp_path):
    """``data.focal_redraw``: the trainer moves the training split (behind its scene cache) to each epoch's focal
    draws before the epoch runs."""
    import numpy as np

    from descent_pyg.data.dataset import AmeliaSceneDataset
    from descent_pyg.training.distributed import init_distributed
    from descent_pyg.training.run import build_model, cached
    from descent_pyg.training.trainer import Trainer

    d = tiny_config_dict(sim_root_4days, tmp_path)
    d["data"]["focal_redraw"] = True
    d["train"]["cache_scenes"] = 1000
    cfg = Config.from_dict(d)
    train_ds, val_ds = AmeliaSceneDataset(cfg, "train"), AmeliaSceneDataset(cfg, "val")
    first = train_ds.parts[0].focal.copy()
    trainer = Trainer(cfg, build_model(cfg), None, train_ds.airports, tmp_path, init_distributed())
    trainer.fit(cached(train_ds, cfg), cached(val_ds, cfg))
    expected = AmeliaSceneDataset(cfg, "train")
    expected.set_epoch(cfg.train.max_epochs - 1)
    assert np.array_equal(train_ds.parts[0].focal, expected.parts[0].focal)
    assert not np.array_equal(train_ds.parts[0].focal, first)
