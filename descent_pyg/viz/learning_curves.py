"""Learning curves of several training runs side by side (matplotlib imported lazily)."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Mapping


def runs_curves_png(panels: Mapping[str, Mapping[str, List[Dict]]], out: Path,
                    title: str = "validation loss (simulated traffic)") -> Path:
    """One panel per key of ``panels``; each panel plots ``val/loss`` per epoch of its named runs.

    ``panels[panel][run]`` is the run's list of epoch records (``log.jsonl`` rows). Epochs where the lr
    dropped are marked with a dot, so a reader sees where each schedule stepped down and stopped.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = max(len(panels), 1)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.6), squeeze=False)
    for ax, (name, runs) in zip(axes[0], panels.items()):
        for run, rows in runs.items():
            ep = [r["epoch"] for r in rows]
            (line,) = ax.plot(ep, [r["val/loss"] for r in rows], "-", label=run)
            drops = [i for i in range(1, len(rows)) if rows[i]["lr"] < rows[i - 1]["lr"]]
            ax.plot([ep[i] for i in drops], [rows[i]["val/loss"] for i in drops], "o", color=line.get_color(), ms=4)
        ax.set(xlabel="epoch", ylabel="val loss", title=name)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{title}; dots: lr dropped", fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
