"""Baselines on real scenes: constant velocity extrapolates exactly; map following stays on the graph."""

import numpy as np
import pytest
import torch
from torch_geometric.data import Batch

from conftest import tiny_config_dict
from descent_pyg.baselines import ConstantVelocity, MapFollowing
from descent_pyg.baselines.constant_velocity import VELOCITY_WINDOW
from descent_pyg.core import keys as K
from descent_pyg.core.config import Config
from descent_pyg.core.geometry import point_segment_distance, to_world
from descent_pyg.data.dataset import AmeliaSceneDataset


@pytest.fixture(scope="module")
def batch_and_ds(sim_root_4days, tmp_path_factory):
    cfg = Config.from_dict(tiny_config_dict(sim_root_4days, tmp_path_factory.mktemp("bl")))
    cfg.data.max_scenes_per_split = 64
    ds = AmeliaSceneDataset(cfg, "train")
    return Batch.from_data_list([ds[i] for i in range(len(ds))]), ds


def test_constant_velocity_is_linear_extrapolation(batch_and_ds):
    batch, _ = batch_and_ds
    out = ConstantVelocity()(batch)
    agent = batch[K.AGENT]
    hist = agent.hist[agent.focal]
    vel = (hist[:, -1, :3] - hist[:, -1 - VELOCITY_WINDOW, :3]) / VELOCITY_WINDOW
    assert out["loc"].shape == (hist.shape[0], 1, K.FUT_LEN, 3)
    torch.testing.assert_close(out["loc"][:, 0, 9], 10 * vel)
    torch.testing.assert_close(out["loc"][:, 0, 1] - out["loc"][:, 0, 0], vel)


def test_map_following_points_lie_on_the_graph(batch_and_ds):
    batch, ds = batch_and_ds
    af = ds.parts[0].airfield
    out = MapFollowing(ds.airfields(), num_modes=4)(batch)
    assert out["loc"].shape[1] == 4
    cv = ConstantVelocity()(batch)["loc"]
    seg = af.segments
    a, b = seg.points[:, :-1].reshape(-1, 2), seg.points[:, 1:].reshape(-1, 2)
    moved = 0
    for i in range(out["loc"].shape[0]):
        if torch.allclose(out["loc"][i, 0], cv[i, 0]) or out["loc"][i, 0, :, :2].abs().max() < 1e-9:
            continue  # fell back to constant velocity (off the graph) or stationary
        moved += 1
        world = to_world(out["loc"][i, :, :, :2].double().numpy(), out["focal_pos"][i].double().numpy()[None],
                         out["focal_yaw"][i:i + 1].double().numpy())
        pts = world.reshape(-1, 2)
        near = np.linalg.norm(a - pts.mean(0), axis=-1) < np.linalg.norm(pts - pts.mean(0), axis=-1).max() + 100.0
        d = point_segment_distance(pts[:, None], a[near][None], b[near][None]).min(axis=1)
        assert np.max(d) < 1.0
    assert moved > 0
