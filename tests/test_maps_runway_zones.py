"""Runway zones on the real KMDW map (maps/runway_zones.py): one zone per runway line in segment ``runway_id`` order,
the paved extent the simulator uses, occupancy of the strip, and use through a crossing runway ahead."""

from __future__ import annotations

import numpy as np
import pytest

from descent_pyg.maps.airfield import load_airfield
from descent_pyg.maps.runway_zones import (CROSSING_ZONE_M, EXTENSION_M, MIN_PAVED_M, RunwayZones, ZoneGeometry,
                                           axis_coords, crossing_stretch, paved_extent, runway_use, uses)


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
    occupied, via = runway_use(np.stack([roll, beside]), z, ZoneGeometry())  # [2, R, 2], [2, R, R, 2]
    assert occupied[0, :, -1].tolist() == [k == 0 for k in range(len(z))]
    assert via[0, crossing, 0, -1].all() and not occupied[0, crossing, -1].any()  # in use through the crossing
    assert not np.delete(via[0, :, :, -1], 0, axis=1).any()  # through runway 0 only
    back = np.stack([_along(z, 0, z.cross_at[0, crossing].max() + 200.0), _along(z, 0, z.cross_at[0, crossing].max() + 260.0)])
    assert not runway_use(back, z, ZoneGeometry())[1][crossing, :, -1].any()  # past every crossing: no longer in use
    assert not occupied[1, :, -1].any() and not via[1, :, :, -1].any()  # 120 m off the centreline: off the strip


def test_a_crossing_roll_uses_only_the_stretch_of_the_crossed_runway_inside_its_holding_positions(zones):
    """An entrant of a crossed runway meets the roll only between the rolling runway's holding positions."""
    _, z = zones
    k = int(np.flatnonzero(np.isfinite(z.cross_at[:, 0]))[0])  # a runway crossing runway 0
    meet = z.cross_at[k, 0]  # arc along k of the intersection
    roll = np.stack([_along(z, 0, z.paved[0, 0] + 200.0), _along(z, 0, z.paved[0, 0] + 260.0)])
    occ, via = runway_use(roll, z, ZoneGeometry())
    span = z.cross_span[k, 0]
    assert span >= CROSSING_ZONE_M
    for offset, meets in [(0.0, True), (0.9 * span, True), (1.1 * span, False), (400.0, False)]:
        entrant = np.stack([_along(z, k, meet + offset, 40.0), _along(z, k, meet + offset, 20.0)])  # onto runway k
        assert uses(occ, via, crossing_stretch(axis_coords(entrant, z)[0], z))[k, -1] == meets, offset
        rel = entrant[-1] - z.origin[0]  # the entrant's distance from runway 0's centreline is what decides
        assert (abs(rel[0] * z.axis[0][1] - rel[1] * z.axis[0][0]) <= 1.001 * CROSSING_ZONE_M) == meets
    assert uses(occ, via, crossing_stretch(axis_coords(entrant, z)[0], z))[0, -1]  # its own runway: used wherever the entrant is
