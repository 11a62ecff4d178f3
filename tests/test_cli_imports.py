"""The data-only commands (``maps``, ``simulate``, ``scenes``, ``inspect``) run without importing torch or PyG.

Each command runs in its own interpreter through the real entry point; afterwards the child reports which
``torch*`` / ``torch_geometric*`` modules ``sys.modules`` holds.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

HEAVY = ("torch", "torch_geometric")
CHILD = (
    "import json, sys\n"
    "from descent_pyg.cli.main import main\n"
    "rc = main(sys.argv[1:])\n"
    f"heavy = sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r})\n"
    "print('HEAVY_MODULES=' + json.dumps(heavy), file=sys.stderr)\n"
    "sys.exit(rc)\n"
)


def run_descent(args: list, cwd: Path, timeout: float = 120.0) -> list:
    """Run ``descent ARGS`` in a child interpreter; returns the heavy modules it had loaded (fails on exit != 0)."""
    env = {**os.environ, "DESCENT_CACHE": str(cwd / "map_cache"), "MPLBACKEND": "Agg"}
    proc = subprocess.Popen([sys.executable, "-c", CHILD, *args], cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        proc.kill()
    assert proc.returncode == 0, f"descent {' '.join(args)} exited {proc.returncode}\n{out[-3000:]}\n{err[-3000:]}"
    lines = [line for line in err.splitlines() if line.startswith("HEAVY_MODULES=")]
    assert lines, f"no module report from descent {' '.join(args)}\n{err[-3000:]}"
    return json.loads(lines[-1].split("=", 1)[1])


@pytest.fixture(scope="module")
def sim_root(tmp_path_factory) -> Path:
    """One simulated KMDW hour, written by ``descent simulate`` (itself checked for torch)."""
    work = tmp_path_factory.mktemp("cli_imports")
    heavy = run_descent(["simulate", "--airport", "KMDW", "--hours", "1", "--seed", "3", "--out", "root"], work)
    assert heavy == [], f"descent simulate imported {heavy[:5]}"
    return work


@pytest.mark.parametrize("args", [
    ["maps", "list"],
    ["maps", "stats", "--airport", "KMDW", "--no-cache"],
    ["maps", "render", "--airport", "KMDW", "--out", "kmdw.png"],
    ["scenes", "--data-root", "root", "--airport", "KMDW", "--skip", "5"],
    ["inspect", "--data-root", "root", "--airport", "KMDW", "--out", "inspect_out", "--compare"],
], ids=lambda a: " ".join(a[:2]))
def test_data_only_command_imports_no_torch(sim_root: Path, args: list) -> None:
    heavy = run_descent(args, sim_root)
    assert heavy == [], f"descent {' '.join(args)} imported {heavy[:5]}"
    if args[0] == "inspect":
        assert len(list((sim_root / "inspect_out").glob("*.graphml"))) == 3


def test_model_command_does_import_torch(sim_root: Path) -> None:
    """The check can fail: a command that needs the model does load torch in the same harness."""
    heavy = run_descent(["bench", "latency", "--agents", "4", "--repeats", "1", "--data-root", "root",
                         "--airport", "KMDW", "--json"], sim_root, timeout=300.0)
    assert "torch" in heavy and "torch_geometric" in heavy
