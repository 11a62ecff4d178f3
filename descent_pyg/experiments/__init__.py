"""Seeded, equal-epoch experiments on simulated traffic: the grid, the runs, the paired report."""
