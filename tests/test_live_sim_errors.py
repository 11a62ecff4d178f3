"""``descent simulate --inject-errors``: default output byte-identical, events in a side file."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

from descent_pyg.data.amelia_csv import read_track_file
from descent_pyg.sim.errors import ErrorParams, read_events
from descent_pyg.sim.simulate import simulate

# sha256 of KMDW_1_1672574400.csv from `simulate(["KMDW"], 1, 1, "2023-01-01", 3, root)` written by the simulator
# before the error option existed (git 8ca2ec4): with the option off, the output must not change.
DEFAULT_SHA256 = "92e9e4977aa20f8490b6cf7bafaae91f6eff9fb94e84330f1e57c217fe5bc574"


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_default_output_unchanged_and_zero_rate_identical(tmp_path: Path) -> None:
    off = simulate(["KMDW"], 1, 1, "2023-01-01", 3, tmp_path / "off")
    zero = simulate(["KMDW"], 1, 1, "2023-01-01", 3, tmp_path / "zero", errors=ErrorParams(0.0, 0.0))
    assert _sha(off.files["KMDW"][0]) == DEFAULT_SHA256
    assert _sha(zero.files["KMDW"][0]) == DEFAULT_SHA256
    assert read_events(tmp_path / "off", "KMDW") is None and read_events(tmp_path / "zero", "KMDW") == []


def test_injected_errors_cli_writes_events(tmp_path: Path) -> None:
    root = tmp_path / "inj"
    res = subprocess.run([sys.executable, "-m", "descent_pyg.cli.main", "simulate", "--airport", "KMDW", "--hours", "1",
                          "--seed", "7", "--out", str(root), "--inject-errors", "0.3"], capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr[-1500:]
    counts = json.loads(res.stdout)["counts"]["KMDW"]
    events = read_events(root, "KMDW")
    kinds = {e["kind"] for e in events}
    assert kinds == {"runway_incursion", "separation"} and counts["injected_incursions"] > 0
    csv = sorted((root / "raw_trajectories" / "kmdw").glob("*.csv"))[0]
    tf = read_track_file(csv)
    start = tf.unix_start
    for ev in events:  # every event lies in the written hour and names agents of the file
        assert start <= ev["t"] < start + 3600 and ev["agents"][0] in set(tf.agent_ids.tolist())
    bad = subprocess.run([sys.executable, "-m", "descent_pyg.cli.main", "simulate", "--airport", "KMDW", "--out",
                          str(tmp_path / "x"), "--inject-errors", "2"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--inject-errors" in bad.stderr
