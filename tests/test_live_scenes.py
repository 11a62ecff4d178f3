"""Live heterographs equal the training/evaluation ones for the same agent and second."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from descent_pyg.core import keys as K
from descent_pyg.data.dataset import AirportScenes, build_item
from descent_pyg.data.scene_index import build_airport_index
from descent_pyg.live.loop import LiveLoop
from descent_pyg.live.runtime import load_runtime
from descent_pyg.live.source import LineSource

from test_live_fixtures import live_ckpt, live_root  # noqa: F401


def test_live_item_equals_training_item(live_root: Path, live_ckpt: Path) -> None:  # noqa: F811
    rt = load_runtime(live_ckpt, "KMDW", live_root)
    cfg = rt.cfg
    index = build_airport_index(live_root, "KMDW", cfg.scenes, rt.airfield.hold_line_xy / 1000.0)
    sid = len(index) // 3
    scene = index.scene(sid)
    focal = int(np.flatnonzero(scene.valid)[0])
    offline = build_item(AirportScenes("KMDW", rt.airfield, rt.scenes.part.sampler, index, np.array([sid]),
                                       np.array([focal])), sid, focal, cfg)
    tick = scene.unix_epoch + cfg.scenes.hist_len - 1
    windows = {}
    loop = LiveLoop(rt.airport, rt.store(smooth=False), None, lambda w, p: windows.setdefault(w.t, w),
                    source_path=str(index.paths[0]))
    loop.run(LineSource(str(index.paths[0])))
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
