"""Airfield maps: readers (shipped OSM, Amelia semantic_graph.pkl), repair, directed segment graph, SDF.

Main entry point: :func:`descent_pyg.maps.airfield.load_airfield`.
"""
