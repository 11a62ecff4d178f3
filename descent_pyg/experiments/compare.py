"""Reading the merged results: run families (one cell, several seeds), per-cell statistics and the paired
comparisons the report prints (PRS against radius and top-K, map context, route against query decoder,
joint against single-airport and leave-one-out training)."""

from __future__ import annotations

import statistics
from dataclasses import dataclass
from typing import Dict, List, Optional, Tuple

import numpy as np

from descent_pyg.experiments.grid import MULTI_AIRPORTS, MULTI_HELD_OUT
from descent_pyg.experiments.paired import PairedDifference, align, paired_bootstrap

Family = Dict[int, Dict]  # seed -> run
STRATEGIES = ("critical", "random")


def families(results: Dict) -> Dict[Tuple[str, str], Family]:
    """``{(scope, cell): {seed: run}}`` of the trained runs; baselines under seed 0."""
    out: Dict[Tuple[str, str], Family] = {}
    for run in results["runs"].values():
        spec = run["spec"]
        out.setdefault((spec["scope"].upper(), spec["cell"]), {})[spec["seed"] or 0] = run
    return out


def value(run: Dict, predictor: str, airport: str, strategy: str, metric: str, breakdown: Optional[str] = None,
          label: Optional[str] = None) -> Optional[float]:
    """One aggregate metric of a run (``None`` when absent or NaN)."""
    node = run["predictors"].get(predictor, {}).get("results", {}).get(airport, {}).get(strategy, {})
    if breakdown:
        node = node.get(breakdown, {}).get(label, {})
    v = node.get(metric)
    return None if v is None or v != v else float(v)


@dataclass(frozen=True)
class CellStat:
    """A metric of one cell over its seeds: mean, sample std (0 for one seed) and the per-seed values."""

    mean: float
    std: float
    values: Tuple[float, ...]
    seeds: Tuple[int, ...]


def cell_stat(family: Family, predictor: str, airport: str, strategy: str, metric: str,
              breakdown: Optional[str] = None, label: Optional[str] = None) -> Optional[CellStat]:
    pairs = [(s, value(r, predictor, airport, strategy, metric, breakdown, label)) for s, r in sorted(family.items())]
    pairs = [(s, v) for s, v in pairs if v is not None]
    if not pairs:
        return None
    vals = tuple(v for _, v in pairs)
    std = statistics.stdev(vals) if len(vals) > 1 else 0.0
    return CellStat(statistics.fmean(vals), std, vals, tuple(s for s, _ in pairs))


@dataclass(frozen=True)
class Comparison:
    """``a - b`` on ``airport``'s test scenes: two cells ``(scope, cell)`` of the same seeds."""

    name: str
    airport: str
    a: Tuple[str, str]
    b: Tuple[str, str]


def comparisons(fams: Dict[Tuple[str, str], Family]) -> List[Comparison]:
    """Every comparison whose two cells were run with at least one common seed."""
    out: List[Comparison] = []
    scopes = sorted({scope for scope, _ in fams if scope != "MULTI"})
    for scope in scopes:
        for name, other in (("PRS - radius", "radius"), ("PRS - top-K", "topk"), ("PRS - no map context", "no_map"),
                            ("route - query decoder", "query")):
            out.append(Comparison(name, scope, (scope, "prs"), (scope, other)))
        for name, other in (("PRS - radius, query decoder", "query_radius"), ("PRS - top-K, query decoder", "query_topk")):
            out.append(Comparison(name, scope, (scope, "query"), (scope, other)))
    for icao in MULTI_AIRPORTS:
        single = ("MULTI", f"single-{icao.lower()}")
        out.append(Comparison("joint - single", icao, ("MULTI", "joint"), single))
        if icao in MULTI_HELD_OUT:
            out.append(Comparison("left out - single", icao, ("MULTI", f"loo-{icao.lower()}"), single))
            out.append(Comparison("left out - joint", icao, ("MULTI", f"loo-{icao.lower()}"), ("MULTI", "joint")))
    return [c for c in out if c.a in fams and c.b in fams and set(fams[c.a]) & set(fams[c.b])]


def _scene_matrix(results: Dict, family: Family, seeds: List[int], airport: str, strategy: str, metric: str,
                  manoeuvre: Optional[str]) -> Tuple[np.ndarray, List[str]]:
    """``[S, N]`` per-scene values of a family on one scene set (the first seed's), and that set's keys."""
    rows, keys = [], None
    for s in seeds:
        node = family[s]["predictors"]["descent"]["scenes"][airport][strategy]
        scene_set = results["scene_sets"][node["set"]]
        if keys is None:
            keys, labels = scene_set["keys"], scene_set["manoeuvre"]
        elif scene_set["keys"] != keys:
            raise ValueError(f"seed {s} of a cell was scored on other {airport} scenes than seed {seeds[0]}")
        rows.append([np.nan if v is None else v for v in node[metric]])
    m = np.asarray(rows, dtype=np.float64)
    if manoeuvre is not None:
        keep = np.asarray([lab == manoeuvre for lab in labels])
        m, keys = m[:, keep], [k for k, f in zip(keys, keep) if f]
    return m, list(keys)


def paired(results: Dict, fams: Dict[Tuple[str, str], Family], comp: Comparison, strategy: str, metric: str,
           manoeuvre: Optional[str] = None) -> PairedDifference:
    """The paired difference of ``comp`` on the scenes both cells were scored on."""
    seeds = sorted(set(fams[comp.a]) & set(fams[comp.b]))
    a, keys_a = _scene_matrix(results, fams[comp.a], seeds, comp.airport, strategy, metric, manoeuvre)
    b, keys_b = _scene_matrix(results, fams[comp.b], seeds, comp.airport, strategy, metric, manoeuvre)
    ia, ib = align(keys_a, keys_b)
    name = f"{comp.name}|{comp.airport}|{strategy}|{metric}|{manoeuvre}"
    return paired_bootstrap(a[:, ia], b[:, ib], name)
