"""Registries: ``ModelConfig.scene_encoder`` and ``ModelConfig.decoder`` names -> modules."""

from __future__ import annotations

from typing import Dict, Optional, Sequence, Type

from torch import nn

from descent_pyg.core.config import ModelConfig, RouteConfig
from descent_pyg.core.errors import DescentInputError
from descent_pyg.model.dense_scene_encoder import DenseSceneEncoder
from descent_pyg.model.query_decoder import QueryDecoder
from descent_pyg.model.route_decoder import RouteDecoder
from descent_pyg.model.route_kinematics import SpeedAnchors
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
    if cfg.agent_to_segment and cls is not SceneEncoder:
        raise DescentInputError(f"needs scene_encoder: transformer_conv, got {cfg.scene_encoder!r}",
                                field="model.agent_to_segment")
    if not cfg.map_context and cls is not SceneEncoder:
        raise DescentInputError(f"needs scene_encoder: transformer_conv, got {cfg.scene_encoder!r}", field="model.map_context")
    extra = {**({"agent_to_segment": True} if cfg.agent_to_segment else {}),
             **({} if cfg.map_context else {"map_context": False})}
    return cls(cfg.hidden_dim, cfg.num_heads, cfg.scene_layers, cfg.dropout, output_types=output_types, **extra)


DECODERS = ("query", "route")


def speed_anchors(routes: RouteConfig) -> Optional[SpeedAnchors]:
    """The route decoder's kinematic speed anchors from ``routes`` (``None`` when switched off)."""
    if not routes.kinematic_anchors:
        return None
    return SpeedAnchors(tuple(routes.anchor_speeds_mps), routes.anchor_lat_accel_mps2, routes.anchor_accel_mps2,
                        routes.anchor_brake_mps2)


def build_decoder(cfg: ModelConfig, routes: RouteConfig, fut_len: int) -> nn.Module:
    """The mode decoder named by ``cfg.decoder``: ``query`` (the paper's learned queries) or ``route``
    (candidates anchored on the directed graph's routes, which need ``routes.num_routes > 0``).

    Raises:
        DescentInputError: for an unknown name, or the route decoder without routes.
    """
    d = cfg.hidden_dim
    if cfg.decoder == "query":
        return QueryDecoder(d, cfg.num_heads, cfg.decoder_depth, cfg.num_modes, fut_len, cfg.min_std, cfg.min_std_z,
                            cfg.dropout, cfg.velocity_anchor)
    if cfg.decoder == "route":
        if routes.num_routes <= 0:
            raise DescentInputError("the route decoder needs candidate routes: set routes.num_routes > 0",
                                    field="routes.num_routes")
        return RouteDecoder(d, cfg.num_heads, cfg.decoder_depth, routes.num_routes + 1, routes.speed_modes, routes.num_points,
                            routes.spacing_m, fut_len, cfg.num_modes, cfg.min_std, cfg.min_std_z, cfg.dropout,
                            cfg.mode_nms_m, speed_anchors(routes), cfg.mode_selection,
                            routes.stay_candidate, cfg.route_flow, cfg.route_goals, cfg.goal_lateral_weight,
                            cfg.goal_point_features, cfg.goal_miss_penalty_m, cfg.goal_prune,
                            cfg.goal_max_arc_m)
    raise DescentInputError(f"unknown decoder {cfg.decoder!r}; choose one of {list(DECODERS)}", field="model.decoder")
