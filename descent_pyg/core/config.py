"""Typed configuration: dataclasses per concern, loaded from YAML with strict key checking.

One YAML file per experiment under ``configs/``; every section is optional and falls back to the
defaults below: the paper's sizes and training protocol, with the decoder and the options marked "Not in the
paper" chosen by this project (docs/decisions.md). Unknown keys and wrongly typed values raise
:class:`~descent_pyg.core.errors.DescentInputError` naming the file and the dotted key.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

import yaml

from descent_pyg.core.airports import normalize_icao
from descent_pyg.core.config_files import resolve_config
from descent_pyg.core.errors import DescentInputError

LR_SCHEDULES = ("plateau", "cosine")  # train.lr_schedule (training/lr_schedule.py)
MONITORS = ("loss", "min_fde")  # train.monitor


@dataclass
class MapConfig:
    """Directed segment graph and SDF raster parameters."""

    max_len_runway_m: float = 800.0
    max_len_other_m: float = 30.0
    points_per_segment: int = 20
    merge_tol_m: float = 0.5
    sdf_resolution_m: float = 5.0
    sdf_margin_m: float = 500.0
    cache_dir: Optional[str] = None


@dataclass
class SamplerConfig:
    """Context sampler: ``prs`` (Potential Reachable Set), ``radius`` or ``topk``."""

    name: str = "prs"
    forward_depth: Dict[str, int] = field(default_factory=lambda: {"taxiway": 20, "runway": 20, "hold_line": 20})
    backward_depth: int = 5
    whole_runway: bool = True
    heading_threshold_deg: float = 45.0
    heading_candidates: int = 5
    topk: int = 50
    radius_m: float = 300.0
    union_all_agents: bool = False


@dataclass
class RouteConfig:
    """Candidate routes through the directed graph, the anchors of the route decoder (``sampling.routes``).

    ``num_routes`` graph paths (plus the heading line) per focal agent, ``num_points`` points every
    ``spacing_m`` metres; branches are enumerated up to the smallest of ``branch_lengths_m`` that covers the
    distance the agent may travel in the horizon. Routes are built only for ``model.decoder: route``.
    """

    num_routes: int = 12
    speed_modes: int = 2  # decoder candidates per route (its own query slot each: several speeds on one route)
    spacing_m: float = 10.0
    num_points: int = 160
    blend_m: float = 30.0
    branch_lengths_m: List[float] = field(default_factory=lambda: [150.0, 300.0, 500.0, 800.0, 1600.0])
    max_paths: int = 48
    # Enumeration cost (m of arc) of each junction where a path leaves the straightest successor; 0: paths grow
    # shortest first. On a runway the fan-out behind the first exits uses up ``max_paths`` before the runway path
    # reaches the exits a landing roll takes; 300 m raised the validation route coverage of turning scenes from 0.885
    # to 0.913 (on a runway 0.754 -> 0.860), but in training A/Bs the turning lateral hit fell with both seeds
    # (docs/decisions.md, "Tried and not adopted"), so it is off.
    branch_cost_m: float = 0.0
    max_graph_distance_m: float = 50.0
    # Reachability of branches (sampling.routes.reachable_turn): a branch whose turn an agent could not slow down
    # for at this brake (m/s²) is not enumerated; speeds are taken at the lower edge of ``reach_band_mps`` bands.
    # null: enumerate every branch (the routes of the runs before 2026-12-16).
    reach_brake_mps2: Optional[float] = 1.5
    reach_band_mps: float = 10.0
    # The branch length of an agent slower than this is chosen as if it moved at this speed (m/s), since a standing
    # aircraft may set off and turn past its 150 m branches. 5 m/s raised the turning scenes' route coverage (validation
    # 0.885 -> 0.904) but cost straight and starting scenes in training A/Bs, so it is off (docs/decisions.md).
    branch_speed_floor_mps: float = 0.0
    # Route 0 is the straight line along the agent's heading. false: only for agents away from the graph (elsewhere
    # route 0 repeats the straightest graph path), since a straight line between two branches leaves the map.
    heading_line_on_graph: bool = True
    # Pushback: an aircraft pushed back moves against its nose, and after the push it turns in place and taxis on
    # the way the push went (sim/vehicles.py; real surveillance reports the nose heading too). For an agent slower than
    # ``reverse_speed_mps`` whose history shows a pushback (data/dataset.py ``pushed_back``: > 3 m against its nose at
    # a reported speed of at least 0.5 m/s), up to ``reverse_routes`` of the graph paths come from the segment behind
    # it (the one heading-consistent with its yaw turned by 180°), in place of the last forward ones. Over three seeds
    # of fixed 5-epoch A/Bs the 89 critical test scenes it concerns got 172 -> 155 m of minFDE (better in each), the
    # turning lateral hit rose in each (mean 0.638 -> 0.651) and critical mFDE@50 moved by -2.6 / +1.4 / -0.8 m
    # (docs/decisions.md, "Paths behind a pushback"). For every slow agent instead, without the pushback test,
    # critical mFDE@50 was 10.6 and 3.8 m worse. At KSFO (fixed 8 epochs) critical mFDE@50 was 175.3 m without them and
    # 164.9 m with them. 0: forward paths only (the routes before 2026-12-22).
    reverse_routes: int = 2
    reverse_speed_mps: float = 3.0
    # Kinematic speed anchors of the route decoder (model/route_kinematics.py): each candidate's arc length is a
    # curvature-limited profile towards its slot's target speed plus a learned residual. One target per speed
    # slot (``speed_modes`` of them): null keeps the current speed. ``kinematic_anchors: false`` integrates the
    # current speed plus the residual instead (the decoder of the first route runs).
    kinematic_anchors: bool = True
    anchor_speeds_mps: List[Optional[float]] = field(default_factory=lambda: [None, 10.0])
    anchor_lat_accel_mps2: float = 1.0
    anchor_accel_mps2: float = 0.8
    anchor_brake_mps2: float = 1.2
    # With the anchors: for an agent slower than 0.5 m/s the heading line's keep-speed slot holds still (a "stays
    # where it is" candidate). Off by default: in single quickstarts it fixed standing aircraft but not the rest
    # (docs/decisions.md, "Tried and not adopted").
    stay_candidate: bool = False


@dataclass
class SceneConfig:
    """Amelia scene protocol and heterograph construction."""

    hist_len: int = 10
    fut_len: int = 50
    skip: int = 1
    min_agents: int = 2
    max_agents: int = 40
    min_valid_points: int = 2
    agent_radius_m: float = 1000.0
    segment_neighbors: int = 16
    encode_interp: bool = False
    amelia_compat: bool = False  # reproduce AmeliaScenes' row-shift of absent frames (data/amelia_compat.py)


@dataclass
class DataConfig:
    """Which data, splits and focal-agent strategy."""

    data_root: Optional[str] = None
    airports: List[str] = field(default_factory=lambda: ["KBOS"])
    split_type: str = "day"
    split_seed: int = 42
    eval_seed: Optional[int] = None  # random focal agents of val/test (None: split_seed); train uses train.seed
    focal: str = "random"
    # Training split: draw the random focal agents anew every epoch (seeded by train.seed, the epoch and the scene)
    # rather than once, so the epochs show the model other agents of the same scenes; data/dataset.py set_epoch.
    # In fixed 5-epoch A/Bs (two seeds) level or slightly better, turning lateral hit unchanged; the scene cache is
    # refilled every epoch (docs/decisions.md, "Critical training agents").
    focal_redraw: bool = False
    balanced: bool = False
    max_scenes_per_split: Optional[int] = None
    max_val_scenes: Optional[int] = None  # a smaller validation split (it runs after every epoch)
    max_test_scenes: Optional[int] = None  # a seeded subset of the test split (e.g. for many evaluations)
    scene_stride: int = 1


@dataclass
class ModelConfig:
    """DESCENT architecture: the paper's sizes; the decoder and the options marked "not in the paper" are this
    project's (docs/decisions.md)."""

    hidden_dim: int = 128
    num_heads: int = 8
    motion_layers: int = 4
    scene_layers: int = 4
    decoder_depth: int = 3
    num_modes: int = 4
    dropout: float = 0.1
    scene_encoder: str = "transformer_conv"
    # Not in the paper: the scene encoder also passes agent -> segment messages (each segment -> agent edge
    # reversed; model/scene_encoder.py), so a segment's token carries the traffic on it, as LaneGCN's actor-to-lane
    # relation does. The paper's heterograph has segment -> agent edges only. Off: in fixed 5-epoch A/Bs it helped
    # straight and random scenes but lost take-offs and landing rolls with both seeds (docs/decisions.md).
    agent_to_segment: bool = False
    # The map-context control of the experiments (descent_pyg/experiments): false drops the segment -> agent
    # relation from the scene encoder, so agent tokens hear no map; the route decoder's candidate routes still
    # anchor the modes on the directed graph.
    map_context: bool = True
    # "route" (not in the paper, docs/decisions.md): mode candidates anchored on the directed
    # graph's routes (the dataset then builds routes.num_routes routes per scene); "query": the paper's k
    # learned mode queries.
    decoder: str = "route"
    # Route decoder: the k output modes are the most confident candidates whose end points lie at least this
    # far apart (non-maximum suppression; 50-60 m beat 10, 30, 100 and 150 m on turning scenes in CPU runs,
    # in development runs).
    mode_nms_m: float = 50.0
    # Route decoder: how the k modes are chosen from the candidates. "coverage": greedily the candidates that
    # minimise the expected end-point distance to the candidate distribution (the most confident first; each
    # mode's probability is the mass of the candidates nearest to it); "nms": the suppression above.
    mode_selection: str = "coverage"
    min_std: float = 0.1  # floor of the predicted std of x, y (m)
    min_std_z: float = 1e-3  # floor of the predicted std of z (normalised altitude)
    # Not in the paper, off by default: predict the modes as deviations from constant velocity along the focal
    # heading. Better at 20 s, worse at 50 s in our CPU runs (docs/decisions.md, "Best-mode regression term").
    velocity_anchor: bool = False
    # Not in the paper (docs/decisions.md): an MLP over the flattened history added to each motion
    # token, a direct path for the lateral drift (model/motion_encoder.py); false gives the paper's motion encoder.
    flat_history: bool = True
    # Not in the paper (docs/decisions.md, "Route flows"), off by default since 2026-12-22:
    # true adds each candidate route's course in the airport's frame to its token (model/route_flow.py), so the
    # route decoder can learn where traffic goes from a junction. Those flows belong to the runway configurations of
    # the training days: on simulated KSFO, whose test days use a runway no training day uses, they made
    # critical mFDE@50 165 / 169 m against 99 / 94 m without them (fixed 8 epochs, two seeds); at KMDW they were level
    # over three seeds (98.5 against 97.2 m without them). They also break the rigid-motion invariance, and an airport
    # absent from training has no learned flows.
    route_flow: bool = False
    # Not in the paper (docs/decisions.md, "Goals along the routes"), on by default since 2026-12-21: the
    # route decoder scores end points along its routes (a goal distribution over routes x arc-length bins,
    # model/route_goals.py, TNT/DenseTNT-style) and takes the k modes by coverage of it, each following its route to
    # its goal; false: the modes are the candidates chosen by mode_selection.
    route_goals: bool = True
    # With route_goals: the weight of sideways distances (agent frame) when the k goals are chosen by coverage, so a
    # side branch with some probability gets a mode before another distance along the heading does. 2 was chosen on
    # the validation split over 1-4 (docs/decisions.md); 1: plain end-point distances (before).
    goal_lateral_weight: float = 2.0
    # With route_goals: metres added, in that coverage selection, for every goal whose sideways offset no chosen goal
    # reaches within the lateral hit's tolerance (max(25 m, 30 %), taken with that goal as the ground truth), so the
    # selection also lowers the expected lateral miss rate (DenseTNT-style). 150 was chosen on the validation split
    # over 0 / 150 / 300 / 600 with two checkpoints; on the test split of seven checkpoints it raised the turning
    # lateral hit by 0.020-0.065 for -2.4 to +1.3 m of critical FDE (docs/decisions.md). 0: off.
    goal_miss_penalty_m: float = 150.0
    # With route_goals: the selection chooses among this many of the most probable goals (of R x A). With the miss
    # penalty, 128 beat 64 on both splits and every checkpoint tried, and 256 on the validation split's turning
    # scenes (docs/decisions.md; without the penalty 128 had lowered the lateral hit).
    goal_prune: int = 128
    # With route_goals: the goal bins reach this far along every route (m), past its last point on the straight
    # continuation of its last piece (the route's linear extrapolation), so a take-off's climb-out or a fast landing
    # roll can get a goal beyond the route's 1.59 km. With the bins ending at the route's end (null), 0.54 / 0.22 of
    # the summed critical-test FDE at KSFO / KMDW came from the scenes whose ground truth ends beyond it
    # (docs/decisions.md, "Goals past the end of a route").
    goal_max_arc_m: Optional[float] = 4500.0
    # With route_goals: score each goal also from its own features (kind and direction of its route there, the point,
    # its arc, the runway share so far; model/route_goals.py goal_features), TNT-style, not only from its route's
    # token. Over four seeds of fixed 5-epoch A/Bs it lowered straight (135.5 -> 130.3 m), turning (136.9 -> 132.3 m)
    # and random FDE (72.5 -> 69.5 m) but raised starting (128.7 -> 161.6 m), critical FDE in one seed by 21 m, and
    # off-map (0.6 -> 1.8 %); docs/decisions.md. So it is off. (An earlier feature set also held each
    # goal's distance past the speed candidates' ends, and did worse.)
    goal_point_features: bool = False
    # Not in the paper, off by default (docs/decisions.md): band edges in m/s of the focal agent's
    # current speed, e.g. [1.0, 15.0] (standing, taxi, runway speeds); after training, a temperature and a bias
    # toward shorter modes per band are fitted on the validation split (model/mode_calibration.py,
    # training/calibration.py). It improves the best-mode NLL but not the live alerts (docs/decisions.md, "Calibrated
    # mode probabilities"). None: the network's own probabilities.
    calibration_speeds_mps: Optional[List[float]] = None


@dataclass
class LossConfig:
    """Winner-takes-all NLL + confidence cross-entropy + SDF map compliance (+ a best-mode regression term).

    ``reg_weight`` is not in the paper. A Gaussian NLL alone moves the means only through
    ``error / variance``, and with the wide variances of the first epochs the means barely moved in our CPU runs
    (docs/decisions.md, "Best-mode regression term"). A smooth-L1 term on the best mode's x, y gives them a
    variance-free gradient; ``reg_weight: 0`` restores the paper's loss exactly.
    """

    nll_weight: float = 1.0
    cls_weight: float = 1.0
    reg_weight: float = 1.0
    reg_scale_m: float = 10.0  # smooth-L1 on x, y / reg_scale_m (quadratic below reg_scale_m, linear above)
    sdf_weight: float = 0.1
    sdf_free_m: float = 10.0
    min_std: float = 0.1  # NLL clamps the std of x, y (m) at least to this
    min_std_z: float = 1e-3  # ... and the std of z (normalised altitude) to this
    sdf_best_mode_only: bool = False  # SDF term over all modes (default) or only the best mode
    # Route decoder: the winner is the best candidate among those within this many metres (mean distance) of
    # the route nearest to the ground truth (losses/route_assignment.py); None: the best by displacement.
    route_assign_tol_m: Optional[float] = 2.0
    # Route decoder, confidence target: "winner" (cross-entropy toward the winner alone) or "equivalents" (toward
    # the winner's speed slot on every route the ground truth follows: -log of their summed probability).
    cls_target: str = "equivalents"
    # Route decoder with model.route_goals: weight of the goal cross-entropy (the ground truth's end point's arc bin
    # on the routes it follows, model/route_goals.py). The goals are the output modes, so their head weighs four times
    # the others: 1 -> 2 lowered turning (129.5 -> 123.6 m) and critical mFDE@50 over four seeds of fixed 5-epoch
    # A/Bs (docs/decisions.md, "Goals along the routes"); 2 -> 4 with the quickstart's annealed lr, over three
    # seeds, turning 128.5 -> 119.1 m, lateral hit 0.636 -> 0.649, critical 113.2 -> 108.4 m; starting scenes
    # 128.7 -> 141.6 m.
    goal_weight: float = 4.0


@dataclass
class TrainConfig:
    """Optimisation and run control."""

    lr: float = 1e-4
    weight_decay: float = 0.01
    batch_size: int = 128
    max_epochs: int = 100
    # "plateau": ReduceLROnPlateau on the validation loss (lr_factor, lr_patience); "cosine": lr held until the
    # lr_decay_from share of max_epochs or max_minutes (whichever ends first), then a cosine to min_lr
    # (training/lr_schedule.py)
    lr_schedule: str = "plateau"
    # The validation figure that picks best.pt and drives the plateau schedule: "loss" (the composite training loss)
    # or "min_fde" (minFDE of the k output modes at the last valid step, m: what the benchmark scores).
    monitor: str = "loss"
    lr_decay_from: float = 0.0
    lr_factor: float = 0.1
    lr_patience: int = 2
    min_lr: float = 1e-8
    grad_clip: float = 1.0
    seed: int = 42
    num_workers: int = 0
    # Scenes per split kept in memory after their first build (0: none), so later epochs skip scene construction
    # (data/scene_cache.py; ~60-140 kB a KMDW scene). Used with num_workers 0 only.
    cache_scenes: int = 0
    max_nonfinite_steps: int = 20
    max_minutes: Optional[float] = None
    out_dir: str = "runs/default"


@dataclass
class Config:
    """The whole experiment configuration."""

    name: str = "default"
    maps: MapConfig = field(default_factory=MapConfig)
    sampler: SamplerConfig = field(default_factory=SamplerConfig)
    routes: RouteConfig = field(default_factory=RouteConfig)
    scenes: SceneConfig = field(default_factory=SceneConfig)
    data: DataConfig = field(default_factory=DataConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    train: TrainConfig = field(default_factory=TrainConfig)

    def to_dict(self) -> Dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, raw: Dict[str, Any], source: str = "<dict>") -> "Config":
        cfg = _build(cls, raw, source, "")
        _check_airports(cfg.data.airports, source)
        _check_training_ranges(cfg.train, source)
        _check_route_ranges(cfg.routes, source)
        _check_goal_settings(cfg, source)
        _check_calibration_speeds(cfg.model.calibration_speeds_mps, source)
        return cfg


def _check_training_ranges(train: "TrainConfig", source: str) -> None:
    """Optimiser settings must be finite and in range (YAML ``.nan``/``.inf`` or a negative lr would train silently
    to NaN or not at all)."""
    checks = [("lr", train.lr, lambda v: 0.0 < v <= 10.0, "in (0, 10]"),
              ("min_lr", train.min_lr, lambda v: 0.0 <= v <= 10.0, "in [0, 10]"),
              ("weight_decay", train.weight_decay, lambda v: 0.0 <= v <= 10.0, "in [0, 10]"),
              ("grad_clip", train.grad_clip, lambda v: v > 0.0, "> 0"),
              ("batch_size", train.batch_size, lambda v: v >= 1, ">= 1"),
              ("lr_decay_from", train.lr_decay_from, lambda v: 0.0 <= v < 1.0, "in [0, 1)")]
    if train.max_minutes is not None:
        checks.append(("max_minutes", train.max_minutes, lambda v: v >= 0.0, ">= 0 (0: no limit)"))
    for name, value, ok, want in checks:
        if not math.isfinite(value) or not ok(value):
            raise DescentInputError(f"must be finite and {want}, got {value!r}", file=source, field=f"train.{name}")
    if train.monitor not in MONITORS:
        raise DescentInputError(f"must be one of {list(MONITORS)}, got {train.monitor!r}", file=source,
                                field="train.monitor")
    if train.lr_schedule not in LR_SCHEDULES:
        raise DescentInputError(f"must be one of {list(LR_SCHEDULES)}, got {train.lr_schedule!r}", file=source,
                                field="train.lr_schedule")


def _check_route_ranges(routes: "RouteConfig", source: str) -> None:
    """Reachability settings must be positive and finite (a zero band would divide by zero in every scene), the branch
    speed floor and the branch cost finite and non-negative."""
    checks = [("reach_band_mps", routes.reach_band_mps)]
    if routes.reach_brake_mps2 is not None:
        checks.append(("reach_brake_mps2", routes.reach_brake_mps2))
    for name, value in checks:
        if not math.isfinite(value) or value <= 0.0:
            raise DescentInputError(f"must be finite and > 0, got {value!r}", file=source, field=f"routes.{name}")
    if not 0 <= routes.reverse_routes <= routes.num_routes:
        raise DescentInputError(f"must be between 0 and routes.num_routes ({routes.num_routes}), got "
                                f"{routes.reverse_routes!r}", file=source, field="routes.reverse_routes")
    for name in ("branch_speed_floor_mps", "branch_cost_m", "reverse_speed_mps"):
        value = getattr(routes, name)
        if not math.isfinite(value) or value < 0.0:
            raise DescentInputError(f"must be finite and >= 0, got {value!r}", file=source, field=f"routes.{name}")


def _check_goal_settings(cfg: "Config", source: str) -> None:
    """The goal selection's lateral weight must be finite and positive, its miss penalty finite and >= 0, and it
    must choose from at least ``num_modes`` goals; the goals' reach must be finite and positive. The route decoder's
    goal head is trained toward the goals on the routes the ground truth follows, which the route assignment finds:
    without ``loss.route_assign_tol_m`` its loss would be zero and the head untrained."""
    weight = cfg.model.goal_lateral_weight
    if not math.isfinite(weight) or weight <= 0.0:
        raise DescentInputError(f"must be finite and > 0, got {weight!r}", file=source, field="model.goal_lateral_weight")
    penalty = cfg.model.goal_miss_penalty_m
    if not math.isfinite(penalty) or penalty < 0.0:
        raise DescentInputError(f"must be finite and >= 0, got {penalty!r}", file=source, field="model.goal_miss_penalty_m")
    if cfg.model.goal_prune < cfg.model.num_modes:
        raise DescentInputError(f"must be at least model.num_modes ({cfg.model.num_modes}), got {cfg.model.goal_prune!r}",
                                file=source, field="model.goal_prune")
    reach = cfg.model.goal_max_arc_m
    if reach is not None and (not math.isfinite(reach) or reach <= 0.0):
        raise DescentInputError(f"must be finite and > 0 (or null: the route's length), got {reach!r}", file=source,
                                field="model.goal_max_arc_m")
    if cfg.model.decoder == "route" and cfg.model.route_goals and cfg.loss.route_assign_tol_m is None:
        raise DescentInputError("model.route_goals needs loss.route_assign_tol_m (the goal head learns the goals on the "
                                "routes the ground truth follows; without it the goal loss is zero)", file=source,
                                field="loss.route_assign_tol_m")


def _check_calibration_speeds(edges: Optional[List[float]], source: str) -> None:
    """The calibration's speed-band edges must be finite, >= 0 and strictly ascending (or None: no calibration)."""
    if edges is None:
        return
    if not all(math.isfinite(e) and e >= 0.0 for e in edges) or any(b <= a for a, b in zip(edges, edges[1:])):
        raise DescentInputError(f"must be finite, >= 0 and strictly ascending (m/s), got {edges!r}", file=source,
                                field="model.calibration_speeds_mps")


def _check_airports(codes: List[str], source: str) -> None:
    """``data.airports`` must name registry airports (so the error names the config file, not a loader)."""
    if not codes:
        raise DescentInputError("no airport given", file=source, field="data.airports")
    for i, code in enumerate(codes):
        try:
            normalize_icao(code)
        except DescentInputError as exc:
            raise DescentInputError(exc.message, file=source, field=f"data.airports[{i}]") from None


def _check_value(tp: Any, value: Any, source: str, key: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is Union:
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _check_value(inner[0], value, source, key)
    if dataclasses.is_dataclass(tp):
        return _build(tp, value, source, key + ".")
    if origin in (list, List):
        if not isinstance(value, list):
            raise DescentInputError(f"expected a list, got {value!r}", file=source, field=key)
        return [_check_value(args[0], v, source, f"{key}[{i}]") for i, v in enumerate(value)]
    if origin in (dict, Dict):
        if not isinstance(value, dict):
            raise DescentInputError(f"expected a mapping, got {value!r}", file=source, field=key)
        return {str(k): _check_value(args[1], v, source, f"{key}.{k}") for k, v in value.items()}
    if tp is bool:
        if not isinstance(value, bool):
            raise DescentInputError(f"expected true/false, got {value!r}", file=source, field=key)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise DescentInputError(f"expected an integer, got {value!r}", file=source, field=key)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise DescentInputError(f"expected a number, got {value!r}", file=source, field=key)
        if not math.isfinite(value):  # YAML .nan/.inf: no setting means anything with them
            raise DescentInputError(f"must be a finite number, got {value!r}", file=source, field=key)
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise DescentInputError(f"expected a string, got {value!r}", file=source, field=key)
        return value
    return value


def _build(cls: Any, raw: Any, source: str, prefix: str) -> Any:
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise DescentInputError(f"expected a mapping, got {type(raw).__name__}", file=source, field=prefix.rstrip(".") or None)
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(raw) - names)
    if unknown:
        raise DescentInputError(f"unknown key(s) {unknown}; allowed: {sorted(names)}", file=source, field=prefix + str(unknown[0]))
    kwargs = {name: _check_value(hints[name], raw[name], source, prefix + name) for name in raw}
    return cls(**kwargs)


def load_config(path: Union[str, Path], overrides: Optional[Dict[str, Any]] = None) -> Config:
    """Read a YAML experiment file (a path, or a shipped config's name: :func:`resolve_config`); ``overrides``
    maps dotted keys (``train.lr``) to values."""
    path = resolve_config(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise DescentInputError("config file not found", file=path) from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise DescentInputError(f"cannot parse YAML ({exc})", file=path) from None
    raw = raw or {}
    if not isinstance(raw, dict):
        raise DescentInputError("top level must be a mapping", file=path)
    for dotted, value in (overrides or {}).items():
        node = raw
        parts = dotted.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return Config.from_dict(raw, source=str(path))
