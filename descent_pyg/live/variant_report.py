"""The feed-variant table: each variant of :mod:`descent_pyg.live.feed_variants` through ``descent live``, against the
1 Hz baseline.

Per variant: lines read and accepted, agent-ticks of the baseline predicted (by callsign and second, at the
agents' recorded seconds), minFDE at 10 s over the agent-ticks both predicted (and its ratio to the baseline),
alerts opened, alerts opened that the baseline has not (by kind and agent pair), and the largest change of
another agent's predicted positions (agents other than the ones the variant changed).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence, Set, Tuple

import numpy as np

from descent_pyg.live.feed_variants import Truth, compare, score_predictions, truth_id, write_variants

LIVE_TIMEOUT_S = 1800
COLUMNS = ("variant", "lines", "accepted", "bad", "agent_ticks", "share", "min_fde", "fde_ratio", "alerts",
           "new_alerts", "others_max_change_m")


def run_live(feed: Path, out_dir: Path, checkpoint: Path, airport: str, extra: Sequence[str] = ()) -> Dict[str, object]:
    """``descent live`` on ``feed`` (a subprocess, ``--pace fast``); returns its summary and output paths."""
    preds, alerts = out_dir / f"{feed.stem}.preds.jsonl", out_dir / f"{feed.stem}.alerts.jsonl"
    cmd = [sys.executable, "-m", "descent_pyg.cli.main", "live", "--checkpoint", str(checkpoint), "--airport", airport,
           "--input", str(feed), "--out", str(preds), "--alerts", str(alerts), "--pace", "fast", *extra]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=LIVE_TIMEOUT_S,
                         env={**os.environ, "OMP_NUM_THREADS": "1"})
    if res.returncode != 0:
        raise RuntimeError(f"descent live failed on {feed}: {res.stderr[-2000:]}")
    return {"summary": json.loads(res.stderr.strip().splitlines()[-1]), "preds": preds, "alerts": alerts}


def _records(path: Path) -> List[dict]:
    return [json.loads(line) for line in Path(path).read_text().splitlines()]


def alert_keys(preds: Path, alerts: Path) -> Set[Tuple[str, Tuple[int, ...]]]:
    """``(kind, sorted track IDs)`` of every alert opened (agent ids mapped to track IDs by the predictions)."""
    ids = {int(r["agent"]): truth_id(r) for r in _records(preds)}
    return {(a["kind"], tuple(sorted(ids.get(int(x), -1) for x in a["agents"]))) for a in _records(alerts)
            if a.get("event") == "open"}


def mode_ends(preds: Path) -> Dict[Tuple[int, int], np.ndarray]:
    """``{(track ID, t): [k, F, 2]}`` predicted positions of a prediction file."""
    out = {}
    for r in _records(preds):
        ident = truth_id(r)
        if ident is not None:
            out[(ident, int(r["t"]))] = np.array([np.stack([m["x_m"], m["y_m"]], -1) for m in r["modes"]])
    return out


def others_change(variant: Path, baseline: Path, changed: Sequence[int]) -> float:
    """Largest change (m) of any predicted position of an agent the variant did not change."""
    a, b = mode_ends(variant), mode_ends(baseline)
    worst = 0.0
    for key, pa in a.items():
        pb = b.get(key)
        if key[0] in changed or pb is None:
            continue
        worst = max(worst, float(np.abs(pa - pb).max()) if pa.shape == pb.shape else float("inf"))
    return worst


def variant_table(truth: Truth, folder: Path, checkpoint: Path, airport: str, seed: int = 0,
                  extra: Sequence[str] = (), names: Optional[Sequence[str]] = None) -> List[Dict[str, object]]:
    """One row per variant (:data:`COLUMNS`), the baseline first."""
    files = write_variants(truth, folder, seed, names=None if names is None else ["baseline_1hz", *names])
    runs = {name: run_live(path, folder, checkpoint, airport, extra) for name, (path, _) in files.items()}
    return score_runs(truth, files, runs)


def score_runs(truth: Truth, files: Mapping[str, Tuple[Path, Mapping[str, object]]],
               runs: Mapping[str, Mapping[str, object]]) -> List[Dict[str, object]]:
    """The rows of :func:`variant_table` from finished runs (``{name: {"summary", "preds", "alerts"}}``)."""
    base = runs["baseline_1hz"]
    base_scores = score_predictions(base["preds"], truth)
    base_alerts = alert_keys(base["preds"], base["alerts"])
    rows = []
    for name, run in runs.items():
        s = run["summary"]
        cmp = compare(score_predictions(run["preds"], truth), base_scores, files[name][1]["end"])
        opened = alert_keys(run["preds"], run["alerts"])
        changed = list(files[name][1].get("agents", []))
        rows.append({"variant": name, "lines": s["lines"], "accepted": s["accepted"], "bad": s["bad"],
                     "agent_ticks": cmp["agent_ticks"], "share": cmp["share"], "min_fde": cmp["min_fde"],
                     "fde_ratio": cmp["fde_ratio"], "alerts": len(opened), "new_alerts": len(opened - base_alerts),
                     "others_max_change_m": others_change(run["preds"], base["preds"], changed) if changed else None})
    return rows


def markdown(rows: Sequence[Mapping[str, object]]) -> str:
    """The table as markdown."""
    head = ("| variant | lines | accepted | rejected (kind) | agent-ticks | of baseline | minFDE@10 s m | x baseline | "
            "alerts | new alerts | other agents' max change m |")
    out = [head, "|" + "---|" * 11]
    for r in rows:
        bad = ", ".join(f"{v} {k}" for k, v in dict(r["bad"]).items()) or "-"
        other = "-" if r["others_max_change_m"] is None else f"{r['others_max_change_m']:.2f}"
        out.append(f"| {r['variant']} | {r['lines']} | {r['accepted']} | {bad} | {r['agent_ticks']} | {r['share']:.3f} | "
                   f"{r['min_fde']:.1f} | {r['fde_ratio']:.2f} | {r['alerts']} | {r['new_alerts']} | {other} |")
    return "\n".join(out)
