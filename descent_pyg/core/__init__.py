"""Core layer: errors, configuration, geodesy, geometry, schema keys, airport registry.

Everything else in the package may import from here; this layer imports nothing from the package.
"""
