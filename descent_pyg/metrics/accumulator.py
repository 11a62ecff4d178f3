"""Averages per-sample metrics grouped by (airport, focal strategy[, breakdown and label]), excluding and counting NaN
samples."""

from __future__ import annotations

from collections import defaultdict
from typing import Dict, Mapping, Optional, Sequence, Union

import torch

ALL = "all"
BY_CLASS = "by_manoeuvre"
BY_OPERATION = "by_operation"  # metrics/operation.py
TURNING_BY_OPERATION = "turning_by_operation"  # the turning scenes only, by operation
# by the scene's track file (one hour of one airport: the runway configuration in use can change from one to the next)
BY_FILE = "by_file"
BREAKDOWNS = (BY_CLASS, BY_OPERATION, TURNING_BY_OPERATION, BY_FILE)


class MetricAccumulator:
    """Running sums of per-sample metric values per (airport, strategy, breakdown, label, metric).

    ``compute()`` returns ``{airport: {strategy: {metric: mean, "count": n, "nan_excluded": {metric: n},
    "by_manoeuvre": {class: {metric: mean, "count": n, "nan_excluded": {...}}}, <breakdown>: {...}}}}`` with an
    extra airport ``"all"`` pooling every sample (a mean over samples, like Amelia's MeanMetric). A breakdown
    (``by_manoeuvre`` from ``classes``, others from ``breakdowns``) is present when samples were added with its
    labels; a sample whose label is ``""`` is left out of that breakdown only.
    """

    def __init__(self) -> None:
        self._sum: Dict[tuple, float] = defaultdict(float)
        self._n: Dict[tuple, int] = defaultdict(int)
        self._nan: Dict[tuple, int] = defaultdict(int)
        self._samples: Dict[tuple, int] = defaultdict(int)

    def update(self, values: Mapping[str, torch.Tensor], airports: Union[str, Sequence[str]], strategy: str,
               classes: Optional[Sequence[str]] = None,
               breakdowns: Optional[Mapping[str, Sequence[str]]] = None) -> None:
        """Add a batch. ``values`` maps metric name -> ``[B]``; ``airports`` is one code or ``B`` codes;
        ``classes`` optionally names each sample's manoeuvre class (``B`` strings, the ``by_manoeuvre`` breakdown);
        ``breakdowns`` maps further breakdown names to ``B`` labels each (``""``: not in that breakdown)."""
        batch = next(iter(values.values())).shape[0] if values else 0
        codes = [airports] * batch if isinstance(airports, str) else list(airports)
        groups = {"": [""] * batch, **({BY_CLASS: list(classes)} if classes is not None else {}),
                  **{name: list(labels) for name, labels in (breakdowns or {}).items()}}
        if len(codes) != batch or any(len(labels) != batch for labels in groups.values()):
            raise ValueError(f"{len(codes)} airport codes and label lists of "
                             f"{sorted({len(v) for v in groups.values()})} for a batch of {batch}")
        for breakdown, labels in groups.items():
            self._add(values, codes, strategy, breakdown, labels)

    def _add(self, values: Mapping[str, torch.Tensor], codes: Sequence[str], strategy: str, breakdown: str,
             labels: Sequence[str]) -> None:
        for icao, label in set(zip(codes, labels)):
            if breakdown and not label:
                continue
            sel = torch.tensor([c == icao and lab == label for c, lab in zip(codes, labels)], dtype=torch.bool)
            for group in ((icao.upper(), strategy, breakdown, label), (ALL, strategy, breakdown, label)):
                self._samples[group] += int(sel.sum())
                for name, val in values.items():
                    v = val.detach().double().cpu()[sel]
                    finite = ~torch.isnan(v)
                    self._sum[group + (name,)] += float(v[finite].sum())
                    self._n[group + (name,)] += int(finite.sum())
                    self._nan[group + (name,)] += int((~finite).sum())

    def compute(self) -> Dict[str, Dict[str, Dict[str, object]]]:
        out: Dict[str, Dict[str, Dict[str, object]]] = {}
        for (icao, strategy, breakdown, label, name), total in sorted(self._sum.items()):
            node = out.setdefault(icao, {}).setdefault(strategy, {"count": self._samples[(icao, strategy, "", "")],
                                                                  "nan_excluded": {}})
            if breakdown:
                node = node.setdefault(breakdown, {}).setdefault(
                    label, {"count": self._samples[(icao, strategy, breakdown, label)], "nan_excluded": {}})
            key = (icao, strategy, breakdown, label, name)
            n = self._n[key]
            node[name] = total / n if n else float("nan")
            node["nan_excluded"][name] = self._nan[key]
        return out

    def reset(self) -> None:
        self.__init__()
