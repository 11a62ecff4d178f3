"""The experiments report: markdown tables (and a JSON summary and a PNG) from the merged results file.

Everything here is a pure function of the merged results (the bootstrap is seeded by each comparison's
name), so the tables committed in RESULTS.md can be checked against what ``descent experiments report``
prints.
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

from descent_pyg.experiments.compare import (
    STRATEGIES, CellStat, Family, cell_stat, comparisons, families, paired,
)
from descent_pyg.experiments.grid import MULTI_AIRPORTS, MULTI_HELD_OUT
from descent_pyg.experiments.paired import PairedDifference
from descent_pyg.training.scene_values import SCENE_METRICS

CELL_LABELS = {"prs": "PRS (default)", "radius": "radius 300 m", "topk": "top-50", "no_map": "PRS, no map context",
               "query": "PRS, query decoder", "query_radius": "radius 300 m, query decoder",
               "query_topk": "top-50, query decoder"}
BASELINE_LABELS = {"constant_velocity": "constant velocity", "map_following": "map following"}
COLUMNS = (("xy_2d/ade@20", "mADE@20"), ("xy_2d/fde@20", "mFDE@20"), ("xy_2d/ade@50", "mADE@50"),
           ("xy_2d/fde@50", "mFDE@50"), ("miss@50", "miss@50"), ("off_map", "off-map"), ("lateral_hit", "lateral hit"),
           ("branch_hit", "branch hit"))
RATES = {"miss@50", "off_map", "lateral_hit", "branch_hit"}
MANOEUVRES = ("turning", "straight", "starting", "stationary")
SHORT = {"xy_2d/fde@50": "mFDE@50", "xy_2d/ade@50": "mADE@50", "xy_2d/fde@20": "mFDE@20", "xy_2d/ade@20": "mADE@20"}


def _fmt(stat: Optional[CellStat], metric: str) -> str:
    if stat is None:
        return "–"
    digits = 3 if metric in RATES else 1
    return f"{stat.mean:.{digits}f} ± {stat.std:.{digits}f}" if len(stat.values) > 1 else f"{stat.mean:.{digits}f}"


def _rows_for(fams: Dict[Tuple[str, str], Family], scope: str, airport: str) -> List[Tuple[str, Family, str]]:
    """``(label, family, predictor)`` of every trained cell and baseline of one scope, scored on ``airport``."""
    rows = [(CELL_LABELS.get(cell, cell), fam, "descent") for (sc, cell), fam in sorted(fams.items())
            if sc == scope and cell != "baselines"]
    order = list(CELL_LABELS.values())
    rows.sort(key=lambda r: order.index(r[0]) if r[0] in order else len(order))
    base = fams.get((scope, "baselines"))
    if base:
        rows += [(label, base, name) for name, label in BASELINE_LABELS.items()]
    return rows


def cell_table(fams: Dict[Tuple[str, str], Family], scope: str, airport: str, strategy: str) -> List[str]:
    """Mean ± std over seeds of every headline metric, one row per cell; the per-seed mFDE@50 at the end."""
    head = "| model | seeds | " + " | ".join(label for _, label in COLUMNS) + " | mFDE@50 per seed |"
    out = [head, "|---" * (len(COLUMNS) + 3) + "|"]
    for label, fam, predictor in _rows_for(fams, scope, airport):
        stats = [cell_stat(fam, predictor, airport, strategy, m) for m, _ in COLUMNS]
        fde = stats[3]
        seeds = "–" if fde is None or predictor != "descent" else str(len(fde.values))
        per_seed = "–" if fde is None or predictor != "descent" else " / ".join(f"{v:.1f}" for v in fde.values)
        out.append(f"| {label} | {seeds} | " + " | ".join(_fmt(s, m) for s, (m, _) in zip(stats, COLUMNS)) + f" | {per_seed} |")
    return out


def manoeuvre_table(fams: Dict[Tuple[str, str], Family], scope: str, airport: str, strategy: str = "critical") -> List[str]:
    """mFDE@50 by manoeuvre class, mean ± std over seeds (scene counts in the header)."""
    run = next(iter((fams.get((scope, "prs")) or next(iter(fams.values()))).values()))
    node = next(iter(run["predictors"].values()))["results"].get(airport, {}).get(strategy, {})
    counts = [node.get("by_manoeuvre", {}).get(cls, {}).get("count", 0) for cls in MANOEUVRES]
    out = ["| model | " + " | ".join(f"{c} ({n})" for c, n in zip(MANOEUVRES, counts)) + " |", "|---" * (len(MANOEUVRES) + 1) + "|"]
    for label, fam, predictor in _rows_for(fams, scope, airport):
        cells = [_fmt(cell_stat(fam, predictor, airport, strategy, "xy_2d/fde@50", "by_manoeuvre", c), "xy_2d/fde@50")
                 for c in MANOEUVRES]
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    return out


def _diff(d) -> str:
    mark = " *" if d.excludes_zero else ""
    return f"{d.mean:+.1f} [{d.low:+.1f}, {d.high:+.1f}]{mark}"


def paired_rows(results: Dict, fams: Dict[Tuple[str, str], Family]) -> List[Dict]:
    """Every paired difference: comparison × focal strategy × metric (and critical mFDE@50 by manoeuvre)."""
    rows = []
    for comp in comparisons(fams):
        for strategy in STRATEGIES:
            for metric in SCENE_METRICS:
                d = paired(results, fams, comp, strategy, metric)
                rows.append({"comparison": comp.name, "airport": comp.airport, "focal": strategy, "metric": metric,
                             "manoeuvre": None, **d.__dict__})
        for cls in MANOEUVRES:
            try:
                d = paired(results, fams, comp, "critical", "xy_2d/fde@50", cls)
            except ValueError:  # no scene of this class
                continue
            rows.append({"comparison": comp.name, "airport": comp.airport, "focal": "critical", "metric": "xy_2d/fde@50",
                         "manoeuvre": cls, **d.__dict__})
    return rows


def paired_table(rows: Sequence[Dict]) -> List[str]:
    metrics = ("xy_2d/fde@50", "xy_2d/ade@50", "xy_2d/fde@20", "xy_2d/ade@20")
    out = ["| comparison | airport | focal | " + " | ".join(f"Δ {SHORT[m]} (m) [95 %]" for m in metrics) + " | seeds | scenes |",
           "|---" * (len(metrics) + 5) + "|"]
    index = {(r["comparison"], r["airport"], r["focal"], r["metric"]): r for r in rows if r["manoeuvre"] is None}
    for comp, airport, focal in dict.fromkeys((r["comparison"], r["airport"], r["focal"]) for r in rows if r["manoeuvre"] is None):
        cells = [index[(comp, airport, focal, m)] for m in metrics]
        out.append(f"| {comp} | {airport} | {focal} | " + " | ".join(_diff(_as_difference(c)) for c in cells)
                   + f" | {cells[0]['seeds']} | {cells[0]['scenes']} |")
    return out


def paired_manoeuvre_table(rows: Sequence[Dict]) -> List[str]:
    out = ["| comparison | airport | " + " | ".join(MANOEUVRES) + " |", "|---" * (len(MANOEUVRES) + 2) + "|"]
    index = {(r["comparison"], r["airport"], r["manoeuvre"]): r for r in rows if r["manoeuvre"]}
    for comp, airport in dict.fromkeys((r["comparison"], r["airport"]) for r in rows if r["manoeuvre"]):
        cells = [index.get((comp, airport, c)) for c in MANOEUVRES]
        out.append(f"| {comp} | {airport} | " + " | ".join("–" if c is None else f"{_diff(_as_difference(c))} (n {c['scenes']})"
                                                          for c in cells) + " |")
    return out


def _as_difference(row: Dict) -> PairedDifference:
    """A paired-difference row read back."""
    return PairedDifference(row["mean"], row["low"], row["high"], row["seeds"], row["scenes"])


def sampler_table(results: Dict, fams: Dict[Tuple[str, str], Family]) -> List[str]:
    """Per airport and sampler: context size, future coverage and training throughput."""
    out = ["| airport | sampler | segments / scene | agents / scene | future covered @20 s | @50 s | train samples/s |",
           "|---|---|---|---|---|---|---|"]
    coverage = results.get("coverage", {})
    for scope in sorted({s for s, _ in fams if s != "MULTI"}):
        for cell in ("prs", "radius", "topk"):
            fam = fams.get((scope, cell))
            if not fam:
                continue
            sizes = [r["predictors"]["descent"]["scenes"][scope]["critical"] for r in fam.values()]
            rates = sorted(r["status"].get("train_samples_per_s") or 0.0 for r in fam.values())
            cov = coverage.get(scope, {}).get(cell, {})
            c20, c50 = (f"{cov[k]:.3f}" if k in cov else "–" for k in ("coverage@20", "coverage@50"))
            out.append(f"| {scope} | {CELL_LABELS[cell]} | {sizes[0]['segments_mean']:.1f} | {sizes[0]['agents_mean']:.1f} | "
                       f"{c20} | {c50} | {rates[len(rates) // 2]:.1f} |")
    return out


def multi_table(fams: Dict[Tuple[str, str], Family], strategy: str) -> List[str]:
    """mFDE@50 per airport (columns) of the joint, single-airport and leave-one-out models."""
    out = ["| model | " + " | ".join(MULTI_AIRPORTS) + " |", "|---" * (len(MULTI_AIRPORTS) + 1) + "|"]
    rows = [("joint (all four)", lambda a: fams.get(("MULTI", "joint"))),
            ("single airport", lambda a: fams.get(("MULTI", f"single-{a.lower()}"))),
            ("left out (trained on the other three)",
             lambda a: fams.get(("MULTI", f"loo-{a.lower()}")) if a in MULTI_HELD_OUT else None)]
    for label, pick in rows:
        out.append(f"| {label} | " + " | ".join(
            _fmt(cell_stat(pick(a), "descent", a, strategy, "xy_2d/fde@50") if pick(a) else None, "xy_2d/fde@50")
            for a in MULTI_AIRPORTS) + " |")
    base = fams.get(("MULTI", "baselines"))
    if base:
        for name, label in BASELINE_LABELS.items():
            out.append(f"| {label} | " + " | ".join(_fmt(cell_stat(base, name, a, strategy, "xy_2d/fde@50"), "xy_2d/fde@50")
                                                   for a in MULTI_AIRPORTS) + " |")
    return out


def runs_table(results: Dict) -> List[str]:
    out = ["| run | epochs | ended | best epoch | final lr | train samples/s | training time (s) |",
           "|---|---|---|---|---|---|---|"]
    for run_id, run in sorted(results["runs"].items()):
        st = run["status"]
        if "epochs" not in st:
            continue
        out.append(f"| {run_id} | {st['epochs']} / {run['epochs_planned']} | {st['ended']} | {st.get('best_epoch', '–')} | "
                   f"{st.get('final_lr', float('nan')):.0e} | {st.get('train_samples_per_s') or '–'} | "
                   f"{st.get('train_seconds', '–')} |")
    return out


def render_markdown(results: Dict) -> str:
    """Every experiments table, as markdown (deterministic for a given results dict)."""
    fams = families(results)
    rows = paired_rows(results, fams)
    out: List[str] = []
    scopes = sorted({s for s, _ in fams if s != "MULTI"})
    for scope in scopes:
        for strategy in STRATEGIES:
            out += [f"**{scope}, {strategy} focal agents** (mean ± std over training seeds; test split):", ""]
            out += cell_table(fams, scope, scope, strategy) + [""]
        out += [f"**{scope}, critical focal agents, mFDE@50 (m) by manoeuvre** (scenes in brackets):", ""]
        out += manoeuvre_table(fams, scope, scope) + [""]
    if rows:
        out += ["**Paired differences** (A − B on the same test scenes and seeds; negative: A is better; 95 % bootstrap "
                "interval over seeds and scenes; * the interval excludes 0):", ""] + paired_table(rows) + [""]
        out += ["**Paired differences of critical mFDE@50 by manoeuvre** (m, 95 % interval, scenes):", ""]
        out += paired_manoeuvre_table(rows) + [""]
    if scopes:
        out += ["**Context samplers**: context size on the critical test scenes, share of focal agents whose true "
                "position lies within 25 m of a context segment, training throughput (median over seeds):", ""]
        out += sampler_table(results, fams) + [""]
    if any(s == "MULTI" for s, _ in fams):
        for strategy in STRATEGIES:
            out += [f"**Multi-airport training, {strategy} focal agents, mFDE@50 (m)** (mean ± std over seeds):", ""]
            out += multi_table(fams, strategy) + [""]
    out += ["**How every run ended**:", ""] + runs_table(results)
    return "\n".join(out) + "\n"


def summary(results: Dict) -> Dict:
    """The report's numbers as JSON: the paired differences (the cells are in the results file itself)."""
    return {"paired": paired_rows(results, families(results))}


def paired_png(results: Dict, out: Path, strategy: str = "critical", metric: str = "xy_2d/fde@50") -> Path:
    """One PNG: every paired difference of ``metric`` on ``strategy`` focal agents with its 95 % interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in paired_rows(results, families(results))
            if r["focal"] == strategy and r["metric"] == metric and r["manoeuvre"] is None]
    fig, ax = plt.subplots(figsize=(7.5, 0.45 * len(rows) + 1.2))
    for i, r in enumerate(rows):
        colour = "tab:green" if r["high"] < 0 else "tab:red" if r["low"] > 0 else "tab:gray"
        ax.errorbar(r["mean"], i, xerr=[[r["mean"] - r["low"]], [r["high"] - r["mean"]]], fmt="o", color=colour, capsize=3)
    ax.axvline(0.0, color="black", lw=0.8)
    ax.set_yticks(range(len(rows)), [f"{r['comparison']} ({r['airport']})" for r in rows])
    ax.invert_yaxis()
    ax.set_xlabel(f"Δ {SHORT.get(metric, metric)} (m), {strategy} focal agents; 95 % bootstrap interval")
    ax.set_title("Paired differences (simulated traffic)")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def curves_png(results: Dict, out: Path) -> Path:
    """Validation loss per epoch of every trained run, one panel per scope (where the lr stepped down is marked)."""
    from descent_pyg.viz.learning_curves import runs_curves_png

    panels: Dict[str, Dict[str, List[Dict]]] = {}
    for run_id, run in sorted(results["runs"].items()):
        if run["status"].get("curve"):
            panels.setdefault(run["spec"]["scope"], {})[run_id] = run["status"]["curve"]
    return runs_curves_png(panels, out)
