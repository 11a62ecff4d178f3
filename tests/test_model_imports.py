"""``descent_pyg.model`` and ``descent_pyg.losses`` import only ``descent_pyg.core`` from the package."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "descent_pyg"


@pytest.mark.parametrize("layer", ["model", "losses"])
def test_layer_imports_only_core(layer):
    offenders = []
    for path in sorted((PACKAGE / layer).glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                if name.startswith("descent_pyg.") and not name.startswith(("descent_pyg.core", f"descent_pyg.{layer}")):
                    offenders.append(f"{path.name}: {name}")
    assert list((PACKAGE / layer).glob("*.py")), layer
    assert not offenders, offenders
