"""descent-pyg: DESCENT airport surface movement prediction on PyTorch Geometric.

Importing the package has no side effects; subpackages are imported on demand.
"""

__version__ = "0.1.0"
