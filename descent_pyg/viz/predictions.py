"""Pictures of predictions: map context, ground truth and the k modes with their confidence (paper style).

One PNG per sample (:func:`plot_predictions`) or one overview grid of chosen samples (:func:`plot_overview`);
both draw each panel with :func:`draw_prediction`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from descent_pyg.core.geometry import to_world
from descent_pyg.viz.figures import save_figure

CONTEXT_M = 400.0  # map segments drawn within this distance of the focal agent (one PNG per sample)
MARGIN_M = 60.0    # overview panels: map drawn this far around the history, ground truth and modes


def _arrays(collect: Any) -> Dict[str, np.ndarray]:
    return {k: np.concatenate(v) for k, v in collect.arrays.items() if v}


def draw_prediction(ax: Any, arr: Dict[str, np.ndarray], i: int, segments: Any, title: str,
                    context_m: Optional[float] = CONTEXT_M, fontsize: int = 7) -> None:
    """One panel in world coordinates: map segments, focal history, ground truth, the modes by probability.

    Args:
        ax: Matplotlib axes.
        arr: Concatenated :class:`descent_pyg.training.evaluate.Collected` arrays.
        i: Sample row.
        segments: The airfield's ``SegmentTable``.
        title: Panel title.
        context_m: Half-width of the view around the focal agent; None fits the view to the drawn tracks.
        fontsize: Legend and title size.

    Shapes:
        loc ``[N, k, F, 3]`` (focal frame), probs ``[N, k]``, gt ``[N, F, 3]``, mask ``[N, F]``, hist ``[N, H, 2]``.
    """
    from matplotlib.collections import LineCollection

    pos, yaw = arr["focal_pos"][i].astype(np.float64), float(arr["focal_yaw"][i])
    gt = to_world(arr["gt"][i, :, :2].astype(np.float64)[arr["mask"][i].astype(bool)], pos, yaw)
    hist = to_world(arr["hist"][i].astype(np.float64)[arr["hist_mask"][i].astype(bool)], pos, yaw)
    modes = to_world(arr["loc"][i, :, :, :2].astype(np.float64), pos[None], np.full(arr["loc"].shape[1], yaw))  # [k, F, 2]
    if context_m is None:
        span = np.concatenate([gt, hist, modes.reshape(-1, 2), pos[None]])
        centre, half = (span.min(0) + span.max(0)) / 2, float((span.max(0) - span.min(0)).max()) / 2 + MARGIN_M
    else:
        centre, half = pos, context_m
    pts = segments.points
    near = (np.abs(pts - centre).max(-1) < half).any(-1)
    ax.add_collection(LineCollection(pts[near][..., ::-1], colors="0.7", linewidths=0.8))
    ax.plot(hist[:, 1], hist[:, 0], "--", color="0.3", linewidth=2.0, label=f"history ({arr['hist'].shape[1]} steps)",
            zorder=5)
    ax.plot(gt[:, 1], gt[:, 0], "k-", linewidth=2.5, label="ground truth", zorder=5)
    for m in np.argsort(-arr["probs"][i]):
        ax.plot(modes[m, :, 1], modes[m, :, 0], linewidth=1.5, label=f"mode {m}: {arr['probs'][i, m]:.2f}", zorder=4)
    ax.plot(pos[1], pos[0], "ko", markersize=6, zorder=6)
    ax.set_xlim(centre[1] - half, centre[1] + half)
    ax.set_ylim(centre[0] - half, centre[0] + half)
    ax.set_aspect("equal")
    ax.set_xlabel("y east (m)", fontsize=fontsize)
    ax.set_ylabel("x north (m)", fontsize=fontsize)
    ax.set_title(title, fontsize=fontsize + 1)
    ax.legend(fontsize=fontsize)


def _sample_title(collect: Any, i: int) -> str:
    meta = collect.meta
    return f"{meta['airport'][i]} {meta['file'][i]} frame {meta['frame'][i]} agent {meta['agent_id'][i]}"


def plot_predictions(collect: Any, data_root: Path, out_dir: Path, num: int = 6) -> List[Path]:
    """One PNG per sample for the first ``num`` samples of ``collect``, in world coordinates.

    Args:
        collect: :class:`descent_pyg.training.evaluate.Collected` (arrays loc/probs/gt/mask/hist/hist_mask/
            focal_pos/focal_yaw, meta airport/file/frame/agent_id).
        data_root: Data root the airfields are loaded from (:func:`load_airfield`).
        out_dir: Output directory.
        num: Number of samples drawn.

    Returns:
        The written paths.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from descent_pyg.maps.airfield import load_airfield

    arr = _arrays(collect)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fields, paths = {}, []
    for i in range(min(num, len(arr.get("loc", [])))):
        icao = collect.meta["airport"][i]
        af = fields.setdefault(icao, load_airfield(icao, data_root=Path(data_root)))
        fig, ax = plt.subplots(figsize=(6, 6))
        draw_prediction(ax, arr, i, af.segments, _sample_title(collect, i))
        path = out_dir / f"pred_{i:03d}_{icao}_{collect.meta['agent_id'][i]}.png"
        paths.append(save_figure(fig, path, dpi=110))
    return paths


def plot_overview(collect: Any, data_root: Path, path: Path, rows: Sequence[int], ncols: int = 4) -> Optional[Path]:
    """One PNG grid of the samples ``rows`` of ``collect`` (views fitted to each scene's tracks).

    Args:
        collect: As for :func:`plot_predictions`.
        data_root: Data root the airfields are loaded from.
        path: Output PNG.
        rows: Sample rows to draw (e.g. twelve turning critical scenes).
        ncols: Panels per row.

    Returns:
        The written path, or None when ``rows`` is empty.
    """
    if not len(rows):
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from descent_pyg.maps.airfield import load_airfield

    arr = _arrays(collect)
    nrows = -(-len(rows) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 4.2 * nrows), squeeze=False)
    fields: Dict[str, Any] = {}
    for ax, i in zip(axes.flat, rows):
        icao = collect.meta["airport"][i]
        af = fields.setdefault(icao, load_airfield(icao, data_root=Path(data_root)))
        lateral = arr["gt"][i, int(np.flatnonzero(arr["mask"][i])[-1]), 1] if arr["mask"][i].any() else float("nan")
        draw_prediction(ax, arr, i, af.segments, f"{icao} agent {collect.meta['agent_id'][i]}, ends {lateral:+.0f} m aside",
                        context_m=None, fontsize=6)
    for ax in list(axes.flat)[len(rows):]:
        ax.axis("off")
    return save_figure(fig, path, dpi=90)
