"""Live heterographs equal the training/evaluation ones for the same agent and second."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from descent_pyg.core import keys as K
from descent_pyg.data.dataset import AirportScenes, build_item
from descent_pyg.data.scene_index import build_airport_index
from descent_pyg.live.loop import LiveLoop
from descent_pyg.live.runtime import load_runtime
from descent_pyg.live.source import LineSource

from test_live_fixtures import live_ckpt, live_root  # noqa: F401


@pytest.fixture(scope="module")
def replay(live_root: Path, live_ckpt: Path):  # noqa: F811
    """The runtime and every window of the fixture root's first CSV replayed through the live loop (by second)."""
    from descent_pyg.data.amelia_csv import list_track_files

    rt = load_runtime(live_ckpt, "KMDW", live_root)
    path = list_track_files(live_root, "KMDW")[0]
    windows = {}
    LiveLoop(rt.airport, rt.store(smooth=False), None, lambda w, p: windows.setdefault(w.t, w),
             source_path=str(path)).run(LineSource(str(path)))
    return rt, windows


def test_live_item_equals_training_item(live_root: Path, replay) -> None:  # noqa: F811
    rt, windows = replay
    cfg = rt.cfg
    index = build_airport_index(live_root, "KMDW", cfg.scenes, rt.airfield.hold_line_xy / 1000.0)
    sid = len(index) // 3
    scene = index.scene(sid)
    focal = int(np.flatnonzero(scene.valid)[0])
    offline = build_item(AirportScenes("KMDW", rt.airfield, rt.scenes.part.sampler, index, np.array([sid]),
                                       np.array([focal])), sid, focal, cfg)
    tick = scene.unix_epoch + cfg.scenes.hist_len - 1
    assert int(index.scene_file[sid]) == 0  # the scene lies in the replayed (first) file
    win = windows[tick]
    row = int(np.flatnonzero(win.agent_ids == scene.agent_ids[focal])[0])
    live = rt.scenes.items(win, [row])[0]
    a_off, a_live = offline[K.AGENT], live[K.AGENT]
    f_off, f_live = int(a_off.focal.nonzero()), int(a_live.focal.nonzero())
    for name in ("hist", "hist_mask", "pos", "yaw", "z", "cls"):
        assert torch.allclose(getattr(a_off, name)[f_off].double(), getattr(a_live, name)[f_live].double(), atol=1e-4), name
    assert torch.equal(offline[K.SEGMENT].global_id, live[K.SEGMENT].global_id)
    assert set(offline.node_types) == set(live.node_types)  # new item fields (e.g. route nodes) appear in both
    assert not bool(a_live.fut_mask.any())  # the live future is absent


@pytest.fixture(scope="module")
def busy(replay):
    """The runtime and the window of the fixture hour's busiest second (most focal-ready agents)."""
    rt, windows = replay
    return rt, max(windows.values(), key=lambda w: len(rt.scenes.focal_rows(w)))


def test_context_agents_bound_each_scene_to_the_nearest_agents(busy) -> None:
    """With ``context_agents`` each focal agent's scene holds itself and its nearest present agents; with 0 it
    holds every present agent; the focal agent's own tensors are the same either way."""
    from descent_pyg.live.scenes import LiveScenes

    rt, win = busy
    rows = rt.scenes.focal_rows(win)
    present = np.flatnonzero(win.present[:, -1])
    assert len(present) >= 4, "the fixture hour needs a busy second"
    cap = 3
    everyone = LiveScenes("KMDW", rt.airfield, rt.cfg, 0).items(win, rows)
    bounded = LiveScenes("KMDW", rt.airfield, rt.cfg, cap).items(win, rows)
    pos = win.seq[present, -1][:, [K.SEQ_X, K.SEQ_Y]] * 1000.0
    assert len(rows) == len(everyone) == len(bounded) > 0
    for r, full, near in zip(rows, everyone, bounded):
        assert full[K.AGENT].num_nodes == len(present)
        assert near[K.AGENT].num_nodes == cap
        f_full, f_near = int(full[K.AGENT].focal.nonzero()), int(near[K.AGENT].focal.nonzero())
        assert torch.equal(full[K.AGENT].hist[f_full], near[K.AGENT].hist[f_near])
        me = int(np.searchsorted(present, r))
        dist = np.linalg.norm(pos - pos[me], axis=-1)
        # the scene's agents are the cap nearest (by position at the tick)
        here = full[K.AGENT].pos.double().numpy()[f_full]
        got = np.sort(np.linalg.norm(near[K.AGENT].pos.double().numpy() - here, axis=-1))
        assert np.allclose(got, np.sort(dist)[:cap], atol=1.0)


def test_static_map_model_gives_the_models_predictions(busy, live_ckpt: Path) -> None:  # noqa: F811
    """The live runtime's map-token cache changes nothing in the output."""
    from torch_geometric.data import Batch

    from descent_pyg.live.predict import StaticMapModel
    from descent_pyg.training.evaluate import model_from_checkpoint

    rt, win = busy
    assert isinstance(rt.model, StaticMapModel)
    plain, _ = model_from_checkpoint(live_ckpt)
    items = rt.scenes.items(win, rt.scenes.focal_rows(win))
    with torch.no_grad():
        ref = plain(Batch.from_data_list(items))
        out = rt.model(Batch.from_data_list(items))
    for key in ("loc", "var", "logits"):
        assert torch.allclose(out[key], ref[key], atol=1e-4), key
