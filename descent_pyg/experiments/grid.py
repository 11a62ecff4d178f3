"""The experiment grid: which models are trained, on which airports, with which settings and seeds.

Every model of a comparison starts from the quickstart's config (``configs/cpu/quickstart.yaml``, today's
default model at CPU scale) and differs from it only by the overrides of its *cell*; every model trains a
fixed number of epochs (no wall-clock budget), so a busy machine changes how long a run takes, never what it
computes. A run is named by ``(experiment, scope, cell, seed)``; ``seed`` is the training seed
(``train.seed``): the data root, and so the test scenes and their focal agents, are the same for every seed.

Experiments and cells:

- ``ablation`` (per airport): ``prs`` (the default context), ``radius`` (every segment within 300 m),
  ``topk`` (the 50 nearest segments), ``no_map`` (PRS context built, but no segment -> agent messages in the
  scene encoder: what the map context adds beyond the route decoder's anchors).
- ``decoder`` (per airport): ``query`` (the paper's k learned mode queries); its route-decoder partner is the
  ablation's ``prs`` run of the same airport and seed. ``query_radius`` and ``query_topk``: the query decoder
  with the other two samplers, i.e. the sampler ablation for a decoder that has no route anchors.
- ``multi`` (scope ``multi``; every model on the same per-airport scene caps): ``joint`` (one model on all
  :data:`MULTI_AIRPORTS`, balanced batches), ``single-<ICAO>`` (one model per airport), ``loo-<ICAO>``
  (trained on the others, tested on ``<ICAO>`` alone).
- ``baselines``: constant velocity and map following on an experiment's test scenes (no training, no seed).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Sequence, Tuple

from descent_pyg.core.config_files import config_path
from descent_pyg.core.errors import DescentInputError

EXPERIMENTS = ("ablation", "decoder", "multi")
ABLATION_CELLS = ("prs", "radius", "topk", "no_map")
DECODER_CELLS = ("query", "query_radius", "query_topk")
ABLATION_AIRPORTS = ("KMDW", "KSFO")
DECODER_AIRPORTS = ("KMDW",)
MULTI_AIRPORTS = ("KMDW", "KSFO", "KBOS", "PANC")
MULTI_HELD_OUT = ("KMDW", "PANC")
# Scene caps of every multi-airport model, per airport and split: the joint model sees four airports' caps,
# a single-airport model one, so the comparison is about what the other airports add.
MULTI_MAX_SCENES = 500
MULTI_MAX_VAL_SCENES = 200
DEFAULT_EPOCHS = 5
# Every model is scored on the same seeded subset of at most this many test scenes per airport and focal
# strategy (data.max_test_scenes): enough for paired intervals at a quarter of the scoring time of KMDW's test day.
EVAL_MAX_TEST_SCENES = 600
BASELINES = "baselines"

CELL_OVERRIDES: Dict[str, Dict[str, object]] = {
    "prs": {},
    "radius": {"sampler.name": "radius", "sampler.radius_m": 300.0},
    "topk": {"sampler.name": "topk", "sampler.topk": 50},
    "no_map": {"model.map_context": False},
    "query": {"model.decoder": "query"},
    "query_radius": {"model.decoder": "query", "sampler.name": "radius", "sampler.radius_m": 300.0},
    "query_topk": {"model.decoder": "query", "sampler.name": "topk", "sampler.topk": 50},
}


def base_config_path() -> Path:
    """The config every experiment model starts from (the shipped ``cpu/quickstart.yaml``)."""
    return config_path("cpu/quickstart.yaml")


@dataclass(frozen=True)
class RunSpec:
    """One model to train and score (or, for ``cell == "baselines"``, the baselines to score).

    Attributes:
        experiment: one of :data:`EXPERIMENTS`.
        scope: the airport (ablation, decoder) or ``"multi"``.
        cell: the variant (see the module docstring).
        seed: training seed; ``None`` for baselines.
        train_airports: airports of the training scenes.
        test_airports: airports of the test scenes.
        overrides: config keys that differ from the base config (dotted keys).
    """

    experiment: str
    scope: str
    cell: str
    seed: int | None
    train_airports: Tuple[str, ...]
    test_airports: Tuple[str, ...]
    overrides: Tuple[Tuple[str, object], ...] = field(default=())

    @property
    def run_id(self) -> str:
        """Folder name of the run: ``<scope>_<cell>_s<seed>`` (lower case; ``<scope>_<cell>`` for baselines)."""
        tail = "" if self.seed is None else f"_s{self.seed}"
        return f"{self.scope}_{self.cell}{tail}".lower()

    @property
    def is_baseline(self) -> bool:
        return self.cell == BASELINES

    def config_overrides(self, data_root: Path, run_dir: Path, epochs: int) -> Dict[str, object]:
        """Every override of the base config for this run (the spec's own, data, output, seed, epochs)."""
        ov: Dict[str, object] = {"data.data_root": str(data_root), "data.airports": list(self.train_airports),
                                 "train.out_dir": str(run_dir), "train.max_epochs": int(epochs),
                                 "train.max_minutes": 0.0}
        if self.seed is not None:
            ov["train.seed"] = int(self.seed)
        ov.update(dict(self.overrides))
        return ov


def _single(experiment: str, airport: str, cell: str, seed: int | None) -> RunSpec:
    return RunSpec(experiment, airport, cell, seed, (airport,), (airport,),
                   tuple(sorted(CELL_OVERRIDES.get(cell, {}).items())))


def _multi_caps() -> Dict[str, object]:
    return {"data.max_scenes_per_split": MULTI_MAX_SCENES, "data.max_val_scenes": MULTI_MAX_VAL_SCENES}


def _multi(cell: str, seed: int | None) -> RunSpec:
    caps = _multi_caps()
    if cell in ("joint", BASELINES):
        train = MULTI_AIRPORTS
        ov = {**caps, "data.balanced": True} if cell == "joint" else caps
        return RunSpec("multi", "multi", cell, seed, train, MULTI_AIRPORTS, tuple(sorted(ov.items())))
    kind, _, icao = cell.partition("-")
    icao = icao.upper()
    if kind == "single" and icao in MULTI_AIRPORTS:
        return RunSpec("multi", "multi", cell, seed, (icao,), (icao,), tuple(sorted(caps.items())))
    if kind == "loo" and icao in MULTI_AIRPORTS:
        rest = tuple(a for a in MULTI_AIRPORTS if a != icao)
        return RunSpec("multi", "multi", cell, seed, rest, (icao,),
                       tuple(sorted({**caps, "data.balanced": True}.items())))
    raise DescentInputError(f"unknown multi-airport cell {cell!r}; use joint, single-<ICAO> or loo-<ICAO> with ICAO in "
                            f"{list(MULTI_AIRPORTS)}", field="--cell")


def multi_cells() -> List[str]:
    return (["joint"] + [f"single-{a.lower()}" for a in MULTI_AIRPORTS] + [f"loo-{a.lower()}" for a in MULTI_HELD_OUT])


def spec(experiment: str, scope: str, cell: str, seed: int | None) -> RunSpec:
    """The run named by its four parts (what ``descent experiments run`` takes).

    Raises:
        DescentInputError: for a name outside the grid.
    """
    if cell == BASELINES:
        seed = None
    elif seed is None:
        raise DescentInputError("a trained cell needs --seed", field="--seed")
    if experiment == "multi":
        return _multi(cell, seed)
    cells = {"ablation": ABLATION_CELLS, "decoder": DECODER_CELLS}.get(experiment)
    if cells is None:
        raise DescentInputError(f"unknown experiment {experiment!r}; choose one of {list(EXPERIMENTS)}", field="experiment")
    if cell != BASELINES and cell not in cells:
        raise DescentInputError(f"unknown {experiment} cell {cell!r}; choose one of {list(cells)}", field="--cell")
    return _single(experiment, scope.upper(), cell, seed)


def grid(experiment: str, seeds: Sequence[int], airports: Sequence[str] | None = None,
         cells: Sequence[str] | None = None) -> List[RunSpec]:
    """Every run of ``experiment`` for ``seeds``, seed-major (all cells of the first seed, then the next), so a
    grid stopped early holds whole seeds; the baselines come first (they are cheap)."""
    if experiment == "multi":
        names = list(cells or multi_cells())
        runs = [_multi(BASELINES, None)]
        return runs + [_multi(c, s) for s in seeds for c in names]
    default_airports = ABLATION_AIRPORTS if experiment == "ablation" else DECODER_AIRPORTS
    names = list(cells or (ABLATION_CELLS if experiment == "ablation" else DECODER_CELLS))
    scopes = [a.upper() for a in (airports or default_airports)]
    runs = [spec(experiment, a, BASELINES, None) for a in scopes]
    return runs + [spec(experiment, a, c, s) for s in seeds for a in scopes for c in names]
