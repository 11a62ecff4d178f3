"""Writing a matplotlib figure to a PNG (one place for layout, folder creation and closing)."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def save_figure(fig: Any, path: Path, dpi: int) -> Path:
    """Tight layout, create the parent folder, write ``path`` at ``dpi``, close the figure; returns ``path``."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
