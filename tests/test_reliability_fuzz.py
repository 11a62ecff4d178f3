"""Fuzzer CI run (fixed seed, >= 1000 cases) and checks that its oracles can fail."""

from __future__ import annotations

from pathlib import Path
from typing import Dict

import numpy as np
import pytest

from descent_pyg.core.limits import read_limits
from descent_pyg.data.amelia_csv import read_track_file
from descent_pyg.reliability.fuzz import OracleError, check_track, fuzz
from descent_pyg.reliability.mutators import csv_good_values
from descent_pyg.reliability.kinds import KINDS
from descent_pyg.reliability.seeds import make_seed_files

CI_CASES = 1400


@pytest.fixture(scope="session")
def seeds(tmp_path_factory: pytest.TempPathFactory) -> Dict[str, Path]:
    return make_seed_files(tmp_path_factory.mktemp("fuzz_seeds"), seed=0)


def test_fuzz_ci(seeds: Dict[str, Path], tmp_path: Path) -> None:
    report = fuzz(seeds, tmp_path, CI_CASES, seed=0)
    assert report.failures == [], report.failures[:3]
    kinds = {kind for kind, _, _ in report.outcomes}
    assert kinds == set(KINDS) | {"icao"}
    for kind in KINDS:  # every reader both accepted some mutants and refused others
        got = {outcome for k, _, outcome in report.outcomes if k == kind}
        assert got == {"loaded", "error"}, (kind, got)
    assert report.seconds < 60


def test_seeds_are_valid(seeds: Dict[str, Path]) -> None:
    tf = read_track_file(seeds["csv"], read_limits(seeds["limits"]))
    assert tf.dropped == {} and tf.num_agents >= 2
    check_track(tf, seeds["csv"].read_bytes(), {"drops": {}}, read_limits(seeds["limits"]))


def test_oracle_catches_wrong_values(seeds: Dict[str, Path], tmp_path: Path) -> None:
    """A reader returning shifted or stale data, or losing rows, must fail the oracle."""
    m = csv_good_values(seeds["csv"].read_bytes(), np.random.default_rng(3))
    path = tmp_path / seeds["csv"].name
    path.write_bytes(m.data)
    limits = read_limits(seeds["limits"])
    tf = read_track_file(path, limits)
    check_track(tf, m.data, m.expect, limits)
    stale = read_track_file(seeds["csv"], limits)  # the unmutated values
    with pytest.raises(OracleError, match="reader returned"):
        check_track(stale, m.data, m.expect, limits)
    tf.dropped = {"duplicate": 1}
    with pytest.raises(OracleError, match="data rows"):
        check_track(tf, m.data, m.expect, limits)
