"""Dispatching the grid: one self-contained command per run (for any scheduler), or N runs at a time here.

Each run is ``descent experiments run --experiment E --scope S --cell C [--seed N] --data-root R --out O
--epochs K``; it resumes from its own checkpoint and writes its own ``result.json``, so runs can go to a
cluster's job array in any order and ``descent experiments merge`` collects them afterwards.
"""

from __future__ import annotations

import logging
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, List, Sequence

from descent_pyg.experiments.grid import RunSpec
from descent_pyg.experiments.runner import RESULT_FILE, run_dir

log = logging.getLogger(__name__)


def run_args(spec: RunSpec, data_root: Path, out: Path, epochs: int, sets: Sequence[str] = ()) -> List[str]:
    """The ``descent`` arguments of one run (absolute paths, so the command runs from any directory); ``sets``
    are ``KEY=VALUE`` overrides passed on as ``--set``."""
    args = ["experiments", "run", "--experiment", spec.experiment, "--scope", spec.scope, "--cell", spec.cell,
            "--data-root", str(Path(data_root).resolve()), "--out", str(Path(out).resolve()), "--epochs", str(epochs)]
    args += [] if spec.seed is None else ["--seed", str(spec.seed)]
    return args + [a for item in sets for a in ("--set", item)]


def plan_lines(specs: Sequence[RunSpec], data_root: Path, out: Path, epochs: int, sets: Sequence[str] = ()) -> List[str]:
    """One shell command per run, in grid order."""
    return ["descent " + " ".join(shlex.quote(a) for a in run_args(s, data_root, out, epochs, sets)) for s in specs]


def slurm_hint(job_file: Path, count: int) -> str:
    """How to dispatch a job-array file (one command per line) with Slurm."""
    return (f"sbatch --array=1-{count} --cpus-per-task=2 --wrap "
            f"'bash -c \"$(sed -n ${{SLURM_ARRAY_TASK_ID}}p {shlex.quote(str(job_file))})\"'")


def run_parallel(specs: Sequence[RunSpec], data_root: Path, out: Path, epochs: int, jobs: int,
                 sets: Sequence[str] = (), threads: int | None = None) -> Dict[str, int]:
    """Run ``specs`` as subprocesses, ``jobs`` at a time, each with ``threads`` torch threads (default: the CPU
    count divided by ``jobs``); a run's output goes to ``<run folder>/run.log``. Runs with a ``result.json``
    are still started (they return at once unless their epoch count differs). Returns ``{run id: exit code}``.
    """
    threads = threads or max(1, (os.cpu_count() or 1) // max(jobs, 1))
    env = {**os.environ, "OMP_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads)}
    pending, running, codes = list(specs), {}, {}
    while pending or running:
        while pending and len(running) < jobs:
            spec = pending.pop(0)
            folder = run_dir(out, spec)
            folder.mkdir(parents=True, exist_ok=True)
            with open(folder / "run.log", "ab") as fh:
                proc = subprocess.Popen([sys.executable, "-m", "descent_pyg.cli.main", *run_args(spec, data_root, out, epochs, sets)],
                                        stdout=fh, stderr=subprocess.STDOUT, env=env)
            running[spec.run_id] = proc
            log.info("started %s (%d pending)", spec.run_id, len(pending))
        for run_id, proc in list(running.items()):
            if proc.poll() is not None:
                codes[run_id] = proc.returncode
                del running[run_id]
                log.info("%s finished with exit code %d", run_id, proc.returncode)
        time.sleep(0.5)
    return codes


def missing_results(specs: Sequence[RunSpec], out: Path) -> List[str]:
    """Run ids of ``specs`` without a ``result.json`` under ``out``."""
    return [s.run_id for s in specs if not (run_dir(out, s) / RESULT_FILE).is_file()]
