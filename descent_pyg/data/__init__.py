"""Amelia-10 data: CSV reader, scene index, splits, criticality, focal agents, Amelia export.

Modules are imported on demand (``from descent_pyg.data.scene_index import SceneIndex``).
"""
