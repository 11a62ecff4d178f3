"""Suite-wide settings: one intra-op thread (2-core CI machines; avoids oversubscription in subprocesses too)."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch  # noqa: E402

torch.set_num_threads(1)


import pytest  # noqa: E402


@pytest.fixture(scope="session")
def sim_root_4days(tmp_path_factory):
    """A simulated Amelia-layout root: KMDW, 4 days x 1 hour (day split -> non-empty train/val/test)."""
    from descent_pyg.sim.simulate import simulate

    root = tmp_path_factory.mktemp("sim4d")
    simulate(["KMDW"], hours=1, days=4, start_date="2023-06-01", seed=0, out_root=root)
    return root


def tiny_config_dict(root, out_dir) -> dict:
    """A training config small enough for CI (same architecture, tiny widths and data)."""
    return {
        "name": "tiny",
        "data": {"data_root": str(root), "airports": ["KMDW"], "scene_stride": 150, "max_scenes_per_split": 24},
        "sampler": {"forward_depth": {"taxiway": 4, "runway": 4, "hold_line": 4}, "backward_depth": 1},
        "model": {"hidden_dim": 16, "num_heads": 2, "motion_layers": 1, "scene_layers": 1, "decoder_depth": 1},
        "train": {"batch_size": 8, "max_epochs": 2, "lr": 1e-3, "out_dir": str(out_dir)},
    }
