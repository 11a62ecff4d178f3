"""PyG ``Dataset`` of DESCENT scene heterographs over an Amelia-layout data root.

Works unchanged on a real Amelia-10 download and on the simulator's output (same layout). Scenes come
from the compact :class:`~descent_pyg.data.scene_index.SceneIndex` (built once per airport and cached as
one ``.npz``); each item is built on the fly: focal agent (fixed per scene by a seeded draw or by the
critical score; with ``data.focal_redraw`` the training split draws again every epoch,
:meth:`AmeliaSceneDataset.set_epoch`), context segments from the configured sampler, heterograph.
"""

from __future__ import annotations

import logging
from pathlib import Path
from types import SimpleNamespace
from typing import Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
from torch_geometric.data import Dataset, HeteroData

from descent_pyg.core.config import Config
from descent_pyg.data.criticality import scoring_hold_lines_km
from descent_pyg.data.focal import select_focal
from descent_pyg.data.heterograph import to_heterodata
from descent_pyg.data.scene_index import SceneIndex, build_airport_index
from descent_pyg.data.scene_items import AirportScenes, build_scene_items
from descent_pyg.data.splits import make_splits
from descent_pyg.maps.airfield import Airfield, load_airfield
from descent_pyg.sampling.samplers import ContextSampler, build_sampler

log = logging.getLogger(__name__)

SPLITS = ("train", "val", "test")


def split_scene_ids(index: SceneIndex, icao: str, split: str, split_type: str, seed: int) -> np.ndarray:
    """Scene ids of ``index`` whose CSV belongs to ``split`` under Amelia's split rule."""
    stems = [p.stem for p in index.paths]
    parts = make_splits(icao, stems, split_type, seed)
    wanted = {entry.split("/", 1)[1] for entry in parts[split]}
    file_ok = np.array([s in wanted for s in stems], dtype=bool)
    return np.flatnonzero(file_ok[index.scene_file]) if len(stems) else np.zeros(0, dtype=np.int64)


def choose_focals(index: SceneIndex, scene_ids: np.ndarray, strategy: str, seed: Union[int, Tuple[int, ...]]) -> np.ndarray:
    """Focal agent of each scene, seeded per scene id: ``default_rng((*seed, scene_id))``."""
    key = (seed,) if isinstance(seed, int) else tuple(seed)
    out = np.empty(len(scene_ids), dtype=np.int64)
    for j, s in enumerate(scene_ids):
        lo, hi = int(index.ptr[s]), int(index.ptr[s + 1])
        view = SimpleNamespace(valid=index.agent_valid[lo:hi], scores=index.agent_scores[lo:hi])
        out[j] = select_focal(view, strategy, np.random.default_rng((*key, int(s))))
    return out


def focal_seed(cfg: Config, split: str) -> int:
    """Seed of the random focal draws: ``train.seed`` for the training split; for validation and test the
    evaluation seed (``data.eval_seed``, default ``data.split_seed``), so every model and baseline compared
    is scored on the same focal agents whatever its training seed."""
    if split == "train":
        return cfg.train.seed
    return cfg.data.split_seed if cfg.data.eval_seed is None else cfg.data.eval_seed


def build_item(part: AirportScenes, sid: int, focal: int, cfg: Config,
               sampler: Optional[ContextSampler] = None) -> HeteroData:
    """The heterograph of scene ``sid`` of ``part`` with agent row ``focal`` as the focal agent.

    Args:
        part: The airport's scenes (index, airfield, sampler).
        sid: Scene id in ``part.index``.
        focal: Row of the focal agent within the scene.
        cfg: The configuration (``scenes``, ``sampler``).
        sampler: Overrides ``part.sampler`` (e.g. to compare samplers on one scene).
    """
    return build_items(part, [sid], [focal], cfg, sampler)[0]


def build_items(part: AirportScenes, sids: Sequence[int], focals: Sequence[int], cfg: Config,
                sampler: Optional[ContextSampler] = None) -> List[HeteroData]:
    """:func:`build_item` of several scenes of one airport, with the per-agent work done once for all.

    The agents of all scenes go through :func:`~descent_pyg.data.scene_arrays.agent_tensors` (row-wise) and
    :func:`~descent_pyg.sampling.association.current_segments` (grouped by scene) in one call each
    (:func:`~descent_pyg.data.scene_items.build_scene_items`); every item equals the one built alone.
    """
    return [to_heterodata(scene) for scene in build_scene_items(part, sids, focals, cfg, sampler)]


class AmeliaSceneDataset(Dataset):
    """Scenes of one split over one or more airports.

    Args:
        cfg: the experiment configuration (``data``, ``scenes``, ``sampler``, ``maps`` sections).
        split: ``train``, ``val`` or ``test``.
        data_root: overrides ``cfg.data.data_root``.
        airports: overrides ``cfg.data.airports``.
        focal: overrides ``cfg.data.focal`` (``random``, ``critical``, ``amelia_top5``).
        transform: PyG-style transform applied to each ``HeteroData``.

    Each item is a ``HeteroData`` as documented in :mod:`descent_pyg.core.keys`, with graph attributes
    ``airport``, ``file``, ``frame`` (Frame value at the last history step) and ``agent_id``.
    """

    def __init__(self, cfg: Config, split: str, data_root: Optional[Path] = None, airports: Optional[Sequence[str]] = None,
                 focal: Optional[str] = None, transform: Optional[Callable] = None) -> None:
        if split not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
        root = data_root if data_root is not None else cfg.data.data_root
        if root is None:
            raise ValueError("no data root: set data.data_root or pass data_root")
        self.cfg, self.split, self.data_root = cfg, split, Path(root)
        self.focal_strategy = focal or cfg.data.focal
        self.parts: List[AirportScenes] = [self._load_airport(icao) for icao in (airports or cfg.data.airports)]
        if cfg.data.balanced and len(self.parts) > 1:
            self._balance()
        self._offsets = np.cumsum([0] + [len(p.scenes) for p in self.parts])
        self._focal_epoch = 0  # the epoch whose focal draws the parts hold (set_epoch)
        super().__init__(root=None, transform=transform)

    def _load_airport(self, icao: str) -> AirportScenes:
        cfg = self.cfg
        af = load_airfield(icao, data_root=self.data_root, cfg=cfg.maps)
        index = build_airport_index(self.data_root, icao, cfg.scenes, scoring_hold_lines_km(self.data_root, icao, af))
        if not index.paths:
            log.warning("no trajectory files for %s under %s", icao, self.data_root)
        ids = split_scene_ids(index, icao, self.split, cfg.data.split_type, cfg.data.split_seed)
        ids = ids[:: max(1, cfg.data.scene_stride)]
        cap = cfg.data.max_scenes_per_split
        split_cap = {"val": cfg.data.max_val_scenes, "test": cfg.data.max_test_scenes}.get(self.split)
        if split_cap is not None:
            cap = split_cap if cap is None else min(cap, split_cap)
        if cap is not None and len(ids) > cap:
            keep = np.random.default_rng(cfg.data.split_seed).choice(len(ids), cap, replace=False)
            ids = ids[np.sort(keep)]
        focal = choose_focals(index, ids, self.focal_strategy, focal_seed(cfg, self.split))
        log.info("%s %s: %d scenes", icao, self.split, len(ids))
        return AirportScenes(icao, af, build_sampler(af, cfg.sampler), index, ids, focal)

    def set_epoch(self, epoch: int) -> bool:
        """With ``data.focal_redraw`` (training split): the focal agents of ``epoch``, drawn by
        ``default_rng((train.seed, epoch, scene_id))``; epoch 0 keeps the draws of a dataset without it. Returns
        whether the items changed (a scene cache in front must then drop what it holds; the ``critical`` strategy's
        draws never change)."""
        if not (self.cfg.data.focal_redraw and self.split == "train") or epoch == self._focal_epoch:
            return False
        seed = focal_seed(self.cfg, self.split)
        changed = False
        for part in self.parts:
            focal = choose_focals(part.index, part.scenes, self.focal_strategy, seed if epoch == 0 else (seed, epoch))
            changed |= not np.array_equal(focal, part.focal)
            part.focal = focal
        self._focal_epoch = epoch
        return changed

    def _balance(self) -> None:
        """Amelia's balancing: each airport cut to the smallest airport's count (seeded shuffle)."""
        n = min(len(p.scenes) for p in self.parts)
        rng = np.random.default_rng(self.cfg.data.split_seed)
        for p in self.parts:
            keep = np.sort(rng.permutation(len(p.scenes))[:n])
            p.scenes, p.focal = p.scenes[keep], p.focal[keep]

    @property
    def airports(self) -> List[str]:
        return [p.icao for p in self.parts]

    def len(self) -> int:
        return int(self._offsets[-1])

    def locate(self, idx: int) -> tuple:
        """``(part, position within part)`` of global item ``idx``."""
        a = int(np.searchsorted(self._offsets, idx, side="right") - 1)
        return self.parts[a], idx - int(self._offsets[a])

    def get(self, idx: int) -> HeteroData:
        part, j = self.locate(idx)
        return build_item(part, int(part.scenes[j]), int(part.focal[j]), self.cfg)

    def __getitems__(self, idx: Sequence[int]) -> List[HeteroData]:
        """``[self[i] for i in idx]`` (what ``DataLoader`` asks for one batch), built per airport in bulk."""
        out: List[Optional[HeteroData]] = [None] * len(idx)
        groups: Dict[int, tuple] = {}
        for slot, i in enumerate(idx):
            part, j = self.locate(int(self.indices()[int(i)]))
            slots, rows = groups.setdefault(id(part), (part, [], []))[1:]
            slots.append(slot)
            rows.append(j)
        for part, slots, rows in groups.values():
            for slot, item in zip(slots, build_items(part, part.scenes[rows], part.focal[rows], self.cfg)):
                out[slot] = item if self.transform is None else self.transform(item)
        return out

    def airfields(self) -> Dict[str, Airfield]:
        return {p.icao: p.airfield for p in self.parts}
