"""Pair manoeuvres of separation events (live/manoeuvres.py) on hand-made tracks."""

from __future__ import annotations

import numpy as np

from descent_pyg.live.manoeuvres import PARKED_S, pair_manoeuvre

T = PARKED_S + 10


def _tracks(*paths: np.ndarray) -> tuple:
    xy = np.stack(paths)  # [N, T, 2]
    step = np.linalg.norm(np.diff(xy, axis=1), axis=-1)
    return xy, np.concatenate([step[:, :1], step], axis=1)


def _line(start, velocity, stop_at: int = T) -> np.ndarray:
    t = np.minimum(np.arange(T), stop_at)[:, None]
    return np.asarray(start, float) + t * np.asarray(velocity, float)


def test_a_mover_heading_at_a_parked_agent_is_behind_it_and_one_going_by_passes_it() -> None:
    s = T - 1
    xy, sp = _tracks(_line([0, 0], [0, 0]), _line([-10 * s - 30, 0], [10, 0]))  # parked; closing from behind
    assert pair_manoeuvre(xy, sp, 0, 1, s) == "behind a parked agent"
    xy, sp = _tracks(_line([0, 0], [0, 0]), _line([-10 * s, 30], [10, 0]))  # going by 30 m to the side
    assert pair_manoeuvre(xy, sp, 0, 1, s) == "passing a parked agent"
    xy, sp = _tracks(_line([0, 0], [8, 0], stop_at=T - 5), _line([-10 * s, 0], [10, 0]))  # stopped 4 s ago: a queue
    assert pair_manoeuvre(xy, sp, 1, 0, s) == "behind a stopped agent"


def test_two_movers_are_same_way_head_on_or_crossing() -> None:
    s = T - 1
    cases = {"both moving, same way": [8, 1], "both moving, head-on": [-8, 0], "both moving, crossing": [0, 8]}
    for name, v in cases.items():
        xy, sp = _tracks(_line([0, 0], [8, 0]), _line([40, 20], v))
        assert pair_manoeuvre(xy, sp, 0, 1, s) == name
