"""DESCENT losses (import only ``descent_pyg.core`` and torch): :func:`compute_losses` and SDF rasters."""

from descent_pyg.losses.descent_loss import best_mode, compute_losses
from descent_pyg.losses.sdf import Raster, RasterSet, SdfLookup, sdf_penalty

__all__ = ["compute_losses", "best_mode", "Raster", "RasterSet", "SdfLookup", "sdf_penalty"]
