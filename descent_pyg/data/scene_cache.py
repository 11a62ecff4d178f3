"""Keep built scene graphs in memory, so that epochs after the first skip scene construction.

A scene of :class:`~descent_pyg.data.dataset.AmeliaSceneDataset` is a pure function of its index (the
training split's focal draws are seeded per scene), so a cached graph is the one the dataset would
build again. Building a batch of 32 scenes took 0.26 s against 0.51 s for its forward and backward pass
at the quickstart settings (RESULTS.md, "Training throughput"); a KMDW scene with its routes takes ~60-140 kB, so
the cache is bounded by a scene count.
The cache lives in the process that indexes it: it helps with ``train.num_workers: 0`` (each worker
process of a loader would fill and drop its own copy every epoch).
"""

from __future__ import annotations

from typing import Dict

from torch.utils.data import Dataset
from torch_geometric.data import HeteroData


class CachedScenes(Dataset):
    """``dataset``'s scenes, the first ``capacity`` distinct ones kept after they are first built.

    Args:
        dataset: An :class:`~descent_pyg.data.dataset.AmeliaSceneDataset` (anything with ``__len__``,
            ``__getitem__``, ``airports``, ``cfg`` and ``airfields()``).
        capacity: Most scenes kept (> 0).
    """

    def __init__(self, dataset, capacity: int) -> None:
        if capacity <= 0:
            raise ValueError(f"cache capacity must be positive, got {capacity}")
        self.dataset, self.capacity = dataset, int(capacity)
        self.airports, self.cfg = dataset.airports, dataset.cfg
        self._scenes: Dict[int, HeteroData] = {}

    def airfields(self):
        return self.dataset.airfields()

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, i: int) -> HeteroData:
        i = int(i)
        scene = self._scenes.get(i)
        if scene is None:
            scene = self.dataset[i]
            if len(self._scenes) < self.capacity:
                self._scenes[i] = scene
        return scene

    def set_epoch(self, epoch: int) -> bool:
        """The dataset's :meth:`set_epoch`; what the cache holds is dropped when the dataset's items change."""
        changed = bool(getattr(self.dataset, "set_epoch", lambda _: False)(epoch))
        if changed:
            self._scenes.clear()
        return changed

    @property
    def cached(self) -> int:
        """Scenes held now."""
        return len(self._scenes)
