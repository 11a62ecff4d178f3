"""Figures of ``descent alerts-eval``: one caught event per kind (map, tracks, modes, the alert's conflict
point) and a timeline of every predictor's alert episodes against the true events."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from descent_pyg.core import keys as K  # noqa: E402
from descent_pyg.live.alert_eval import Match, Replay, match  # noqa: E402
from descent_pyg.live.alerts import KINDS  # noqa: E402
from descent_pyg.maps.airfield import Airfield  # noqa: E402

AGENT_COLOURS = ("tab:blue", "tab:red")


def best_caught(replays: Sequence[Replay], kind: str, name: str, horizon: int) -> Optional[Tuple[Replay, Match]]:
    """The event of ``kind`` that ``name`` warned earliest (with its replay), or ``None``."""
    best = None
    for r in replays:
        for m in match(r, horizon)["matches"]:
            w = m.warning.get(name)
            if m.event.kind == kind and w is not None and w > 0 and m.alert_id[name] in r.snapshots[name]:
                if best is None or w > best[1].warning[name]:
                    best = (r, m)
    return best


def _draw_map(ax: plt.Axes, af: Airfield, centre: np.ndarray, half: float) -> None:
    """Airfield edges (runways thicker) around ``centre`` (m); east horizontal, north up."""
    for u, v in af.graph.edges():
        a, b = af.node_xy[u], af.node_xy[v]
        if np.abs(0.5 * (a + b) - centre).max() < 2 * half:
            ax.plot([a[1], b[1]], [a[0], b[0]], color="0.8", lw=0.8, zorder=1)
    for rw in af.runways:
        ax.plot([rw.end_a[1], rw.end_b[1]], [rw.end_a[0], rw.end_b[0]], color="0.55", lw=3, zorder=1)


def event_png(replay: Replay, m: Match, name: str, af: Airfield, out: Path, horizon: int) -> Path:
    """One caught event: recorded tracks (history and future), the predicted modes at the alert's first
    tick (line width by probability), the alert's conflict point and the true event's place."""
    snap = replay.snapshots[name][m.alert_id[name]]
    tf = replay.track
    times = tf.unix_start + tf.frames
    window = (times >= snap.t - 10) & (times <= m.event.t + 10)
    fig, ax = plt.subplots(figsize=(7, 7))
    pts = [snap.pos, snap.xy[None]]
    for c, agent in enumerate(m.event.agents):
        row = int(np.flatnonzero(tf.agent_ids == agent)[0])
        xy = tf.values[row][:, [K.SEQ_X, K.SEQ_Y]] * 1000.0
        ok = window & tf.present[row]
        ax.plot(xy[ok, 1], xy[ok, 0], color=AGENT_COLOURS[c], lw=1.5, ls="--", zorder=3, label=f"agent {agent}: recorded")
        for k in range(snap.modes.shape[1]):
            mode = snap.modes[c, k]
            ax.plot(mode[:, 1], mode[:, 0], color=AGENT_COLOURS[c], alpha=0.8, lw=0.5 + 4 * snap.probs[c, k], zorder=4)
        ax.scatter([snap.pos[c, 1]], [snap.pos[c, 0]], color=AGENT_COLOURS[c], s=40, zorder=5)
        pts.append(xy[ok])
    ax.scatter([snap.xy[1]], [snap.xy[0]], marker="X", s=160, color="black", zorder=6, label="alert conflict point")
    if np.isfinite(m.event.xy).all():
        ax.scatter([m.event.xy[1]], [m.event.xy[0]], marker="*", s=200, color="gold", edgecolor="k", zorder=6,
                   label="true event")
        pts.append(m.event.xy[None])
    allp = np.concatenate([p for p in pts if len(p)])
    centre = 0.5 * (allp.min(0) + allp.max(0))
    half = max(150.0, 0.6 * float((allp.max(0) - allp.min(0)).max()))
    _draw_map(ax, af, centre, half)
    ax.set_xlim(centre[1] - half, centre[1] + half)
    ax.set_ylim(centre[0] - half, centre[0] + half)
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(f"{m.event.kind} {m.event.runway} ({name}): alert {m.event.t - snap.t} s before the event, "
                 f"k={snap.modes.shape[1]} modes, horizon {horizon} s", fontsize=9)
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def timeline_png(replays: Sequence[Replay], out: Path) -> Path:
    """Alert episodes per predictor and kind (bars from first to last tick) against the true events (ticks)."""
    t0 = min(r.track.unix_start for r in replays)
    names = list(replays[0].alerts)
    rows: List[Tuple[str, str]] = [(kind, src) for kind in KINDS for src in ["truth"] + names]
    fig, ax = plt.subplots(figsize=(12, 0.5 * len(rows) + 1.5))
    for y, (kind, src) in enumerate(rows):
        for r in replays:
            if src == "truth":
                ts = [(e.t - t0) / 60.0 for e in r.events if e.kind == kind]
                ax.scatter(ts, [y] * len(ts), marker="|", s=200, color="black")
            else:
                bars = [((a.first_t - t0) / 60.0, max(a.t - a.first_t, 1) / 60.0) for a in r.alerts[src] if a.kind == kind]
                ax.broken_barh(bars, (y - 0.3, 0.6), color="tab:orange" if src == names[0] else "tab:purple")
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([f"{k}: {s}" for k, s in rows], fontsize=8)
    ax.set_xlabel("minutes from the first replayed second")
    ax.set_title("alert episodes against true events", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def curve_png(curves: Dict[str, List[Dict]], kind: str, out: Path) -> Path:
    """Operating curves of one kind: recall before onset, at 5 s and at 10 s lead (panels) against false warnings
    per hour, one line (or point, for rule-based entries) per predictor
    (:func:`~descent_pyg.live.alert_scores.operating_curve`)."""
    keys = (("recall_before_onset", "before onset"), ("recall_at_5s", "at 5 s lead"), ("recall_at_10s", "at 10 s lead"))
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), sharey=True)
    for ax, (key, label) in zip(axes, keys):
        for name, pts in curves.items():
            xs = [p["false_warnings_per_hour"] for p in pts if p[key] is not None]
            ys = [p[key] for p in pts if p[key] is not None]
            ax.plot(xs, ys, marker="o", ms=4, label=name)
        ax.set_xscale("symlog", linthresh=1.0)
        ax.set_xlabel("false warnings per hour")
        ax.set_title(f"{kind}: recall {label}", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("recall (warnable events)")
    axes[0].set_ylim(-0.02, 1.02)
    axes[-1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def all_pngs(replays: Sequence[Replay], af: Airfield, out_dir: Path, name: str, horizon: int) -> Dict[str, str]:
    """``{kind or "timeline": path}``: one caught event per kind (when ``name`` caught one) and the timeline."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {"timeline": str(timeline_png(replays, out_dir / "alerts_timeline.png"))}
    for kind in KINDS:
        found = best_caught(replays, kind, name, horizon)
        if found is not None:
            paths[kind] = str(event_png(found[0], found[1], name, af, out_dir / f"alert_{kind}.png", horizon))
    return paths
