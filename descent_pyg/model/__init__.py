"""DESCENT network (imports only ``descent_pyg.core``, torch and torch_geometric).

Public entry points: :class:`Descent`, :data:`SCENE_ENCODERS` / :func:`build_scene_encoder`, and
:func:`focal_index` for picking the focal agents' targets out of a batch.
"""

from descent_pyg.model.descent import Descent
from descent_pyg.model.registry import SCENE_ENCODERS, build_scene_encoder
from descent_pyg.model.tokens import focal_index

__all__ = ["Descent", "SCENE_ENCODERS", "build_scene_encoder", "focal_index"]
