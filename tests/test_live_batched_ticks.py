"""A replay predicts successive ticks in one batch and spreads files over processes: neither changes an output."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Dict, List

import numpy as np

from descent_pyg.data.amelia_csv import list_track_files
from descent_pyg.live.alert_eval import (NO_MODEL, ON_CAUTIONS, Replay, RuntimeSpec, replay_file, replay_root,
                                         replay_root_parallel)
from descent_pyg.live.alerts import CAUTION, INCURSION, KINDS
from descent_pyg.live.config import LiveConfig
from descent_pyg.live.loop import LiveLoop
from descent_pyg.live.predict import TickPrediction
from descent_pyg.live.runtime import load_runtime
from descent_pyg.live.source import LineSource
from test_live_fixtures import live_ckpt, live_root  # noqa: F401

SECONDS = 150


def _ticks(rt, path: Path, batch_ticks: int) -> List[Dict[str, TickPrediction]]:
    seen: List[Dict[str, TickPrediction]] = []
    loop = LiveLoop(rt.airport, rt.store(smooth=False), rt.runner(with_baseline=True), lambda win, p: seen.append(p),
                    fmt="csv", source_path=str(path), batch_ticks=batch_ticks)
    loop.run(LineSource(str(path)))
    return seen


def _alerts(replay: Replay) -> Dict[str, list]:
    return {name: [(a.kind, a.agents, a.first_t, a.closed_t, a.stage, a.first_warning_t,
                     [(tick, conflict, round(prob, 4), stage) for tick, conflict, prob, stage in a.history])
                    for a in alerts]
            for name, alerts in replay.alerts.items()}


def test_batched_ticks_predict_what_single_ticks_do(live_root: Path, live_ckpt: Path, tmp_path: Path) -> None:  # noqa: F811
    from descent_pyg.live.alert_eval import head_csv

    rt = load_runtime(live_ckpt, "KMDW", live_root, LiveConfig(), threads=1)
    path = head_csv(list_track_files(live_root, "KMDW")[0], SECONDS, tmp_path)
    one, many = _ticks(rt, path, 1), _ticks(rt, path, 16)
    assert len(one) == len(many) > 100
    agents = 0
    for a, b in zip(one, many):
        assert a.keys() == b.keys() == {"descent", "constant_velocity"}
        for name in a:
            assert a[name].t == b[name].t
            assert np.array_equal(a[name].agent_ids, b[name].agent_ids)
            np.testing.assert_allclose(b[name].modes, a[name].modes, atol=1e-3)  # m
            np.testing.assert_allclose(b[name].probs, a[name].probs, atol=1e-5)
            np.testing.assert_array_equal(b[name].pos, a[name].pos)
        agents += a["descent"].num_agents
    assert agents > 300  # the ticks held agents to predict


def test_batched_and_parallel_replays_raise_the_same_alerts(live_root: Path, live_ckpt: Path, tmp_path: Path) -> None:  # noqa: F811
    root = tmp_path / "root"
    shutil.copytree(live_root, root)
    src = list_track_files(root, "KMDW")[0]
    stamp = int(src.stem.rsplit("_", 1)[1]) + 3600
    shutil.copy(src, src.with_name(f"KMDW_2_{stamp}.csv"))  # a second hour-file: the same traffic an hour later
    rt = load_runtime(live_ckpt, "KMDW", root, LiveConfig(), threads=1)
    single = replay_root(rt, root, max_seconds=SECONDS)
    batched = [replay_file(rt, root, p, SECONDS, (), 16) for p in list_track_files(root, "KMDW")]
    parallel = replay_root_parallel(RuntimeSpec(live_ckpt, "KMDW", root, LiveConfig(), 1), root, jobs=2,
                                    max_seconds=SECONDS, batch_ticks=16)
    assert [r.file.name for r in parallel] == [r.file.name for r in single] and len(single) == 2
    for s, b, p in zip(single, batched, parallel):
        assert _alerts(b) == _alerts(s) == _alerts(p)
        assert b.seconds == s.seconds == p.seconds and [e.t for e in p.events] == [e.t for e in s.events]
    assert sum(len(v) for v in _alerts(single[0]).values()) > 0  # there were alerts to agree on
    first = list_track_files(root, "KMDW")[0]
    without = replay_file(rt, root, first, SECONDS, (), 16, model=NO_MODEL)
    model_only = {"descent", "state logic + descent"}  # the entries that read DESCENT's modes
    assert set(without.alerts) == set(single[0].alerts) - model_only and without.model_ticks == 0
    assert _alerts(without) == {k: v for k, v in _alerts(single[0]).items() if k not in model_only}
    on_cautions = replay_file(rt, root, first, SECONDS, (), 16, model=ON_CAUTIONS)
    assert set(on_cautions.alerts) == set(single[0].alerts) - {"descent"}
    assert on_cautions.kinds("state logic + descent") == (INCURSION,) and single[0].kinds("descent") == KINDS
    assert _alerts(on_cautions)["state logic + descent"] == [
        a for a in _alerts(single[0])["state logic + descent"] if a[0] == INCURSION]
    cautioned = {t for a in on_cautions.alerts["state logic"] for t, _, _, stage in a.history if stage == CAUTION}
    assert len(cautioned) <= on_cautions.model_ticks < single[0].model_ticks == single[0].seconds
