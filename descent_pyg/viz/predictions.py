"""Pictures of predictions: map context, ground truth and the k modes with their confidence (paper style)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, List

import numpy as np

from descent_pyg.core.geometry import to_world

CONTEXT_M = 400.0  # map segments drawn within this distance of the focal agent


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

    Shapes:
        loc ``[N, k, F, 3]`` (focal frame), probs ``[N, k]``, gt ``[N, F, 3]``, mask ``[N, F]``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    from descent_pyg.maps.airfield import load_airfield

    arr = {k: np.concatenate(v) for k, v in collect.arrays.items() if v}
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fields, paths = {}, []
    for i in range(min(num, len(arr.get("loc", [])))):
        icao = collect.meta["airport"][i]
        af = fields.setdefault(icao, load_airfield(icao, data_root=Path(data_root)))
        pos, yaw = arr["focal_pos"][i].astype(np.float64), float(arr["focal_yaw"][i])
        pts = af.segments.points
        near = np.linalg.norm(pts - pos, axis=-1).min(-1) < CONTEXT_M
        fig, ax = plt.subplots(figsize=(6, 6))
        ax.add_collection(LineCollection(pts[near][..., ::-1], colors="0.7", linewidths=0.8))
        gt = to_world(arr["gt"][i, :, :2].astype(np.float64)[arr["mask"][i].astype(bool)], pos, yaw)
        hist = to_world(arr["hist"][i].astype(np.float64)[arr["hist_mask"][i].astype(bool)], pos, yaw)
        ax.plot(hist[:, 1], hist[:, 0], "--", color="0.3", linewidth=2.0, label=f"history ({arr['hist'].shape[1]} steps)",
                zorder=5)
        ax.plot(gt[:, 1], gt[:, 0], "k-", linewidth=2.5, label="ground truth", zorder=5)
        for m in np.argsort(-arr["probs"][i]):
            w = to_world(arr["loc"][i, m, :, :2].astype(np.float64), pos, yaw)
            ax.plot(w[:, 1], w[:, 0], linewidth=1.5, label=f"mode {m}: {arr['probs'][i, m]:.2f}", zorder=4)
        ax.plot(pos[1], pos[0], "ko", markersize=6, zorder=6)
        ax.set_xlim(pos[1] - CONTEXT_M, pos[1] + CONTEXT_M)
        ax.set_ylim(pos[0] - CONTEXT_M, pos[0] + CONTEXT_M)
        ax.set_aspect("equal")
        ax.set_xlabel("y east (m)")
        ax.set_ylabel("x north (m)")
        ax.set_title(f"{icao} {collect.meta['file'][i]} frame {collect.meta['frame'][i]} "
                     f"agent {collect.meta['agent_id'][i]}", fontsize=8)
        ax.legend(fontsize=7)
        path = out_dir / f"pred_{i:03d}_{icao}_{collect.meta['agent_id'][i]}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
