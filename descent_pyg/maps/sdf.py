"""Distance raster to the segment centrelines (looked up, differentiably, by
:func:`descent_pyg.losses.sdf.raster_lookup`).


Built with ``scipy.ndimage.distance_transform_edt``: dense centreline samples (1 m apart) are
rasterised into cells, each marked cell remembers one exact sample, the transform finds every cell's
nearest marked cell, and the value is the distance from the cell's point to that cell's sample.
Cells within ``BAND_CELLS`` cells of the centreline are then replaced by the exact distance to the
nearest sample (cKDTree), so the raster is within half the sample spacing there; further out the
error stays below about half a cell diagonal (≈ 3.5 m at 5 m cells).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.spatial import cKDTree

BAND_CELLS = 2.0  # cells nearer the centreline than this get the exact distance to the samples


@dataclass
class SDFRaster:
    """Unsigned distance (m) to the nearest segment centreline on a regular grid.

    Attributes:
        grid: ``[H, W]`` float32; cell ``[i, j]`` holds the value at ``origin + (i, j) * resolution``
            (i along x = north, j along y = east).
        origin: ``[2]`` world position (m) of cell ``[0, 0]``.
        resolution: cell size (m).
    """

    grid: np.ndarray
    origin: np.ndarray
    resolution: float


def build_sdf(samples: np.ndarray, bounds: np.ndarray, margin_m: float, resolution: float) -> SDFRaster:
    """Raster over ``bounds`` (``[2, 2]`` min/max corner, m) grown by ``margin_m``.

    Args:
        samples: ``[S, 2]`` dense centreline points (m).
        bounds: ``[2, 2]`` (min corner, max corner).
        margin_m: margin added on every side.
        resolution: cell size (m).
    """
    origin = np.floor((bounds[0] - margin_m) / resolution) * resolution
    shape = (np.ceil((bounds[1] + margin_m - origin) / resolution).astype(np.int64) + 1)
    h, w = int(shape[0]), int(shape[1])
    cell = np.rint((samples - origin) / resolution).astype(np.int64)
    inside = (cell[:, 0] >= 0) & (cell[:, 0] < h) & (cell[:, 1] >= 0) & (cell[:, 1] < w)
    cell, pts = cell[inside], samples[inside]
    if len(cell) == 0:
        raise ValueError("no centreline sample lies inside the SDF raster")
    owner = np.full(h * w, -1, dtype=np.int32)
    owner[cell[:, 0] * w + cell[:, 1]] = np.arange(len(pts), dtype=np.int32)
    _, (ii, jj) = distance_transform_edt((owner < 0).reshape(h, w), return_indices=True)
    nearest = owner[ii * w + jj]  # [H, W] index of the nearest marked cell's sample
    rel = ((pts - origin) / resolution).astype(np.float32)  # sample positions in cell units
    di = rel[nearest, 0] - np.arange(h, dtype=np.float32)[:, None]
    dj = rel[nearest, 1] - np.arange(w, dtype=np.float32)[None, :]
    grid = np.sqrt(di * di + dj * dj) * np.float32(resolution)
    band = np.nonzero(grid < BAND_CELLS * resolution)
    cells = origin + resolution * np.stack(band, -1)
    exact, _ = cKDTree(samples).query(cells, distance_upper_bound=2 * BAND_CELLS * resolution)
    grid[band] = np.minimum(grid[band], exact.astype(np.float32))
    return SDFRaster(grid, origin.astype(np.float64), float(resolution))
