"""Averages per-sample metrics grouped by (airport, focal strategy), excluding and counting NaN samples."""

from __future__ import annotations

from collections import defaultdict
from typing import Dict, Mapping, Sequence, Union

import torch

ALL = "all"


class MetricAccumulator:
    """Running sums of per-sample metric values per (airport, strategy, metric).

    ``compute()`` returns ``{airport: {strategy: {metric: mean, "count": n, "nan_excluded": {metric: n}}}}``
    with an extra airport ``"all"`` pooling every sample (a mean over samples, like Amelia's MeanMetric).
    """

    def __init__(self) -> None:
        self._sum: Dict[tuple, float] = defaultdict(float)
        self._n: Dict[tuple, int] = defaultdict(int)
        self._nan: Dict[tuple, int] = defaultdict(int)
        self._samples: Dict[tuple, int] = defaultdict(int)

    def update(self, values: Mapping[str, torch.Tensor], airports: Union[str, Sequence[str]], strategy: str) -> None:
        """Add a batch. ``values`` maps metric name -> ``[B]``; ``airports`` is one code or ``B`` codes."""
        batch = next(iter(values.values())).shape[0] if values else 0
        codes = [airports] * batch if isinstance(airports, str) else list(airports)
        if len(codes) != batch:
            raise ValueError(f"{len(codes)} airport codes for a batch of {batch}")
        for icao in set(codes):
            sel = torch.tensor([c == icao for c in codes], dtype=torch.bool)
            for group in ((icao.upper(), strategy), (ALL, strategy)):
                self._samples[group] += int(sel.sum())
                for name, val in values.items():
                    v = val.detach().double().cpu()[sel]
                    finite = ~torch.isnan(v)
                    self._sum[group + (name,)] += float(v[finite].sum())
                    self._n[group + (name,)] += int(finite.sum())
                    self._nan[group + (name,)] += int((~finite).sum())

    def compute(self) -> Dict[str, Dict[str, Dict[str, object]]]:
        out: Dict[str, Dict[str, Dict[str, object]]] = {}
        for (icao, strategy, name), total in sorted(self._sum.items()):
            node = out.setdefault(icao, {}).setdefault(strategy, {"count": self._samples[(icao, strategy)],
                                                                  "nan_excluded": {}})
            n = self._n[(icao, strategy, name)]
            node[name] = total / n if n else float("nan")
            node["nan_excluded"][name] = self._nan[(icao, strategy, name)]
        return out

    def reset(self) -> None:
        self.__init__()
