"""Per-scene metric values of an evaluation, kept for paired comparisons between models.

Two models scored on the same test scenes (same data root, split and focal agents) can be compared scene
by scene: :mod:`descent_pyg.experiments.paired` bootstraps the mean of their differences. A scene is keyed by
its track file, the Frame value at its last history step and the focal agent's ID, so the pairing does not
depend on the order in which scenes were scored.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Dict, List, Mapping, Sequence

import torch

from descent_pyg.core import keys as K

SCENE_METRICS = ("xy_2d/ade@20", "xy_2d/fde@20", "xy_2d/ade@50", "xy_2d/fde@50")


def per_scene(batch, key: str) -> list:
    """A graph-level attribute of a batch as one value per scene (PyG gives a tensor, a list, or one value)."""
    v = batch[key]
    v = v.tolist() if torch.is_tensor(v) else v
    return list(v) if isinstance(v, (list, tuple)) else [v]


def scene_keys(batch) -> List[str]:
    """``"<file stem>:<frame>:<agent id>"`` of every scene of a batch."""
    files = [Path(str(f)).stem for f in per_scene(batch, "file")]
    return [f"{f}:{int(fr)}:{int(a)}" for f, fr, a in zip(files, per_scene(batch, "frame"), per_scene(batch, "agent_id"))]


def keys_digest(keys: Sequence[str]) -> str:
    """A short digest of an ordered scene list: equal digests mean the same scenes in the same order."""
    return hashlib.sha256("\n".join(keys).encode()).hexdigest()[:16]


def context_sizes(batch) -> Dict[str, List[int]]:
    """Segments and agents in each scene's context graph: ``{"segments": [B], "agents": [B]}``."""
    b = batch.num_graphs
    out = {}
    for name, node in (("segments", K.SEGMENT), ("agents", K.AGENT)):
        index = batch[node].batch if node in batch.node_types and batch[node].num_nodes else torch.zeros(0, dtype=torch.long)
        out[name] = torch.bincount(index, minlength=b).tolist()
    return out


class SceneValues:
    """Per-scene values of one predictor, grouped by ``(airport, focal strategy)``.

    ``add`` takes the per-sample metric tensors of a batch; ``to_dict`` returns
    ``{airport: {strategy: {"keys": [N], "manoeuvre": [N], "segments": [N], "agents": [N], <metric>: [N]}}}``,
    metric values in metres rounded to 0.1 m (``None`` for a scene the metric is undefined for).
    """

    def __init__(self, metrics: Sequence[str] = SCENE_METRICS) -> None:
        self.metrics = tuple(metrics)
        self._rows: Dict[tuple, Dict[str, list]] = {}

    def add(self, values: Mapping[str, torch.Tensor], batch, strategy: str, airports: Sequence[str],
            manoeuvre: Sequence[str]) -> None:
        """Add one batch: ``values`` maps metric names to ``[B]`` tensors; ``airports`` and ``manoeuvre`` give
        each scene's airport and manoeuvre class."""
        keys, sizes = scene_keys(batch), context_sizes(batch)
        cols = {m: values[m].detach().double().cpu().tolist() for m in self.metrics}
        for i, (icao, key) in enumerate(zip(airports, keys)):
            row = self._rows.setdefault((icao.upper(), strategy), {"keys": [], "manoeuvre": [], "segments": [], "agents": [],
                                                                   **{m: [] for m in self.metrics}})
            row["keys"].append(key)
            row["manoeuvre"].append(manoeuvre[i])
            row["segments"].append(sizes["segments"][i])
            row["agents"].append(sizes["agents"][i])
            for m in self.metrics:
                v = cols[m][i]
                row[m].append(None if v != v else round(v, 1))

    def to_dict(self) -> Dict[str, Dict[str, Dict[str, list]]]:
        out: Dict[str, Dict[str, Dict[str, list]]] = {}
        for (icao, strategy), row in sorted(self._rows.items()):
            out.setdefault(icao, {})[strategy] = row
        return out
