"""Averages per-sample metrics grouped by (airport, focal strategy[, class]), excluding and counting NaN samples."""

from __future__ import annotations

from collections import defaultdict
from typing import Dict, Mapping, Optional, Sequence, Union

import torch

ALL = "all"
BY_CLASS = "by_manoeuvre"


class MetricAccumulator:
    """Running sums of per-sample metric values per (airport, strategy, class, metric).

    ``compute()`` returns ``{airport: {strategy: {metric: mean, "count": n, "nan_excluded": {metric: n},
    "by_manoeuvre": {class: {metric: mean, "count": n, "nan_excluded": {...}}}}}}`` with an extra airport
    ``"all"`` pooling every sample (a mean over samples, like Amelia's MeanMetric); ``by_manoeuvre`` is
    present when samples were added with class labels.
    """

    def __init__(self) -> None:
        self._sum: Dict[tuple, float] = defaultdict(float)
        self._n: Dict[tuple, int] = defaultdict(int)
        self._nan: Dict[tuple, int] = defaultdict(int)
        self._samples: Dict[tuple, int] = defaultdict(int)

    def update(self, values: Mapping[str, torch.Tensor], airports: Union[str, Sequence[str]], strategy: str,
               classes: Optional[Sequence[str]] = None) -> None:
        """Add a batch. ``values`` maps metric name -> ``[B]``; ``airports`` is one code or ``B`` codes;
        ``classes`` optionally names each sample's class (``B`` strings) for the per-class breakdown."""
        batch = next(iter(values.values())).shape[0] if values else 0
        codes = [airports] * batch if isinstance(airports, str) else list(airports)
        labels = [""] * batch if classes is None else list(classes)
        if len(codes) != batch or len(labels) != batch:
            raise ValueError(f"{len(codes)} airport codes and {len(labels)} classes for a batch of {batch}")
        for icao, cls in set(zip(codes, labels)):
            sel = torch.tensor([c == icao and lab == cls for c, lab in zip(codes, labels)], dtype=torch.bool)
            groups = [(icao.upper(), strategy, ""), (ALL, strategy, "")]
            if cls:
                groups += [(icao.upper(), strategy, cls), (ALL, strategy, cls)]
            for group in groups:
                self._samples[group] += int(sel.sum())
                for name, val in values.items():
                    v = val.detach().double().cpu()[sel]
                    finite = ~torch.isnan(v)
                    self._sum[group + (name,)] += float(v[finite].sum())
                    self._n[group + (name,)] += int(finite.sum())
                    self._nan[group + (name,)] += int((~finite).sum())

    def compute(self) -> Dict[str, Dict[str, Dict[str, object]]]:
        out: Dict[str, Dict[str, Dict[str, object]]] = {}
        for (icao, strategy, cls, name), total in sorted(self._sum.items()):
            node = out.setdefault(icao, {}).setdefault(strategy, {"count": self._samples[(icao, strategy, "")],
                                                                  "nan_excluded": {}})
            if cls:
                node = node.setdefault(BY_CLASS, {}).setdefault(cls, {"count": self._samples[(icao, strategy, cls)],
                                                                       "nan_excluded": {}})
            n = self._n[(icao, strategy, cls, name)]
            node[name] = total / n if n else float("nan")
            node["nan_excluded"][name] = self._nan[(icao, strategy, cls, name)]
        return out

    def reset(self) -> None:
        self.__init__()
