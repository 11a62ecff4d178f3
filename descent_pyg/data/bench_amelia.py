"""Whole-process scene indexing, ``descent scenes`` against AmeliaScenes' ``SceneProcessor``, side by side.

Each repeat runs both as child processes on the same data root, one after the other (the order alternates),
and takes each child's wall time and CPU time (user + system, from ``os.wait4``). ``descent scenes`` gets a
fresh copy of the root every time, so its scene index is built, not loaded from ``<root>/scene_index``.
The reference processes the airport's CSVs with the protocol's settings (``hist_len`` 10, ``pred_lens``
[20, 50], 2 to 40 agents, 2 valid points, scores and agent orders included, one process, ``seed`` 42) and
writes its scene pickles into a temporary folder. AmeliaScenes is not a dependency: pass the folder of a
checkout (``--amelia-scenes``) and, when its requirements live elsewhere, the interpreter that has them
(``--amelia-python``).
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from descent_pyg.core.errors import DescentInputError

AMELIA_CHILD = """
import sys
from easydict import EasyDict
from amelia_scenes.processing.scene_processor import SceneProcessor
root, icao, skip, graph_dir, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4], sys.argv[5]
cfg = EasyDict(airport=icao, in_data_dir=root + "/raw_trajectories", out_data_dir=out, out_summary_dir=out + "/summary",
               parallel=False, overwrite=True, add_scores_meta=True, seed=42, pred_lens=[20, 50], hist_len=10,
               skip=skip, min_agents=2, max_agents=40, min_valid_points=2, jobs=1, assets_dir=root + "/assets",
               graph_data_dir=graph_dir, perc_process=1.0)
SceneProcessor(cfg).process_data()
"""


def timed_child(cmd: List[str], env: Dict[str, str], timeout: float) -> Tuple[float, float, str]:
    """Run ``cmd``; ``(wall s, CPU s of the child, stdout)``. Raises ``RuntimeError`` with its output when it fails."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(timeout=timeout)
        wall = time.perf_counter() - t0
    finally:
        proc.kill()
        proc.wait()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[:4])} ... exited {proc.returncode}:\n{out[-2000:]}\n{err[-2000:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), out


def graph_dir(root: Path, icao: str) -> Path:
    """The ``graph_data_*`` folder of ``root`` holding ``<icao>/semantic_graph.pkl`` (``a10v01os`` first)."""
    found = sorted(root.glob(f"graph_data_*/{icao.lower()}/semantic_graph.pkl"),
                   key=lambda p: (p.parent.parent.name != "graph_data_a10v01os", str(p)))
    if not found:
        raise DescentInputError(f"no graph_data_*/{icao.lower()}/semantic_graph.pkl (AmeliaScenes needs it)", file=root)
    return found[0].parent.parent


def _copy_root(root: Path, dest: Path) -> Path:
    """``root`` without its ``scene_index`` folder, copied to ``dest``."""
    shutil.copytree(root, dest, ignore=lambda d, names: ["scene_index"] if Path(d) == root else [])
    return dest


def bench_scenes_vs_amelia(root: Path, icao: str, skip: int = 1, repeats: int = 3,
                           amelia_dir: Optional[Path] = None, amelia_python: Optional[str] = None,
                           timeout: float = 900.0) -> Dict[str, object]:
    """Median wall and CPU seconds of both whole processes, their ratio and the scenes each wrote.

    Args:
        root: Amelia-layout data root (``raw_trajectories/<icao>/*.csv``, ``assets/<icao>/limits.json``,
            ``graph_data_*/<icao>/semantic_graph.pkl``).
        icao: the airport.
        skip: window stride of both.
        repeats: runs of each.
        amelia_dir: an AmeliaScenes checkout (``None``: time ``descent scenes`` alone).
        amelia_python: interpreter with AmeliaScenes' requirements (default: this one).
        timeout: seconds allowed to one child.
    """
    root, icao = Path(root), icao.upper()
    if not (root / "raw_trajectories" / icao.lower()).is_dir():
        raise DescentInputError(f"no raw_trajectories/{icao.lower()} folder", file=root)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    times: Dict[str, List[Tuple[float, float]]] = {"descent": [], "amelia": []}
    scenes: Dict[str, int] = {}
    with tempfile.TemporaryDirectory(prefix="descent_bench_scenes_") as tmp:
        for rep in range(repeats):
            order = ("descent", "amelia") if rep % 2 == 0 else ("amelia", "descent")
            for tool in order:
                work = Path(tmp) / f"{tool}_{rep}"
                if tool == "descent":
                    copy = _copy_root(root, work)
                    cmd = [sys.executable, "-m", "descent_pyg.cli.main", "scenes", "--data-root", str(copy),
                           "--airport", icao, "--skip", str(skip), "--json"]
                    wall, cpu, out = timed_child(cmd, env, timeout)
                    scenes["descent"] = int(json.loads(out)["scenes"])
                elif amelia_dir is not None:
                    cmd = [amelia_python or sys.executable, "-c", AMELIA_CHILD, str(root.resolve()), icao.lower(),
                           str(skip), str(graph_dir(root, icao).resolve()), str(work)]
                    wall, cpu, _ = timed_child(cmd, {**env, "PYTHONPATH": str(Path(amelia_dir).resolve())}, timeout)
                    scenes["amelia"] = len(list((work / icao.lower()).rglob("*.pkl")))
                else:
                    continue
                times[tool].append((wall, cpu))
                shutil.rmtree(work, ignore_errors=True)
    res: Dict[str, object] = {"airport": icao, "skip": skip, "repeats": repeats, "scenes": scenes}
    for tool, pairs in times.items():
        if pairs:
            res[tool] = {"wall_s": statistics.median(w for w, _ in pairs), "cpu_s": statistics.median(c for _, c in pairs),
                         "runs": [[round(w, 3), round(c, 3)] for w, c in pairs]}
    if times["amelia"]:
        res["ratio_wall"] = res["amelia"]["wall_s"] / res["descent"]["wall_s"]
        res["ratio_cpu"] = res["amelia"]["cpu_s"] / res["descent"]["cpu_s"]
    return res
