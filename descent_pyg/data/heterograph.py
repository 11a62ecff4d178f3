"""Scene arrays -> PyG ``HeteroData`` (schema in :mod:`descent_pyg.core.keys`), and an airfield's whole segment graph.

The arrays themselves are built in numpy by :mod:`descent_pyg.data.scene_arrays`; this module is the only step
that needs torch.
"""

from __future__ import annotations

from typing import Optional, Tuple

import numpy as np
import torch
from torch_geometric.data import HeteroData

from descent_pyg.core import keys as K
from descent_pyg.core.config import SceneConfig
from descent_pyg.data.scene_arrays import SceneArrays, build_scene_arrays


def to_heterodata(scene: SceneArrays) -> HeteroData:
    """The ``HeteroData`` of ``scene`` (arrays shared with the tensors where already contiguous)."""
    data = HeteroData()
    for key, attrs in scene.stores.items():
        store = data[key]
        for name, value in attrs.items():
            store[name] = torch.from_numpy(np.ascontiguousarray(value)) if isinstance(value, np.ndarray) else value
    for key, value in scene.meta.items():
        data[key] = value
    return data


def build_scene_graph(
    agents: dict,
    focal: int,
    seg_ids: np.ndarray,
    cur_seg_global: np.ndarray,
    segments,
    cfg: SceneConfig,
    meta: Optional[dict] = None,
    routes: Optional[Tuple[np.ndarray, np.ndarray]] = None,
) -> HeteroData:
    """:func:`~descent_pyg.data.scene_arrays.build_scene_arrays` (same arguments) as a ``HeteroData``."""
    return to_heterodata(build_scene_arrays(agents, focal, seg_ids, cur_seg_global, segments, cfg, meta, routes))


def airfield_to_pyg(af: "object") -> HeteroData:
    """The whole segment graph of an airfield (:class:`~descent_pyg.maps.airfield.Airfield`) in PyG form.

    Shapes:
        ``segment`` store: points ``[N, P, 2]`` float32 (segment frames), pos ``[N, 2]``, yaw, seg_type,
        length, runway_id ``[N]``; ``('segment', 'succ', 'segment').edge_index`` ``[2, E]``.
    """
    s = af.segments
    data = HeteroData()
    store = data[K.SEGMENT]
    store.points = torch.from_numpy(s.local_points.copy())
    store.pos = torch.from_numpy(s.center.astype(np.float32))
    store.yaw = torch.from_numpy(s.heading.astype(np.float32))
    store.seg_type = torch.from_numpy(s.seg_type.copy())
    store.length = torch.from_numpy(s.length.astype(np.float32))
    store.runway_id = torch.from_numpy(s.runway_id.copy())
    store.num_nodes = len(s)
    data[K.SUCC].edge_index = torch.from_numpy(s.succ.copy())
    data.airport = af.icao
    return data
