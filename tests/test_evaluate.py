"""evaluate_predictor on real simulated scenes: the manoeuvre and operation breakdowns and the topology measures of the
baselines."""

from pathlib import Path

from conftest import tiny_config_dict
from descent_pyg.baselines import ConstantVelocity, MapFollowing
from descent_pyg.core.config import Config
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.metrics import MANOEUVRES, OPERATIONS
from descent_pyg.training.evaluate import (
    Collected, evaluate_predictor, file_table, manoeuvre_table, markdown_table, turning_operation_table,
)


def test_baselines_get_the_breakdown(sim_root_4days):
    d = tiny_config_dict(sim_root_4days, "unused")
    cfg = Config.from_dict(d)
    airfields = AmeliaSceneDataset(cfg, "test", data_root=sim_root_4days, airports=["KMDW"]).airfields()
    collect = Collected()
    cv = evaluate_predictor(ConstantVelocity(cfg.scenes.fut_len), cfg, sim_root_4days, ["KMDW"], ["critical"], collect=collect)
    mf = evaluate_predictor(MapFollowing(airfields, 4, cfg.sampler, cfg.scenes.fut_len), cfg, sim_root_4days, ["KMDW"],
                            ["critical"])
    for res in (cv, mf):
        node = res["KMDW"]["critical"]
        by = node["by_manoeuvre"]
        assert set(by) <= set(MANOEUVRES) and sum(n["count"] for n in by.values()) == node["count"] > 0
        assert 0 < node["junction_scenes"] == sum(n["junction_scenes"] for n in by.values()) <= node["count"]
        assert all(0.0 <= node[k] <= 1.0 for k in ("lateral_hit", "branch_hit", "mode_diversity"))
        pooled = res["all"]["critical"]["by_manoeuvre"]
        assert {c: n["count"] for c, n in pooled.items()} == {c: n["count"] for c, n in by.items()}
        ops, turning_ops = node["by_operation"], node.get("turning_by_operation", {})
        assert set(ops) <= set(OPERATIONS) and sum(n["count"] for n in ops.values()) == node["count"]
        assert sum(n["count"] for n in turning_ops.values()) == by.get("turning", {}).get("count", 0)
        assert sum(n["junction_scenes"] for n in ops.values()) == node["junction_scenes"]
    assert cv["KMDW"]["critical"]["mode_diversity"] == 0.0  # one mode takes at most one branch
    assert cv["KMDW"]["critical"]["junction_scenes"] == mf["KMDW"]["critical"]["junction_scenes"]  # set by the truth
    assert set(collect.meta["manoeuvre"]) == set(cv["KMDW"]["critical"]["by_manoeuvre"])
    assert {op: collect.meta["operation"].count(op) for op in set(collect.meta["operation"])} == {
        op: n["count"] for op, n in cv["KMDW"]["critical"]["by_operation"].items()}
    op_table = turning_operation_table(mf, ["critical"])
    turning_ops = mf["all"]["critical"].get("turning_by_operation", {})
    assert all(f"| critical | {op} | {turning_ops.get(op, {}).get('count', 0)} |" in op_table for op in OPERATIONS)
    table = manoeuvre_table(mf, ["critical"])
    assert all(f"| critical | {name} |" in table for name in (*MANOEUVRES, "all"))
    assert "branch hit" in markdown_table(mf, ["critical"])
    files = cv["KMDW"]["critical"]["by_file"]  # one row per test hour, every scene in exactly one
    stems = [Path(f).stem for f in collect.meta["file"]]
    assert {f: n["count"] for f, n in files.items()} == {f: stems.count(f) for f in set(stems)}
    assert sum(n["count"] for n in files.values()) == cv["KMDW"]["critical"]["count"]
    assert all(f"| critical | {f} | {n['count']} |" in file_table(cv, ["critical"]) for f, n in files.items())


def test_one_pass_for_several_predictors_equals_separate_passes(sim_root_4days):
    """Each scene is built once and given to every predictor: the figures must equal one pass per predictor
    (no predictor may change the shared batch), DESCENT included."""
    import math

    import torch

    from descent_pyg.training.evaluate import evaluate_predictors
    from descent_pyg.training.run import build_model

    cfg = Config.from_dict(tiny_config_dict(sim_root_4days, "unused"))
    airfields = AmeliaSceneDataset(cfg, "test", data_root=sim_root_4days, airports=["KMDW"]).airfields()
    torch.manual_seed(0)
    predictors = {"descent": build_model(cfg).eval(), "cv": ConstantVelocity(cfg.scenes.fut_len),
                  "mf": MapFollowing(airfields, 4, cfg.sampler, cfg.scenes.fut_len)}
    collect = Collected()
    together = evaluate_predictors(predictors, cfg, sim_root_4days, ["KMDW"], ["critical"], collect={"descent": collect})
    alone = {name: evaluate_predictor(p, cfg, sim_root_4days, ["KMDW"], ["critical"]) for name, p in predictors.items()}

    def same(a, b):
        if isinstance(a, dict):
            return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
        return (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)) or a == b

    assert together.keys() == alone.keys()
    for name in predictors:
        assert same(together[name], alone[name]), name
    assert len(collect.meta["manoeuvre"]) == together["descent"]["KMDW"]["critical"]["count"]
