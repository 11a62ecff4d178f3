"""Route-anchored decoder: mode candidates on the routes of the directed graph, moved along them.

Each candidate route (``data['route']``, :mod:`descent_pyg.sampling.routes`) becomes a query: an MLP
embedding of its points and point kinds, plus a learned slot embedding and the focal token. The queries
go through the same factorized attention layers as the learned-query decoder (focal token, scene
tokens, the other candidates). Per candidate the heads predict a speed profile along the route, a
lateral offset from the route's centreline, altitude, standard deviations and a confidence. The arc
length is the slot's kinematic anchor (:mod:`descent_pyg.model.route_kinematics`: a curvature-limited
profile towards the slot's target speed) plus a learned residual, or, without anchors, the current
speed plus the residual, integrated. So a candidate's mean follows its route's branches by
construction, and what the network learns is which route, how fast, and how far off the centreline.
Each route has ``speed_modes`` candidates (query slots of their own), so one route can carry a slow and
a fast profile (an aircraft at a stop may leave now or later). The ``k`` output modes are chosen by
coverage (:func:`select_coverage`, default) or by non-maximum suppression on their end points
(:func:`select_modes`, MTR's selection), so they cover different branches. With ``goals`` the modes come
instead from a goal distribution over points along the routes (:mod:`descent_pyg.model.route_goals`), so
one route can carry a goal near and one far without a speed slot for each.

The anchors play the role of MTR's intention points and of the lane/goal candidates of TNT/DenseTNT,
here taken from the airfield's directed graph.
"""

from __future__ import annotations

from typing import Dict, Optional, Tuple

import torch
import torch.nn.functional as F
from torch import nn
from torch_geometric.data import HeteroData
from torch_geometric.utils import to_dense_batch

from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.geometry_t import lateral_tolerance
from descent_pyg.core.keys import ROUTE, ROUTE_POINT_KINDS
from descent_pyg.model.decoder import ModeDecoder
from descent_pyg.model.heads import OUT_DIMS
from descent_pyg.model.layers import POS_SCALE_M, SPEED_SCALE_MPS, mlp, reset_module
from descent_pyg.model.route_flow import RouteFlowEncoder
from descent_pyg.model.route_goals import GOAL_POINT_FEATURES, goal_arcs, goal_features, nearest_slot, prune_goals, rescaled_arcs
from descent_pyg.model.route_kinematics import SpeedAnchors, anchor_arcs
from descent_pyg.model.tokens import batch_vector, num_graphs

LATERAL_SCALE_M = 10.0  # metres per network unit of the lateral offset
SELECTIONS = ("coverage", "nms")
STANDING_MPS = 0.5  # below this (~1 kt) an agent counts as standing (the stay candidate holds still)


def routes_dense(data: HeteroData) -> Tuple[torch.Tensor, torch.Tensor]:
    """The batch's routes per scene: ``pts [B, C, M, 2]`` and ``kind [B, C, M]`` (every scene has ``C``).

    Raises:
        ValueError: when the batch holds no routes or scenes hold different numbers of them.
    """
    if ROUTE not in data.node_types:
        raise ValueError("the route decoder needs data['route'] (set routes.num_routes > 0 in the config)")
    store = data[ROUTE]
    batch, b = batch_vector(data, ROUTE), num_graphs(data)
    pts, valid = to_dense_batch(store.pts, batch, batch_size=b)  # [B, C, M, 2]
    if not bool(valid.all()):
        raise ValueError("every scene must hold the same number of routes")
    kind, _ = to_dense_batch(store.kind, batch, batch_size=b)
    return pts, kind


def along_route(pts: torch.Tensor, arc: torch.Tensor, lateral: torch.Tensor, spacing_m: float) -> torch.Tensor:
    """Positions at arc lengths ``arc`` along polylines sampled every ``spacing_m``, moved ``lateral`` metres
    to the left of the travel direction; linear extrapolation before the first and past the last point.

    Shapes:
        pts ``[B, C, M, 2]``, arc / lateral ``[B, C, F]`` -> ``[B, C, F, 2]``.
    """
    m = pts.shape[2]
    idx = arc / spacing_m
    i0 = idx.detach().floor().clamp(0, m - 2).long()  # [B, C, F]
    frac = (idx - i0.to(idx.dtype)).unsqueeze(-1)
    gather = lambda i: torch.gather(pts, 2, i.unsqueeze(-1).expand(*i.shape, 2))  # noqa: E731
    p0, p1 = gather(i0), gather(i0 + 1)  # [B, C, F, 2]
    step = p1 - p0
    tangent = step / step.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    normal = torch.stack([-tangent[..., 1], tangent[..., 0]], dim=-1)  # left of travel (y is left in the focal frame)
    return p0 + frac * step + lateral.unsqueeze(-1) * normal


def select_modes(loc: torch.Tensor, logits: torch.Tensor, k: int, min_gap_m: float) -> torch.Tensor:
    """Greedy non-maximum suppression: the ``k`` most confident candidates whose end points lie at least
    ``min_gap_m`` apart, filled up with the most confident remaining ones where too few are apart.

    Shapes:
        loc ``[B, C, F, >=2]``, logits ``[B, C]`` -> ``[B, k]`` long candidate indices.
    """
    b, c = logits.shape
    end = loc[:, :, -1, :2]  # [B, C, 2]
    gap = torch.cdist(end, end)  # [B, C, C]
    order = logits.argsort(dim=-1, descending=True)  # [B, C]
    rows = torch.arange(b, device=logits.device)
    taken = torch.zeros(b, c, dtype=torch.bool, device=logits.device)
    for i in range(c):  # pass 1: far enough from everything chosen so far
        cand = order[:, i]
        far = ~(taken & (gap[rows, cand] < min_gap_m)).any(-1)
        ok = far & (taken.sum(-1) < k)
        taken[rows[ok], cand[ok]] = True
    # pass 2: the kept ones first, then the most confident rest; in confidence order within each group
    spread = (logits.max(-1, keepdim=True).values - logits.min(-1, keepdim=True).values) + 1.0
    score = torch.where(taken, logits, logits - spread)
    return score.topk(min(k, c), dim=-1).indices


def select_coverage(loc: torch.Tensor, logits: torch.Tensor, k: int, lateral_weight: float = 1.0,
                    miss_penalty_m: float = 0.0) -> Tuple[torch.Tensor, torch.Tensor]:
    """Greedy coverage selection: the most confident candidate, then one at a time the candidate that most
    lowers the expected distance from a candidate's end point (weighted by its probability) to the
    nearest chosen one, i.e. a greedy k-medoids of the predicted end-point distribution. This targets
    minFDE directly where suppression only keeps modes apart (mixture reduction of the kind used for
    trajectory ensembles, e.g. MultiPath++'s aggregation). Each mode's log-probability is that of the
    candidates nearest to it. ``lateral_weight`` scales the sideways (y, agent frame) part of the distances:
    above 1 a side branch is worth a mode sooner than another distance along the heading. ``miss_penalty_m`` is
    added to the distance from a chosen candidate to every candidate whose sideways offset it would miss by more
    than the lateral hit's tolerance (:func:`~descent_pyg.core.geometry.lateral_tolerance`, that candidate taken
    as the ground truth), so the objective is the expected distance plus ``miss_penalty_m`` times the expected
    lateral miss rate: a miss-rate term in the selection, as DenseTNT's goal-set selection optimises the
    benchmark's miss rate.

    Shapes:
        loc ``[B, C, F, >=2]`` (agent frame), logits ``[B, C]`` -> ``(index [B, k] long, mode logits [B, k])``.
    """
    b, c = logits.shape
    k = min(k, c)
    end = loc[:, :, -1, :2]
    side = end[..., 1]  # [B, C]
    if lateral_weight != 1.0:
        end = end * end.new_tensor([1.0, lateral_weight])
    dist = torch.cdist(end, end)  # [B, C, C]: chosen i -> covered j
    share = dist
    if miss_penalty_m > 0.0:
        miss = (side[:, :, None] - side[:, None, :]).abs() > lateral_tolerance(side)[:, None, :]  # [B, C, C]
        dist = dist + miss_penalty_m * miss.to(dist.dtype)
    p = logits.softmax(-1)
    rows = torch.arange(b, device=logits.device)
    first = logits.argmax(-1)
    chosen = [first]
    nearest = dist[rows, first]  # [B, C]: each candidate's distance to the closest chosen mode
    taken = torch.zeros(b, c, dtype=torch.bool, device=logits.device)
    taken[rows, first] = True
    for _ in range(k - 1):
        cost = (p[:, None, :] * torch.minimum(nearest[:, None, :], dist)).sum(-1)  # [B, C]: add candidate j
        pick = cost.masked_fill(taken, float("inf")).argmin(-1)
        chosen.append(pick)
        taken[rows, pick] = True
        nearest = torch.minimum(nearest, dist[rows, pick])
    index = torch.stack(chosen, -1)  # [B, k]
    owner = share.gather(1, index[:, :, None].expand(b, k, c)).argmin(1)  # [B, C]: the chosen mode nearest to each
    mass = torch.zeros(b, k, dtype=p.dtype, device=p.device).scatter_add_(1, owner, p)
    return index, mass.clamp_min(1e-12).log()


class RouteDecoder(nn.Module):
    """Candidates from routes -> ``k`` modes (see the module docstring).

    Args:
        dim: Token width ``D``.
        heads: Attention heads.
        depth: Decoder layers.
        num_routes: Routes per scene ``R`` (``routes.num_routes + 1``).
        speed_modes: Candidates per route ``S`` (each its own query slot, so one route can carry several
            speed profiles); ``C = R * S``.
        route_points: Points per route ``M``.
        spacing_m: Arc length between route points (m).
        fut_len: Future steps ``F``.
        num_modes: Output modes ``k``.
        min_std, min_std_z: Standard-deviation floors (m; normalised altitude).
        dropout: Dropout probability.
        min_gap_m: End-point distance of the mode selection's suppression.
        selection: ``"coverage"`` (:func:`select_coverage`) or ``"nms"`` (:func:`select_modes`).
        anchors: Kinematic speed anchors (one target per slot, ``len(anchors.targets_mps) == S``): a
            candidate's arc length is its slot's anchor profile plus the learned residual. ``None``: the current
            speed plus the residual, integrated.
        stay_candidate: With anchors, for an agent standing still (< ``STANDING_MPS``) the heading line's
            keep-speed slot holds still, residuals off, so "stays where it is" is always among the candidates.
        route_flow: Add each route's course on the airfield (:class:`~descent_pyg.model.route_flow.RouteFlowEncoder`,
            airport frame) to its token, so the confidences can learn where traffic goes from here.
        goals: Score end points along the routes (``A`` arc bins per route, :mod:`~descent_pyg.model.route_goals`)
            and choose the ``k`` modes by coverage of that distribution; each mode runs along its goal's route with
            the nearest slot's speed profile stretched to the goal. ``False``: the modes are selected candidates.
        goal_lateral_weight: With ``goals``, the weight of sideways distances in the coverage selection
            (``lateral_weight`` of :func:`select_coverage`).
        goal_miss_penalty_m: With ``goals``, the coverage selection's penalty for a goal left laterally uncovered
            (``miss_penalty_m`` of :func:`select_coverage`).
        goal_prune: With ``goals``, how many of the most probable goals the coverage selection chooses from.
        goal_point_features: With ``goals``, score every goal also from its own features (its route's kind and
            direction there, the point, its arc, the runway share so far;
            :func:`~descent_pyg.model.route_goals.goal_features`), not only from its route's token.
        goal_max_arc_m: With ``goals``, the arc length (m) of the farthest bin. Past the route's last point the
            goals lie on the straight continuation of its last piece (:func:`along_route` extrapolates), so a
            take-off or a landing roll longer than the route still gets a goal where it ends. ``None``: the
            route's own length, ``(M - 1) * spacing_m``.

    Shapes:
        ``forward(focal [B, D], scene [B, N, D], scene_valid [B, N], data, speed [B])`` ->
        ``cand_loc / cand_var [B, C, F, 3]``, ``cand_logits [B, C]``, ``route_pts [B, R, M, 2]`` (for the loss's
        winner assignment; candidate ``c`` runs along route ``c // S``) and the selected ``loc / var [B, k, F, 3]``, ``logits [B, k]``, ``mode_index [B, k]``
        (the candidate each mode is, or with ``goals`` whose profile it stretches); with ``goals`` also
        ``goal_logits [B, R, A]`` (joint over routes and bins; the bins' arc lengths are the buffer ``goal_centres``)
        and ``goal_xy [B, R, A, 2]`` (the goal points).
    """

    def __init__(self, dim: int, heads: int, depth: int, num_routes: int, speed_modes: int, route_points: int,
                 spacing_m: float, fut_len: int, num_modes: int, min_std: float, min_std_z: float, dropout: float,
                 min_gap_m: float = 10.0, anchors: Optional[SpeedAnchors] = None, selection: str = "nms",
                 stay_candidate: bool = False, route_flow: bool = False, goals: bool = False,
                 goal_lateral_weight: float = 1.0, goal_point_features: bool = False,
                 goal_miss_penalty_m: float = 0.0, goal_prune: int = 64,
                 goal_max_arc_m: Optional[float] = None) -> None:
        super().__init__()
        self.goal_lateral_weight = goal_lateral_weight
        self.goal_miss_penalty_m = goal_miss_penalty_m
        self.goal_prune = goal_prune
        self.flow = RouteFlowEncoder(dim) if route_flow else None
        self.stay_candidate = stay_candidate and anchors is not None
        if selection not in SELECTIONS:
            raise DescentInputError(f"unknown mode selection {selection!r}; choose one of {list(SELECTIONS)}",
                                    field="model.mode_selection")
        self.selection = selection
        if anchors is not None and len(anchors.targets_mps) != speed_modes:
            raise DescentInputError(f"{len(anchors.targets_mps)} anchor speeds for {speed_modes} speed modes: give one "
                                    "per slot", field="routes.anchor_speeds_mps")
        self.anchors = anchors
        self.num_routes, self.speed_modes, self.route_points, self.spacing_m = num_routes, speed_modes, route_points, spacing_m
        self.fut_len, self.num_modes, self.min_gap_m = fut_len, num_modes, min_gap_m
        self.route_mlp = mlp(route_points * (2 + ROUTE_POINT_KINDS), [2 * dim], dim)
        self.decoder = ModeDecoder(dim, heads, depth, num_routes * speed_modes, dropout)
        self.speed = mlp(dim, [dim, 2 * dim], fut_len)
        self.lateral = mlp(dim, [dim, 2 * dim], fut_len)
        self.z = mlp(dim, [dim, 2 * dim], fut_len)
        self.std = mlp(dim, [dim, 2 * dim], fut_len * OUT_DIMS)
        self.conf = mlp(dim, [dim, 2 * dim], 1)
        self.goal = None
        if goals:
            reach = goal_max_arc_m if goal_max_arc_m is not None else (route_points - 1) * spacing_m
            self.register_buffer("goal_centres", goal_arcs(reach), persistent=False)
            self.goal = mlp(dim, [dim, 2 * dim], int(self.goal_centres.numel()))
        self.goal_point = None  # with goal_point_features: a goal's term from its route token and its own features
        if goals and goal_point_features:
            self.goal_point = mlp(dim + GOAL_POINT_FEATURES, [dim, dim], 1)
        self.register_buffer("std_scale", torch.tensor([POS_SCALE_M, POS_SCALE_M, 1.0]), persistent=False)
        self.register_buffer("std_floor", torch.tensor([min_std, min_std, min_std_z]), persistent=False)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        reset_module(self)
        if self.anchors is not None:  # start from the anchor profiles: the residual begins at zero
            nn.init.zeros_(self.speed[-1].weight)
            nn.init.zeros_(self.speed[-1].bias)

    def holds(self, speed: torch.Tensor) -> torch.Tensor:
        """The candidate that stays exactly where the agent is: for an agent slower than ``STANDING_MPS``, the
        keep-current-speed slot (target ``None``) of route 0 (the heading line), residuals switched off. The
        keep slots of the other routes stay free to learn a slow start. ``speed [B]`` -> ``[B, C]`` bool."""
        keep = torch.tensor([t is None for t in self.anchors.targets_mps], device=speed.device)
        first = torch.zeros(self.num_routes, dtype=torch.bool, device=speed.device)
        first[0] = True
        return (speed < STANDING_MPS)[:, None] & (first[:, None] & keep[None]).flatten()[None]

    def embed_routes(self, pts: torch.Tensor, kind: torch.Tensor) -> torch.Tensor:
        """``pts [B, C, M, 2]``, ``kind [B, C, M]`` -> route tokens ``[B, C, D]``."""
        feats = torch.cat([pts / POS_SCALE_M, F.one_hot(kind.clamp(0, ROUTE_POINT_KINDS - 1), ROUTE_POINT_KINDS).to(pts.dtype)], -1)
        return self.route_mlp(feats.flatten(2))

    def forward(self, focal: torch.Tensor, scene: torch.Tensor, scene_valid: torch.Tensor, data: HeteroData,
                speed: torch.Tensor) -> Dict[str, torch.Tensor]:
        pts, kind = routes_dense(data)  # [B, C, M, 2], [B, C, M]
        if pts.shape[1:3] != (self.num_routes, self.route_points):
            raise ValueError(f"routes of shape {tuple(pts.shape[1:3])}, the decoder was built for "
                             f"({self.num_routes}, {self.route_points})")
        route_tok = self.embed_routes(pts, kind)  # [B, R, D]
        if self.flow is not None:
            route_tok = route_tok + self.flow(pts, data)
        route_tok = route_tok.repeat_interleave(self.speed_modes, dim=1)  # [B, C, D]
        q = self.decoder(focal, scene, scene_valid, extra=route_tok)  # [B, C, D]
        b, c, _ = q.shape
        cand_pts = pts.repeat_interleave(self.speed_modes, dim=1)  # [B, C, M, 2]
        residual = self.speed(q) * SPEED_SCALE_MPS  # [B, C, F] metres per step
        lateral = self.lateral(q) * LATERAL_SCALE_M  # [B, C, F] metres
        if self.anchors is None:
            arc = (residual + speed.view(b, 1, 1)).cumsum(dim=-1)
        else:
            base = anchor_arcs(pts, speed, self.spacing_m, self.fut_len, self.anchors)  # [B, R, S, F]
            if self.stay_candidate:
                hold = self.holds(speed).unsqueeze(-1)  # [B, C, 1]: a standing agent's stay candidate
                residual = residual.masked_fill(hold, 0.0)
                lateral = lateral.masked_fill(hold, 0.0)
            arc = base.flatten(1, 2) + residual.cumsum(dim=-1)
        xy = along_route(cand_pts, arc, lateral, self.spacing_m)  # [B, C, F, 2]
        loc = torch.cat([xy, self.z(q).unsqueeze(-1)], dim=-1)  # [B, C, F, 3]
        std = F.softplus(self.std(q).view(b, c, self.fut_len, OUT_DIMS)) * self.std_scale + self.std_floor
        logits = self.conf(q).squeeze(-1)  # [B, C]
        var = std.square()
        rows = torch.arange(b, device=q.device)[:, None]
        out = {"cand_loc": loc, "cand_var": var, "cand_logits": logits, "route_pts": pts}
        if self.goal is not None:
            out.update(self.goal_modes(q, pts, kind, arc, lateral, loc, var))
            return out
        if self.selection == "coverage":
            pick, mode_logits = select_coverage(loc.detach(), logits.detach(), self.num_modes)  # [B, k] each
        else:
            pick = select_modes(loc.detach(), logits.detach(), self.num_modes, self.min_gap_m)
            mode_logits = logits[rows, pick]
        out.update(mode_index=pick, loc=loc[rows, pick], var=var[rows, pick], logits=mode_logits)
        return out

    def goal_modes(self, q: torch.Tensor, pts: torch.Tensor, kind: torch.Tensor, arc: torch.Tensor,
                   lateral: torch.Tensor, loc: torch.Tensor, var: torch.Tensor) -> Dict[str, torch.Tensor]:
        """The ``k`` modes from the goal distribution (see ``goals`` in the class docstring).

        Shapes:
            q ``[B, C, D]``, pts ``[B, R, M, 2]``, kind ``[B, R, M]``, arc / lateral ``[B, C, F]``, loc / var
            ``[B, C, F, 3]`` ->
            ``goal_logits [B, R, A]``, ``goal_xy [B, R, A, 2]``, ``mode_index [B, k]``, ``loc / var [B, k, F, 3]``,
            ``logits [B, k]``.
        """
        b, r, s = q.shape[0], self.num_routes, self.speed_modes
        centres = self.goal_centres
        a = int(centres.numel())
        rows = torch.arange(b, device=q.device)[:, None]
        slot_end = arc.detach().view(b, r, s, -1)[..., -1]  # [B, R, S]
        with torch.no_grad():
            goal_xy = along_route(pts, centres.expand(b, r, a), torch.zeros(b, r, a, dtype=pts.dtype, device=pts.device),
                                  self.spacing_m)  # [B, R, A, 2]
        token = q.view(b, r, s, -1).mean(2)  # [B, R, D]: one token per route, its slots averaged
        goal_logits = self.goal(token)  # [B, R, A]
        if self.goal_point is not None:
            with torch.no_grad():
                feats = goal_features(pts, kind, centres, goal_xy, self.spacing_m)  # [B, R, A, F]
            both = torch.cat([token.unsqueeze(2).expand(-1, -1, a, -1), feats], dim=-1)
            goal_logits = goal_logits + self.goal_point(both).squeeze(-1)
        with torch.no_grad():
            xy, kept_logits, kept = prune_goals(goal_xy.flatten(1, 2), goal_logits.detach().flatten(1), self.goal_prune)
            pick, mode_logits = select_coverage(xy.unsqueeze(2), kept_logits, self.num_modes,
                                                self.goal_lateral_weight, self.goal_miss_penalty_m)  # [B, k]
            goal = kept.gather(1, pick)  # [B, k] into R * A
            route, goal_arc = goal // a, centres[goal % a]
            mode_end = slot_end.gather(1, route.unsqueeze(-1).expand(-1, -1, s))  # [B, k, S]
            cand = route * s + nearest_slot(mode_end, goal_arc)  # [B, k]
        mode_arc = rescaled_arcs(arc[rows, cand], goal_arc)  # [B, k, F]
        xy_modes = along_route(pts[rows, route], mode_arc, lateral[rows, cand], self.spacing_m)  # [B, k, F, 2]
        mode_loc = torch.cat([xy_modes, loc[rows, cand, :, 2:]], dim=-1)
        return {"goal_logits": goal_logits, "goal_xy": goal_xy, "mode_index": cand, "loc": mode_loc,
                "var": var[rows, cand], "logits": mode_logits}
