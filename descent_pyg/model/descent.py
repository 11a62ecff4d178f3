"""The DESCENT network: encoders, scene encoder, mode decoder and heads (a pure ``nn.Module``)."""

from __future__ import annotations

from typing import Dict, Optional

import torch
from torch import nn
from torch_geometric.data import HeteroData

from descent_pyg.core.config import ModelConfig, RouteConfig
from descent_pyg.core.keys import AGENT, HIST_LEN, SEGMENT
from descent_pyg.model.embeddings import TokenEmbedding
from descent_pyg.model.mode_calibration import ModeCalibration
from descent_pyg.model.motion_encoder import MotionEncoder, focal_speed
from descent_pyg.model.registry import build_decoder, build_scene_encoder
from descent_pyg.model.segment_encoder import SegmentEncoder
from descent_pyg.model.tokens import focal_index, scene_tokens


class Descent(nn.Module):
    """Directed Edge Scene Encoding: predicts ``k`` trajectories of each scene's focal agent.

    Everything the network sees is relative (histories and segment points in their own frames, edge
    features as relative poses, positional embeddings relative to the focal agent), so predictions,
    given in the focal agent's frame, do not change when a scene is moved rigidly.

    Args:
        cfg: Architecture settings.
        hist_dim: Features per history step ``D_hist`` (6, or 7 with ``SceneConfig.encode_interp``).
        fut_len: Future steps ``F``.
        num_points: Points per segment ``P`` (the segment encoder pools over any ``P``; kept for
            checkpoints and ``__repr__``).
        hist_len: History steps ``H`` (sizes the learned time embedding).
        routes: Candidate-route settings (size the route decoder).

    Shapes:
        ``forward(data)`` with ``B`` scenes returns, in graph order:
        ``loc [B, k, F, 3]`` (x, y metres and z normalised, focal frame), ``var [B, k, F, 3]`` (> 0),
        ``logits [B, k]`` (calibrated in eval mode, see ``model/mode_calibration.py``;
        the route decoder adds its ``C`` candidates: ``cand_loc``, ``cand_var``,
        ``cand_logits`` and the chosen ``mode_index [B, k]``), plus ``focal_index [B]`` (into ``data['agent']``), ``focal_pos [B, 2]`` and
        ``focal_yaw [B]`` for the loss (targets are ``data['agent'].fut[focal_index]``).
    """

    def __init__(self, cfg: ModelConfig, hist_dim: int, fut_len: int, num_points: int, hist_len: int = HIST_LEN,
                 routes: Optional[RouteConfig] = None) -> None:
        super().__init__()
        self.cfg = cfg
        self.hist_dim, self.fut_len, self.num_points, self.hist_len = hist_dim, fut_len, num_points, hist_len
        d = cfg.hidden_dim
        self.motion = MotionEncoder(hist_dim, hist_len, d, cfg.num_heads, cfg.motion_layers, cfg.dropout, cfg.flat_history)
        self.segments = SegmentEncoder(d)
        self.embed = TokenEmbedding(d)
        # The decoder reads agent and segment tokens, so both are outputs of the scene encoder.
        self.scene = build_scene_encoder(cfg, output_types=(AGENT, SEGMENT))
        self.decoder = build_decoder(cfg, routes or RouteConfig(), fut_len)
        speeds = cfg.calibration_speeds_mps
        self.calibration = ModeCalibration(speeds) if speeds is not None else None

    def reset_parameters(self) -> None:
        for module in (self.motion, self.segments, self.embed, self.scene, self.decoder):
            module.reset_parameters()

    def num_parameters(self, trainable_only: bool = True) -> int:
        """Number of (trainable) parameters."""
        return sum(p.numel() for p in self.parameters() if p.requires_grad or not trainable_only)

    def forward(self, data: HeteroData) -> Dict[str, torch.Tensor]:
        agent, seg = data[AGENT], data[SEGMENT]
        focal = focal_index(data)  # [B]
        seg_tokens = seg.token if "token" in seg else self.segments(seg.points)  # token: precomputed map (live)
        x = {AGENT: self.motion(agent.hist, agent.hist_mask), SEGMENT: seg_tokens}
        x = self.scene(self.embed(x, data, focal), data)
        dense, valid, _ = scene_tokens(x[AGENT], x[SEGMENT], data)  # [B, N, D], [B, N]
        speed = focal_speed(agent.hist, agent.hist_mask, focal)  # [B] m/s
        out = self.decoder(x[AGENT][focal], dense, valid, data, speed)
        if self.calibration is not None:  # eval mode only; the identity until fitted after training
            out["logits"] = self.calibration(out["logits"], speed, out["loc"])
        out.update(focal_index=focal, focal_pos=agent.pos[focal], focal_yaw=agent.yaw[focal])
        return out

    def extra_repr(self) -> str:
        return (
            f"hist_dim={self.hist_dim}, hist_len={self.hist_len}, fut_len={self.fut_len}, num_points={self.num_points}, "
            f"scene_encoder={self.cfg.scene_encoder!r}, decoder={self.cfg.decoder!r}"
        )
