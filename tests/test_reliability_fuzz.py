"""Fuzzer CI run (fixed seed, >= 1000 cases) and checks that its oracles can fail."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Dict

import numpy as np
import pytest

from descent_pyg.core.limits import read_limits
from descent_pyg.data.amelia_csv import read_track_file
from descent_pyg.reliability.fuzz import MUTATORS, OracleError, check_track, fuzz
from descent_pyg.reliability.kinds import KINDS
from descent_pyg.reliability.mutators import csv_good_values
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
    assert report.cases == sum(report.outcomes.values()) == CI_CASES  # every case ran and has one outcome
    for kind in KINDS:  # every reader both accepted some mutants and refused others
        got = {outcome for k, _, outcome in report.outcomes if k == kind}
        assert got == {"loaded", "error"}, (kind, got)
    for kind, mutators in MUTATORS.items():  # every mutator ran at least once
        ran = {name for k, name, _ in report.outcomes if k == kind}
        assert {m.__name__ for m in mutators} <= ran, (kind, {m.__name__ for m in mutators} - ran)
    for kind, name in (("yaml", "yaml_nonfinite_setting"), ("checkpoint", "ckpt_nonfinite_values")):
        assert report.outcomes[(kind, name, "error")] > 0 and report.outcomes[(kind, name, "loaded")] == 0


def _fuzz_cli(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "descent_pyg.cli.main", "fuzz", "--seed", "0", "--out", str(tmp_path / "report.json"),
           "--work", str(tmp_path / "work"), *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def test_fuzz_cli_exit_codes(tmp_path: Path) -> None:
    """``descent fuzz`` in a subprocess: exit 0 and a report when every case passes; exit 1 with the failures in
    the report when cases fail (here: a per-case time limit no reader can meet); exit 2 on a bad argument."""
    clean = _fuzz_cli(tmp_path, "--cases", "18")
    assert clean.returncode == 0, clean.stdout[-2000:] + clean.stderr[-2000:]
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["cases"] == 18 and report["failures"] == 0 and json.loads(clean.stdout)["cases"] == 18
    assert set(report["outcomes"]) == set(KINDS) | {"icao"}
    slow = _fuzz_cli(tmp_path, "--cases", "3", "--case-timeout", "1e-6")
    assert slow.returncode == 1, slow.stdout[-2000:] + slow.stderr[-2000:]
    details = json.loads((tmp_path / "report.json").read_text())["failure_details"]
    assert [d["kind"] for d in details] == ["csv", "osm", "pkl"]
    assert all("CaseTimeout: case ran past its time limit" in d["error"] for d in details), details
    bad = _fuzz_cli(tmp_path, "--cases", "0")
    assert bad.returncode == 2 and "--cases" in bad.stderr, bad.stderr[-2000:]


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
