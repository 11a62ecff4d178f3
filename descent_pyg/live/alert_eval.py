"""``descent alerts-eval``: replay recorded files through the live path, score each predictor's alerts.

Each CSV of the root is fed, as fast as it runs, through :class:`~descent_pyg.live.loop.LiveLoop` and
one :class:`~descent_pyg.live.predict.TickRunner` holding DESCENT and constant velocity (one scene build
per tick for both); each predictor has its own :class:`~descent_pyg.live.alerts.AlertEngine`, so both
go through the same alert logic. True events come from :mod:`descent_pyg.live.events`.

A state-based safety logic (``state logic``, :class:`~descent_pyg.live.state_logic.StateLogicEngine`) is
scored on the same ticks: it reads only the agents' current states (incursions only). With DESCENT,
``state logic + descent`` (:class:`~descent_pyg.live.confirmed_logic.ConfirmedStateLogic`) is the state logic whose
cautions DESCENT's modes confirm into warnings, with DESCENT's separation alerts.

A further entry, ``recorded future`` (:class:`RecordedFuture`), is a reference and not a predictor: each
tick's agents with their recorded next F seconds as one mode of probability 1, through the same alert
logic. What it misses or raises falsely comes from the alert logic and the event definitions, not from
prediction error, so it bounds what any predictor can reach with these settings.

Other operating points of the alert logic (``min_probability`` and ``confirm_ticks``, :class:`OperatingPoint`)
can be scored in the same replay: each gets its own engines fed the same tick predictions.

Matching, per kind and stage: an alert episode matches a true event of the same pair if it was open at that
stage (a warning stage for ``warning``, any for ``caution``) at some tick in ``[t_event - F, t_event + late_s]``
(F: the prediction horizon). The event's warning time is
``t_event`` minus the first such tick (at most F; negative when the first alert came after the onset).
Recall at lead L: the share of warnable events with a warning >= L; the median warning is over the
events warned before their onset. Precision: the share of alert
episodes matching an event; the others are false alerts, counted per replayed hour. Where the side
file names the cause of injected incursions, their recall and warning are also split by cause
(:func:`incursion_causes`), and where it says when each error was decided, :func:`decision_leads` gives the
share of incursions decided at least L s before their onset: the bound on recall at lead L of any predictor
that sees only the past and does not alert on the compliant traffic that looks the same.
"""

from __future__ import annotations

import dataclasses
import logging
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Set, Tuple

import numpy as np

from descent_pyg.core.airports import normalize_icao
from descent_pyg.core.errors import DescentInputError
from descent_pyg.data.amelia_csv import TrackFile, airport_limits, list_track_files, read_track_file
from descent_pyg.live.alerts import INCURSION, KINDS, WARNING, Alert, AlertEngine, AlertTracker
from descent_pyg.live.config import LiveConfig
from descent_pyg.live.confirmed_logic import ConfirmedStateLogic
from descent_pyg.live.events import TrueEvent, root_events, track_positions
from descent_pyg.live.loop import LiveLoop
from descent_pyg.live.predict import TickPrediction, TickRunner
from descent_pyg.live.runtime import MODEL_NAME, Runtime
from descent_pyg.live.source import LineSource
from descent_pyg.live.tracks import Window
from descent_pyg.live.zones import RunwayZones

log = logging.getLogger(__name__)

LEADS_S = (10, 20, 30)
LATE_S = 5
RECORDED_FUTURE = "recorded future"
CONFIRMED = "state logic + descent"
STATE_LOGIC = "state logic"
# How a replay uses DESCENT (``replay_file``'s ``model``): on every tick, only at the state logic's cautions, never.
EVERY_TICK, ON_CAUTIONS, NO_MODEL = "every-tick", "on-cautions", "none"
MODEL_USES = (EVERY_TICK, ON_CAUTIONS, NO_MODEL)
# Where the recorded future has no position (the agent left the file): far off the airfield, apart per agent.
ABSENT_M = 1.0e7


@dataclass(frozen=True)
class OperatingPoint:
    """One setting of the alert logic's two gates (see :class:`~descent_pyg.live.config.LiveConfig`)."""

    min_probability: float
    confirm_ticks: int

    @property
    def label(self) -> str:
        return f"p>={self.min_probability:g}, {self.confirm_ticks} tick(s)"

    @classmethod
    def parse(cls, text: str) -> "OperatingPoint":
        """``"P:N"`` -> probability P in (0, 1], N >= 1 consecutive ticks."""
        try:
            prob, ticks = text.split(":")
            point = cls(float(prob), int(ticks))
        except ValueError:
            raise DescentInputError(f"operating point {text!r} is not PROBABILITY:TICKS (e.g. 0.5:2)",
                                    field="--operating-points") from None
        if not 0.0 < point.min_probability <= 1.0 or point.confirm_ticks < 1:
            raise DescentInputError(f"operating point {text!r}: need 0 < PROBABILITY <= 1 and TICKS >= 1",
                                    field="--operating-points")
        return point

    def apply(self, cfg: LiveConfig) -> LiveConfig:
        return dataclasses.replace(cfg, min_probability=self.min_probability, confirm_ticks=self.confirm_ticks)


class RecordedFuture:
    """The reference predictor of one recorded file: each tick's agents with their recorded next ``horizon``
    seconds as one mode of probability 1.

    Seconds where an agent is not recorded (it left the file, or the file has no row at that second) are placed
    ``ABSENT_M`` off, apart per agent, so they conflict with nothing. The file's positions are read once, not per
    tick, onto one column per second of its span (a file's frames skip the seconds without a row).

    Args:
        track: the recorded file.
        horizon: seconds of future per tick (F).
    """

    def __init__(self, track: TrackFile, horizon: int) -> None:
        xy = track_positions(track)[0]  # [N, T, 2] m, NaN where absent; column k is frame frames[k]
        first = int(track.frames.min())
        span = int(track.frames.max()) - first + 1
        self.xy = np.full((xy.shape[0], span + horizon, 2), np.nan)  # [N, seconds + F, 2]
        self.xy[:, track.frames.astype(np.int64) - first] = xy
        self.row = {int(a): n for n, a in enumerate(track.agent_ids)}
        self.start = int(track.unix_start) + first
        self.horizon = horizon

    def __call__(self, pred: TickPrediction) -> TickPrediction:
        """``pred`` with its modes replaced (shapes as :class:`~descent_pyg.live.predict.TickPrediction`, k = 1)."""
        col = int(pred.t) - self.start
        rows = [self.row[int(a)] for a in pred.agent_ids.tolist()]
        fut = self.xy[rows, col + 1:col + 1 + self.horizon]  # [B, F, 2]
        far = ABSENT_M * (1.0 + np.arange(len(rows)))[:, None, None]
        modes = np.where(np.isnan(fut), far, fut)[:, None]
        return dataclasses.replace(pred, modes=modes, probs=np.ones((len(rows), 1)))


def recorded_future(track: TrackFile, pred: TickPrediction, horizon: int) -> TickPrediction:
    """One tick of :class:`RecordedFuture` (for a single tick; a replay builds the class once per file)."""
    return RecordedFuture(track, horizon)(pred)


@dataclass
class Snapshot:
    """The two agents' predictions at the tick an alert opened.

    Shapes:
        pos ``[2, 2]`` (m), modes ``[2, k, F, 2]`` (m), probs ``[2, k]``, xy ``[2]`` the conflict point (m).
    """

    t: int
    pos: np.ndarray
    modes: np.ndarray
    probs: np.ndarray
    xy: np.ndarray
    t_conflict: int


@dataclass
class Replay:
    """One recorded file replayed: its alerts (and their opening snapshots) per predictor, and its truth.

    ``points``: the alerts of each extra operating point (its label -> per predictor). ``incursions_only``: the
    entries that raise no separation alerts (their separation is not scored). ``model_ticks``: ticks DESCENT
    predicted.
    """

    file: Path
    track: TrackFile
    events: List[TrueEvent]
    alerts: Dict[str, List[Alert]]
    snapshots: Dict[str, Dict[int, Snapshot]]
    seconds: int
    tick_s: List[float] = field(default_factory=list)
    points: Dict[str, Dict[str, List[Alert]]] = field(default_factory=dict)
    incursions_only: Set[str] = field(default_factory=set)
    model_ticks: int = 0

    def kinds(self, name: str) -> Tuple[str, ...]:
        """The alert kinds entry ``name`` is scored on."""
        return (INCURSION,) if name in self.incursions_only else KINDS


def make_engine(name: str, rt: Runtime, zones: RunwayZones, cfg: LiveConfig,
                modes: Optional[Callable[[TickPrediction], TickPrediction]] = None) -> object:
    """The alert engine of one entry: the state logic for ``STATE_LOGIC``, the state logic confirmed by the modes
    for ``CONFIRMED`` (with ``modes``: by the modes it returns, incursions only), else the mode-based alert logic."""
    tracker = AlertTracker(rt.airport.frame, cfg)
    if name == STATE_LOGIC:
        return rt.state_logic(zones, tracker, cfg)
    if name == CONFIRMED:
        confirmed = ConfirmedStateLogic(rt.state_logic(zones, tracker, cfg), zones, cfg, tracker, modes=modes)
        return AlertEngine(zones, tracker, cfg, incursions=confirmed, separations=modes is None)
    return AlertEngine(zones, tracker, cfg)


class _Recorder:
    """One predictor's alert engine plus a snapshot of every alert when it opens (``snapshots=False``: none, where
    the ticks it is fed do not carry its modes)."""

    def __init__(self, engine: object, snapshots: bool = True) -> None:
        self.engine, self.snapshots = engine, snapshots
        self.snaps: Dict[int, Snapshot] = {}

    def __call__(self, pred: TickPrediction) -> None:
        self.engine(pred)
        if not self.snapshots:
            return
        for a in self.engine.tracker.open.values():
            if a.id in self.snaps or a.first_t != pred.t:
                continue
            rows = [int(np.flatnonzero(pred.agent_ids == g)[0]) for g in a.agents]
            self.snaps[a.id] = Snapshot(pred.t, pred.pos[rows], pred.modes[rows], pred.probs[rows], a.xy.copy(),
                                        a.t_conflict)


class TickModes:
    """DESCENT's prediction of the current tick, made only when asked for (at most once per tick).

    :meth:`at` gives it each tick's window; calling it with that tick's state (any predictor's prediction of the
    same window) returns DESCENT's prediction of the window, the same as a replay predicting every tick gives up
    to the float summation order of its batches (``tests/test_live_batched_ticks.py``).
    """

    def __init__(self, runner: TickRunner) -> None:
        self.runner = runner
        self.win: Optional[Window] = None
        self.pred: Optional[TickPrediction] = None
        self.ticks = 0  # ticks predicted

    def at(self, win: Window) -> None:
        self.win, self.pred = win, None

    def __call__(self, state: TickPrediction) -> TickPrediction:
        if self.pred is None:
            self.pred = self.runner.run(self.win)[MODEL_NAME]
            self.ticks += 1
        if self.pred.t != state.t or not np.array_equal(self.pred.agent_ids, state.agent_ids):
            raise RuntimeError(f"tick {state.t}: DESCENT's prediction is of tick {self.pred.t} or of other agents")
        return self.pred


def head_csv(path: Path, seconds: int, folder: Path) -> Path:
    """A copy of the CSV holding its header and its first ``seconds`` frames."""
    lines = path.read_text().splitlines()
    out = folder / path.name
    out.write_text("\n".join([lines[0]] + [ln for ln in lines[1:] if int(ln.split(",", 1)[0]) < seconds]) + "\n")
    return out


class ReplayStopped(BaseException):
    """A replay ended by SIGINT / SIGTERM (raised by the caller's signal handler; the live loop leaves signals
    to it): the whole evaluation stops, it is not scored on a partial file. A ``BaseException``, as
    ``KeyboardInterrupt`` is, so that no ``except Exception`` on the way (a logging handler's) swallows it."""


def replay_file(rt: Runtime, root: Path, path: Path, max_seconds: Optional[int] = None,
                points: Sequence[OperatingPoint] = (), batch_ticks: int = 1, model: str = EVERY_TICK) -> Replay:
    """Replay one Amelia CSV (its first ``max_seconds`` seconds, or all) through the live path.

    Each predictor (and the recorded future) goes through the runtime's alert settings and through each of
    ``points``. ``batch_ticks`` successive seconds are predicted in one batch (:class:`~descent_pyg.live.loop.LiveLoop`);
    the tick callback reads only its window and predictions, so the alerts do not depend on it. ``model``
    (:data:`MODEL_USES`): DESCENT on every tick; on ``ON_CAUTIONS`` only at the ticks where the state logic holds a
    caution, for the incursions of ``state logic + descent`` (the rest is as ``NO_MODEL``); ``NO_MODEL``: constant
    velocity, the recorded future and the state logic only (DESCENT is most of a tick's time).
    """
    if model not in MODEL_USES:
        raise ValueError(f"model must be one of {MODEL_USES}, got {model!r}")
    zones = RunwayZones.from_airfield(rt.airfield)
    runner = rt.runner(with_baseline=True, model=model == EVERY_TICK)
    track = read_track_file(path, airport_limits(root, rt.icao))
    names = list(runner.predictors) + [RECORDED_FUTURE]
    lazy = TickModes(rt.runner(model=True)) if model == ON_CAUTIONS else None
    recorders = {name: _Recorder(make_engine(name, rt, zones, rt.live)) for name in names + [STATE_LOGIC]}
    if model != NO_MODEL:
        recorders[CONFIRMED] = _Recorder(make_engine(CONFIRMED, rt, zones, rt.live, lazy), snapshots=lazy is None)
    extra = {pt.label: {name: AlertEngine(zones, AlertTracker(rt.airport.frame, pt.apply(rt.live)), pt.apply(rt.live))
                        for name in names} for pt in points}
    reference = RecordedFuture(track, rt.cfg.scenes.fut_len)

    def on_tick(win: Window, preds: Dict[str, TickPrediction]) -> None:
        now = next(iter(preds.values()))
        preds = {**preds, RECORDED_FUTURE: reference(now), STATE_LOGIC: now}
        if lazy is not None:
            lazy.at(win)
            preds[CONFIRMED] = now  # its state; DESCENT's modes come from ``lazy`` where it holds a caution
        elif CONFIRMED in recorders:
            preds[CONFIRMED] = preds[MODEL_NAME]
        for name, pred in preds.items():
            recorders[name](pred)
            for engines in extra.values():
                if name in engines:
                    engines[name](pred)

    loop = LiveLoop(rt.airport, rt.store(smooth=False), runner, on_tick, fmt="csv", source_path=str(path),
                    batch_ticks=batch_ticks, handle_signals=False)
    with tempfile.TemporaryDirectory() as tmp:
        feed = path if max_seconds is None else head_csv(path, max_seconds, Path(tmp))
        loop.run(LineSource(str(feed)))
    for engine in [r.engine for r in recorders.values()] + [e for engines in extra.values() for e in engines.values()]:
        engine.finish()
    seconds = len(loop.latencies)
    events = root_events(root, rt.icao, track, zones, rt.live, rt.cfg.scenes.min_valid_points)
    if max_seconds is not None:
        end = track.unix_start + max_seconds
        events = [e for e in events if e.t < end]
    log.info("alerts-eval %s: %d ticks (DESCENT on %s), %d true events, alerts %s", path.name, seconds,
             lazy.ticks if lazy is not None else ("none" if model == NO_MODEL else "all"), len(events),
             {n: len(r.engine.tracker.all()) for n, r in recorders.items()})
    incursions_only = {STATE_LOGIC} | ({CONFIRMED} if lazy is not None else set())
    return Replay(path, track, events, {n: r.engine.tracker.all() for n, r in recorders.items()},
                  {n: r.snaps for n, r in recorders.items()}, seconds, list(loop.latencies),
                  {label: {n: e.tracker.all() for n, e in engines.items()} for label, engines in extra.items()},
                  incursions_only, lazy.ticks if lazy is not None else (seconds if model == EVERY_TICK else 0))


def replay_root(rt: Runtime, root: Path, max_files: Optional[int] = None, max_seconds: Optional[int] = None,
                points: Sequence[OperatingPoint] = (), batch_ticks: int = 1, model: str = EVERY_TICK) -> List[Replay]:
    """Replay the root's files at the runtime's airport (the first ``max_files``, or all)."""
    paths = list_track_files(root, rt.icao)[: max_files or None]
    return [replay_file(rt, root, p, max_seconds, points, batch_ticks, model) for p in paths]


@dataclass(frozen=True)
class RuntimeSpec:
    """What a replay worker process loads its own :class:`~descent_pyg.live.runtime.Runtime` from
    (:func:`~descent_pyg.live.runtime.load_runtime`'s arguments)."""

    checkpoint: Path
    airport: str
    data_root: Path
    live: LiveConfig
    threads: int = 1


_WORKER: Dict[str, Runtime] = {}  # the runtime of a replay worker process, loaded once by its initializer


def _init_worker(spec: RuntimeSpec, log_level: int = logging.INFO) -> None:
    from descent_pyg.live.runtime import load_runtime

    if not logging.getLogger().handlers:  # a spawned worker starts unconfigured: log its files as the parent does
        logging.basicConfig(level=log_level, format="%(levelname)s %(name)s: %(message)s")

    _WORKER["rt"] = load_runtime(spec.checkpoint, spec.airport, spec.data_root, spec.live, spec.threads)


def _replay_in_worker(path: Path, root: Path, max_seconds: Optional[int], points: Sequence[OperatingPoint],
                      batch_ticks: int, model: str) -> Replay:
    return replay_file(_WORKER["rt"], root, path, max_seconds, points, batch_ticks, model)


def replay_root_parallel(spec: RuntimeSpec, root: Path, jobs: int, max_files: Optional[int] = None,
                         max_seconds: Optional[int] = None, points: Sequence[OperatingPoint] = (),
                         batch_ticks: int = 1, model: str = EVERY_TICK) -> List[Replay]:
    """:func:`replay_root` with the files spread over ``jobs`` worker processes, in the root's file order.

    Files are independent (each replay starts from an empty track store), so the replays equal the
    sequential ones. Workers are spawned, not forked, so none inherits the parent's OpenMP threads; they are
    terminated when the parent stops (a signal, an error), not left to finish their files.
    """
    import multiprocessing

    paths = list_track_files(root, normalize_icao(spec.airport))[: max_files or None]
    ctx = multiprocessing.get_context("spawn")
    pool = ctx.Pool(processes=max(1, min(jobs, len(paths))), initializer=_init_worker,
                    initargs=(spec, logging.getLogger().getEffectiveLevel()))
    try:
        pending = [pool.apply_async(_replay_in_worker, (p, root, max_seconds, tuple(points), batch_ticks, model))
                   for p in paths]
        replays = [r.get() for r in pending]
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
    return replays


def warning_time(alert: Alert, event: TrueEvent, horizon: int, late_s: int = LATE_S,
                 stage: Optional[str] = None) -> Optional[int]:
    """``event.t`` minus the alert's first tick in ``[event.t - horizon, event.t + late_s]`` (``None``: no such tick);
    with ``stage="warning"`` only its warning ticks count."""
    ticks = [h[0] for h in alert.history if event.t - horizon <= h[0] <= event.t + late_s
             and (stage != WARNING or h[3] == WARNING)]
    return int(event.t - min(ticks)) if ticks else None


@dataclass
class Match:
    """An event and its best warning per predictor (``None``: missed); alert ids that matched."""

    event: TrueEvent
    warning: Dict[str, Optional[int]]
    alert_id: Dict[str, Optional[int]]


def match(replay: Replay, horizon: int, stage: Optional[str] = None) -> Dict[str, object]:
    """Per predictor: the events' matches and the set of alert ids that matched some event (at ``stage``:
    ``"warning"`` counts only warning ticks, ``None`` or ``"caution"`` every tick)."""
    matches = [Match(e, {}, {}) for e in replay.events]
    matched: Dict[str, set] = {}
    for name, alerts in replay.alerts.items():
        matched[name] = set()
        for m in matches:
            best, best_id = None, None
            for a in alerts:
                if a.kind != m.event.kind or a.agents != m.event.agents:
                    continue
                w = warning_time(a, m.event, horizon, stage=stage)
                if w is not None:
                    matched[name].add(a.id)
                    if best is None or w > best:
                        best, best_id = w, a.id
            m.warning[name], m.alert_id[name] = best, best_id
    return {"matches": matches, "matched_alerts": matched}


def _recall_row(ms: Sequence[Match], name: str, leads: Sequence[int]) -> Dict[str, object]:
    """Events, caught, recall at each lead and the median warning of one predictor over the matches ``ms``."""
    warn = [m.warning[name] for m in ms if (m.warning[name] or 0) > 0]
    row: Dict[str, object] = {"events": len(ms), "caught": sum(m.warning[name] is not None for m in ms)}
    for lead in leads:
        row[f"recall_at_{lead}s"] = (sum((m.warning[name] or -1) >= lead for m in ms) / len(ms)) if ms else None
    row["median_warning_s"] = float(np.median(warn)) if warn else None
    return row


def _warnable(scored: Sequence[Dict[str, object]], kind: str) -> List[Match]:
    return [m for s in scored for m in s["matches"] if m.event.kind == kind and m.event.warnable]


def metrics(replays: Sequence[Replay], horizon: int, leads: Sequence[int] = LEADS_S,
            stage: Optional[str] = None) -> Dict[str, Dict[str, Dict]]:
    """``{predictor: {kind: {events, alerts, recall_at_<L>s, precision, median_warning_s, false_alerts_per_hour}}}``.

    With ``stage="warning"`` only the episodes that became warnings count as alerts, and only their warning ticks
    as warnings (:func:`match`).
    """
    hours = sum(r.seconds for r in replays) / 3600.0
    scored = [match(r, horizon, stage) for r in replays]
    out: Dict[str, Dict[str, Dict]] = {}
    for name in (replays[0].alerts if replays else {}):
        out[name] = {}
        for kind in replays[0].kinds(name):
            ms = _warnable(scored, kind)
            alerts = [(i, a) for i, r in enumerate(replays) for a in r.alerts[name]
                      if a.kind == kind and (stage != WARNING or a.stage == WARNING)]
            good = sum(a.id in scored[i]["matched_alerts"][name] for i, a in alerts)
            row = {**_recall_row(ms, name, leads), "alerts": len(alerts), "false_alerts": len(alerts) - good,
                   "hours": hours}
            row["precision"] = good / len(alerts) if alerts else None
            row["false_alerts_per_hour"] = (len(alerts) - good) / hours if hours > 0 else None
            out[name][kind] = row
    return out


def incursion_causes(replays: Sequence[Replay], horizon: int, leads: Sequence[int] = LEADS_S) -> Dict[str, Dict[str, Dict]]:
    """``{predictor: {cause: {events, caught, recall_at_<L>s, median_warning_s}}}`` of the warnable incursions
    by the side file's ``cause``; ``{}`` when no event has one. Incursions found only in the tracks are
    ``"none"``. Alerts carry no cause, so precision and false alerts stay per kind (:func:`metrics`).
    """
    scored = [match(r, horizon) for r in replays]
    ms = _warnable(scored, INCURSION)
    causes = sorted({m.event.cause for m in ms if m.event.cause})
    if not causes:
        return {}
    return {name: {c or "none": _recall_row([m for m in ms if m.event.cause == c], name, leads) for c in causes + [""]}
            for name in replays[0].alerts}


def decision_leads(replays: Sequence[Replay], leads: Sequence[int] = LEADS_S) -> Dict[str, Dict[str, object]]:
    """``{cause: {events, share_decided_<L>s_ahead, median_decision_lead_s}}`` of the warnable incursions whose
    side-file record says when the error was decided (``decided_t``); ``{}`` when none does.

    Before that second the errant agent moves as compliant traffic in the same place does (the simulator
    draws the error then), so ``share_decided_<L>s_ahead`` (events decided at least ``L`` s before their
    onset) is the most that any predictor seeing only the past can catch ``L`` s ahead without alerting on
    that compliant traffic too. It is a property of the events, not of a predictor.
    """
    events = [e for r in replays for e in r.events if e.kind == INCURSION and e.warnable and e.decided_t is not None]
    if not events:
        return {}
    out: Dict[str, Dict[str, object]] = {}
    for cause in sorted({e.cause or "none" for e in events}) + ["all"]:
        lead = np.array([e.t - e.decided_t for e in events if cause in ("all", e.cause or "none")], dtype=float)
        row: Dict[str, object] = {"events": int(lead.size)}
        for L in leads:
            row[f"share_decided_{L}s_ahead"] = float((lead >= L).mean())
        row["median_decision_lead_s"] = float(np.median(lead))
        out[cause] = row
    return out


def point_metrics(replays: Sequence[Replay], horizon: int, leads: Sequence[int] = LEADS_S) -> Dict[str, Dict]:
    """``{operating point label: metrics(...)}`` of the extra operating points replayed (``{}`` when none)."""
    labels = list(replays[0].points) if replays else []
    return {label: metrics([dataclasses.replace(r, alerts=r.points[label]) for r in replays], horizon, leads)
            for label in labels}
