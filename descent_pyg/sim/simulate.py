"""Top level: simulate airports over days × hours and write a complete Amelia-layout data root.

Each (airport, day) is one continuous run: a ``warmup_s`` warm-up, then ``hours`` consecutive UTC
hours starting at ``start_hour`` (default 12:00 UTC, i.e. 07:00–08:00 local on the US east coast) of
``start_date + day``. Random streams come from (seed, airport, day, hour, purpose), so the same
arguments give byte-identical files. Files are numbered per airport from 1 in write order.
"""

from __future__ import annotations

import datetime as dt
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from descent_pyg.core.airports import get_airport, parse_airports
from descent_pyg.maps.airfield import load_airfield
from descent_pyg.sim import writer
from descent_pyg.sim.engine import Engine
from descent_pyg.sim.errors import HELD_THEN_ENTERED, MISSED_HOLD, STREAM_ERRORS, ErrorInjector, ErrorParams, write_events
from descent_pyg.sim.params import STREAM_AGENTS, STREAM_SCHEDULE, STREAM_SENSOR, STREAM_WIND, SimParams, rng_stream
from descent_pyg.sim.scheduler import choose_config, hour_events, initial_parked, wind_series
from descent_pyg.sim.sensor import SensorParams, Truth, process_tracks
from descent_pyg.sim.world import World

log = logging.getLogger(__name__)

DEFAULT_START_HOUR = 12
HOUR_S = 3600


@dataclass
class SimReport:
    """What a simulation wrote and counted.

    Attributes:
        files: written CSV paths per airport (write order).
        rows: rows per written CSV.
        counts: per airport event counters (takeoffs, landings, crossings, go_arounds, skipped_*, removed_*).
        seconds_per_hour: wall seconds per simulated hour (simulation + sensor + writing), per airport-day.
        seconds_per_hour_by_airport: median of those per airport.
        truth: per airport list (one per day) of noise-free tracks, when ``keep_truth``.
        hour_rows: per airport, the rows of each written file exactly as written (quantised
            :data:`~descent_pyg.sim.sensor.OBS_FIELDS` arrays), when ``keep_truth``.
        worlds: per airport :class:`World`, when ``keep_truth``.
    """

    files: Dict[str, List[Path]] = field(default_factory=dict)
    rows: Dict[str, List[int]] = field(default_factory=dict)
    counts: Dict[str, Dict[str, int]] = field(default_factory=dict)
    seconds_per_hour: List[float] = field(default_factory=list)
    seconds_per_hour_by_airport: Dict[str, float] = field(default_factory=dict)
    truth: Dict[str, List[List[Truth]]] = field(default_factory=dict)
    hour_rows: Dict[str, List[Dict[str, np.ndarray]]] = field(default_factory=dict)
    worlds: Dict[str, World] = field(default_factory=dict)


def _day_unix(start_date: str, day: int, start_hour: int) -> int:
    d = dt.datetime.strptime(start_date, "%Y-%m-%d").replace(tzinfo=dt.timezone.utc)
    return int((d + dt.timedelta(days=day, hours=start_hour)).timestamp())


def run_day(world: World, icao: str, day: int, hours: int, seed: int, params: SimParams,
            errors: Optional[ErrorParams] = None, injected: Optional[List[Dict]] = None) -> tuple:
    """Simulate one airport-day; returns ``(truths, counts)`` with times relative to the first hour.

    With ``errors``, operational errors are injected (their own random stream) and their true events
    are appended to ``injected``.
    """
    warm = int(params.warmup_s)
    winds = wind_series(rng_stream(seed, icao, day, -1, STREAM_WIND), hours + 1)
    configs = {h: choose_config(world, winds[h + 1]) for h in range(-1, hours)}
    injector = None if errors is None else \
        ErrorInjector(errors, rng_stream(seed, icao, day, -1, STREAM_ERRORS), [rw.name for rw in world.runways])
    engine = Engine(world, params, rng_stream(seed, icao, day, -1, STREAM_AGENTS), configs, get_airport(icao).max_alt_ft, injector)
    n_st = len(world.stands)
    events = initial_parked(icao, rng_stream(seed, icao, day, -1, STREAM_SCHEDULE), params, -warm, n_st)
    for h in range(-1, hours):
        events += [e for e in hour_events(icao, rng_stream(seed, icao, day, h, STREAM_SCHEDULE), params, h * HOUR_S, n_st) if e.t >= -warm]
    events.sort(key=lambda e: (e.t, e.kind))
    k = 0
    for t in range(-warm, hours * HOUR_S):
        while k < len(events) and events[k].t <= t:
            engine.spawn(events[k], t)
            k += 1
        engine.step(t)
    truths = engine.truths(hours * HOUR_S)
    counts = dict(engine.counts)
    counts.update(event_counts(truths))
    if injector is not None:
        injector.separation_events(truths)
        injected.extend(injector.events)
        counts["injected_incursions"] = sum(e["kind"] == "runway_incursion" for e in injector.events)
        counts["injected_separations"] = sum(e["kind"] == "separation" for e in injector.events)
        counts["injected_missed_holds"] = sum(e.get("cause") == MISSED_HOLD for e in injector.events)
        counts["injected_missed_holds_no_owner"] = injector.missed_no_owner
        counts["injected_held_opportunities"] = injector.opportunities[HELD_THEN_ENTERED]
        counts["injected_missed_hold_opportunities"] = injector.opportunities[MISSED_HOLD]
    return truths, counts


def event_counts(truths: Sequence[Truth]) -> Dict[str, int]:
    """Runway lock acquisitions inside the written hours, by role: takeoffs, landings, crossings."""
    out = {"takeoffs": 0, "landings": 0, "crossings": 0}
    names = {"takeoff": "takeoffs", "landing": "landings", "crossing": "crossings"}
    for tr in truths:
        for ev in tr.events:
            if ev[1] == "acquire" and ev[0] >= 0 and ev[2] in names:
                out[names[ev[2]]] += 1
    return out


def _split_hours(rows: Dict[str, np.ndarray], hours: int) -> List[Dict[str, np.ndarray]]:
    out = []
    for h in range(hours):
        sel = (rows["t"] >= h * HOUR_S) & (rows["t"] < (h + 1) * HOUR_S)
        out.append({k: (v[sel] if np.ndim(v) else v) for k, v in rows.items()})
    return out


def simulate(
    airports: Sequence[str],
    hours: int,
    days: int,
    start_date: str,
    seed: int,
    out_root: Path,
    start_hour: int = DEFAULT_START_HOUR,
    keep_truth: bool = False,
    params: Optional[SimParams] = None,
    sensor: Optional[SensorParams] = None,
    write_graph: bool = True,
    errors: Optional[ErrorParams] = None,
) -> SimReport:
    """Simulate and write ``out_root`` in the Amelia-10 layout.

    Args:
        airports: ICAO codes or ``"all"``.
        hours: consecutive hours per day (1..24), from ``start_hour`` UTC.
        days: number of days from ``start_date`` (``YYYY-MM-DD``).
        seed: master seed.
        out_root: data root to write.
        keep_truth: keep the noise-free tracks and worlds in the report (tests, calibration).
        errors: inject operational errors and write their true events to
            ``ROOT/injected_events/<icao>.jsonl`` (:mod:`descent_pyg.sim.errors`); ``None``: none.

    Returns:
        :class:`SimReport`.
    """
    params, sensor = params or SimParams(), sensor or SensorParams()
    report = SimReport()
    out_root = Path(out_root)
    for icao in parse_airports(airports):
        airport = get_airport(icao)
        world = World(load_airfield(icao), params)
        acc = writer.LimitsAccumulator()
        files, nrows, counts = [], [], {}
        for day in range(days):
            t0 = time.perf_counter()
            events: List[Dict] = []
            truths, c = run_day(world, icao, day, hours, seed, params, errors, events)
            if errors is not None:
                write_events(out_root, icao, events, _day_unix(start_date, day, start_hour), hours)
            rows = process_tracks(truths, airport, rng_stream(seed, icao, day, -1, STREAM_SENSOR), sensor)
            c["removed_alt"], c["removed_fence"] = int(rows.pop("removed_alt")), int(rows.pop("removed_fence"))
            for h, part in enumerate(_split_hours(writer.quantise(rows), hours)):
                if len(part["t"]) == 0:
                    log.warning("%s day %d hour %d: no rows, no file written", icao, day, h)
                    continue
                unix = _day_unix(start_date, day, start_hour) + h * HOUR_S
                path = writer.csv_path(out_root, icao, len(files) + 1, unix)
                nrows.append(writer.write_csv(path, part))
                files.append(path)
                acc.add(part)
                if keep_truth:
                    report.hour_rows.setdefault(icao, []).append(part)
            for k, v in c.items():
                counts[k] = counts.get(k, 0) + int(v)
            report.seconds_per_hour.append((time.perf_counter() - t0) / hours)
            if keep_truth:
                report.truth.setdefault(icao, []).append(truths)
            log.info("%s day %d: %s", icao, day, c)
        acc.write(out_root, airport)
        if write_graph:
            writer.write_graph(out_root, icao)
        report.files[icao], report.rows[icao], report.counts[icao] = files, nrows, counts
        report.seconds_per_hour_by_airport[icao] = float(np.median(report.seconds_per_hour[-days:]))
        if keep_truth:
            report.worlds[icao] = world
    return report
