"""Runway zones on the real KMDW map (maps/runway_zones.py): one zone per runway line in segment ``runway_id`` order,
the paved extent the simulator uses, occupancy of the strip, and use through a crossing runway ahead."""

from __future__ import annotations

import numpy as np
import pytest

from descent_pyg.maps.airfield import load_airfield
from descent_pyg.maps.runway_zones import (EXTENSION_M, MIN_PAVED_M, RunwayZones, ZoneGeometry, paved_extent,
                                           runway_use)


@pytest.fixture(scope="module")
def zones():
    af = load_airfield("KMDW")
    return af, RunwayZones.from_airfield(af)


def _along(zones: RunwayZones, k: int, arc: float, cross: float = 0.0) -> np.ndarray:
    normal = np.array([-zones.axis[k][1], zones.axis[k][0]])
    return zones.origin[k] + arc * zones.axis[k] + cross * normal


def test_paved_extent_keeps_the_extensions_out():
    assert paved_extent(2 * EXTENSION_M + 2000.0) == (EXTENSION_M, EXTENSION_M + 2000.0)
    short = 2 * EXTENSION_M + MIN_PAVED_M - 1.0  # too short for both extensions: the middle half is paved
    assert paved_extent(short) == pytest.approx((0.25 * short, 0.75 * short))


def test_zone_k_is_the_line_of_the_segments_with_runway_id_k(zones):
    af, z = zones
    seg = af.segments
    assert len(z) == int(seg.runway_id.max()) + 1 == len(af.runways)
    for k in range(len(z)):
        rel = seg.center[seg.runway_id == k] - z.origin[k]
        assert np.abs(rel[:, 0] * z.axis[k][1] - rel[:, 1] * z.axis[k][0]).max() < 5.0  # on zone k's axis


def test_a_roll_occupies_its_runway_and_uses_the_crossings_ahead(zones):
    _, z = zones
    start = z.paved[0, 0] + 200.0  # 200 m into runway 0's paved part, before its crossings
    crossing = np.flatnonzero(np.isfinite(z.cross_at[:, 0]))
    assert len(crossing) and (z.cross_at[0, crossing] > start + 300.0).all()
    roll = np.stack([_along(z, 0, start), _along(z, 0, start + 60.0)])  # 60 m/s along runway 0
    beside = np.stack([_along(z, 1, z.paved[1, 0] + 200.0, 120.0)] * 2)  # standing 120 m off runway 1
    occupied, used = runway_use(np.stack([roll, beside]), z, ZoneGeometry())  # [2, R, 2]
    assert occupied[0, :, -1].tolist() == [k == 0 for k in range(len(z))]
    assert used[0, crossing, -1].all() and not occupied[0, crossing, -1].any()  # in use through the crossing
    back = np.stack([_along(z, 0, z.cross_at[0, crossing].max() + 200.0), _along(z, 0, z.cross_at[0, crossing].max() + 260.0)])
    assert not runway_use(back, z, ZoneGeometry())[1][crossing, -1].any()  # past every crossing: no longer in use
    assert not occupied[1, :, -1].any() and not used[1, :, -1].any()  # 120 m off the centreline: off the strip
