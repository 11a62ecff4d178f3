"""Map-compliance term: distance of predicted points to the airfield, looked up in per-airport rasters."""

from __future__ import annotations

from typing import Any, Callable, NamedTuple, Optional, Sequence, Tuple, Union

import torch

from descent_pyg.core.geometry_t import bilinear_lookup, to_world_t


class Raster(NamedTuple):
    """A distance raster of one airport (as built by ``descent_pyg.maps``).

    Attributes:
        grid: ``[H, W]`` distance (m) from each cell centre to the nearest segment; cell ``[i, j]`` lies at
            ``origin + (i, j) * resolution`` (i along x = north).
        origin: ``[2]`` world coordinates (m, internal frame) of cell ``[0, 0]``.
        resolution: cell size (m).
    """

    grid: torch.Tensor
    origin: torch.Tensor
    resolution: float


# (xy_world [B, P, 2], airport_idx [B] long) -> (distance [B, P] m, has_raster [B] bool)
SdfLookup = Callable[[torch.Tensor, torch.Tensor], Tuple[torch.Tensor, torch.Tensor]]


def _as_raster(r: Any) -> Raster:
    """A ``(grid, origin, resolution)`` tuple or any object with those attributes (e.g. the maps layer's
    ``SDFRaster``) as float32 tensors (a float64 raster would be converted, i.e. copied, on every lookup)."""
    grid, origin, resolution = (r.grid, r.origin, r.resolution) if hasattr(r, "grid") else r
    return Raster(torch.as_tensor(grid, dtype=torch.float32), torch.as_tensor(origin, dtype=torch.float32), float(resolution))


def raster_lookup(raster: Any, xy: torch.Tensor) -> torch.Tensor:
    """Bilinear, differentiable distance of one raster at world points (clamped to the raster border).

    Args:
        raster: a :class:`Raster`, a ``(grid, origin, resolution)`` tuple or an object with those attributes
            (``maps.sdf.SDFRaster``); the grid is used in ``xy``'s dtype and device.
        xy: query points (m, internal frame).

    Shapes:
        xy ``[..., 2]`` -> ``[...]``.
    """
    grid, origin, resolution = (raster.grid, raster.origin, raster.resolution) if hasattr(raster, "grid") else raster
    grid = torch.as_tensor(grid, device=xy.device, dtype=xy.dtype)
    origin = torch.as_tensor(origin, device=xy.device, dtype=xy.dtype)
    return bilinear_lookup(grid, origin, float(resolution), xy)


class RasterSet:
    """Distance lookup over several airports' rasters, indexed by airport index (``None`` = no raster).

    Args:
        rasters: one entry per airport index: a :class:`Raster`, a ``(grid, origin, resolution)`` tuple,
            an object with ``grid``/``origin``/``resolution`` attributes (``maps.sdf.SDFRaster``), or ``None``.

    Shapes:
        ``__call__(xy [B, P, 2], airport_idx [B])`` -> ``(distance [B, P], has_raster [B])``; rows without a
        raster are 0. Gradients flow to ``xy``.
    """

    def __init__(self, rasters: Sequence[Any]) -> None:
        self.rasters = [None if r is None else _as_raster(r) for r in rasters]

    def to(self, device: torch.device) -> "RasterSet":
        """Move every raster to ``device`` once (lookups otherwise copy them per call)."""
        self.rasters = [None if r is None else Raster(r.grid.to(device), r.origin.to(device), r.resolution) for r in self.rasters]
        return self

    def __len__(self) -> int:
        return len(self.rasters)

    def __call__(self, xy: torch.Tensor, airport_idx: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        if bool(((airport_idx < 0) | (airport_idx >= len(self.rasters))).any()):
            raise ValueError(f"airport index out of range 0..{len(self.rasters) - 1}: {airport_idx.tolist()}")
        dist = xy.new_zeros(xy.shape[:-1])
        has = torch.zeros(xy.shape[0], dtype=torch.bool, device=xy.device)
        for a in torch.unique(airport_idx).tolist():
            raster = self.rasters[a]
            if raster is None:
                continue
            rows = torch.nonzero(airport_idx == a).view(-1)
            grid = raster.grid.to(xy)
            dist[rows] = bilinear_lookup(grid, raster.origin.to(xy), raster.resolution, xy[rows])
            has[rows] = True
        return dist, has


SdfSource = Union[SdfLookup, RasterSet, Sequence[Optional[Union[Raster, tuple]]]]


def as_lookup(sdf: SdfSource) -> SdfLookup:
    """Accept a lookup callable, a :class:`RasterSet` or a sequence of rasters (made into a ``RasterSet``)."""
    return sdf if callable(sdf) else RasterSet(sdf)


def sdf_penalty(
    loc_xy: torch.Tensor,
    focal_pos: torch.Tensor,
    focal_yaw: torch.Tensor,
    lookup: SdfLookup,
    airport_idx: torch.Tensor,
    free_m: float,
) -> Tuple[torch.Tensor, torch.Tensor]:
    """Mean over time of ``relu(distance - free_m)`` for every predicted mode.

    Predictions are moved from the focal frame to the world frame before the lookup.

    Shapes:
        loc_xy ``[B, k, F, 2]`` (m, focal frame), focal_pos ``[B, 2]``, focal_yaw ``[B]``,
        airport_idx ``[B]`` -> ``(penalty [B, k] m, has_raster [B] bool)``.
    """
    b, k, f, _ = loc_xy.shape
    world = to_world_t(loc_xy.reshape(b, k * f, 2), focal_pos, focal_yaw)  # [B, k*F, 2]
    dist, has = lookup(world, airport_idx)
    excess = torch.relu(dist - free_m).view(b, k, f)
    return excess.mean(-1), has
