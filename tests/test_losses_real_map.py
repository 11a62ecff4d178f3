"""SDF map-compliance term on the real shipped KBOS map (maps layer's distance raster)."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from descent_pyg.core.config import LossConfig
from descent_pyg.losses import RasterSet, compute_losses
from descent_pyg.losses.sdf import raster_lookup

K, F = 2, 8


@pytest.fixture(scope="module")
def kbos():
    from descent_pyg.maps.airfield import load_airfield

    return load_airfield("KBOS")


def _sdf_only(cfg: LossConfig) -> LossConfig:
    return dataclasses.replace(cfg, nll_weight=0.0, cls_weight=0.0, reg_weight=0.0, sdf_weight=1.0)


def test_real_raster_on_and_off_the_airfield(kbos):
    centres = torch.as_tensor(kbos.segments.center, dtype=torch.float32)[:: max(1, len(kbos.segments.center) // 40)]
    b = centres.shape[0]
    focal_yaw = torch.linspace(-3.0, 3.0, b)
    # Focal agents on segment centres predicted to stay there are on the map; one near the raster's
    # corner (100 m inside its 500 m margin) is off the map.
    on = torch.zeros(b, K, F, 3, requires_grad=True)
    rasters = RasterSet([kbos.sdf])
    cfg = _sdf_only(LossConfig())
    out = {"loc": on, "var": torch.ones_like(on), "logits": torch.zeros(b, K)}
    target, mask = torch.zeros(b, F, 3), torch.ones(b, F, dtype=torch.bool)
    losses = compute_losses(out, target, mask, cfg, sdf=rasters, focal_pos=centres, focal_yaw=focal_yaw)
    assert float(losses["sdf"]) == 0.0
    losses["total"].backward()
    assert bool((on.grad == 0).all())

    corner = torch.as_tensor(kbos.sdf.origin, dtype=torch.float32) + 100.0  # inside the 500 m raster margin
    off = torch.zeros(1, K, F, 3, requires_grad=True)
    out = {"loc": off, "var": torch.ones_like(off), "logits": torch.zeros(1, K)}
    losses = compute_losses(out, target[:1], mask[:1], cfg, sdf=rasters, focal_pos=corner[None], focal_yaw=torch.zeros(1))
    expected = float(raster_lookup(kbos.sdf, corner[None])) - cfg.sdf_free_m
    assert expected > 50.0
    assert float(losses["sdf"]) == pytest.approx(expected, rel=1e-4)
    losses["total"].backward()
    assert float(off.grad[..., :2].abs().sum()) > 0.0
