"""Scene-encoder registry: ``ModelConfig.scene_encoder`` name -> class."""

from __future__ import annotations

from typing import Dict, Sequence, Type

from torch import nn

from descent_pyg.core.config import ModelConfig
from descent_pyg.core.errors import DescentInputError
from descent_pyg.model.dense_scene_encoder import DenseSceneEncoder
from descent_pyg.model.scene_encoder import SceneEncoder

SCENE_ENCODERS: Dict[str, Type[nn.Module]] = {
    "transformer_conv": SceneEncoder,
    "dense_attention": DenseSceneEncoder,
}


def build_scene_encoder(cfg: ModelConfig, output_types: Sequence[str]) -> nn.Module:
    """Instantiate the scene encoder named by ``cfg.scene_encoder``.

    Raises:
        DescentInputError: for an unknown name.
    """
    try:
        cls = SCENE_ENCODERS[cfg.scene_encoder]
    except KeyError:
        raise DescentInputError(
            f"unknown scene encoder {cfg.scene_encoder!r}; choose one of {sorted(SCENE_ENCODERS)}", field="model.scene_encoder"
        ) from None
    return cls(cfg.hidden_dim, cfg.num_heads, cfg.scene_layers, cfg.dropout, output_types=output_types)
