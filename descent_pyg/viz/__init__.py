"""Pictures: scene subgraph inspection and prediction plots (matplotlib imported lazily)."""
