"""Imports point one way: core -> maps -> sampling -> data -> training -> reports/cli (parsed with ast)."""

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "descent_pyg"

# layer -> package-internal layers it may import
ALLOWED = {
    "core": set(),
    "model": {"core"},
    "losses": {"core"},
    "metrics": {"core"},
    "maps": {"core"},
    "sampling": {"core", "maps"},
    "sim": {"core", "maps"},
    "data": {"core", "maps", "sampling"},
    "baselines": {"core", "maps", "sampling"},
    "viz": {"core", "maps", "sampling", "data"},
    "training": {"core", "maps", "sampling", "data", "model", "losses", "metrics"},
    "live": {"core", "maps", "sampling", "data", "sim", "model", "losses", "metrics", "training", "baselines"},
    "reliability": {"core", "maps", "sampling", "data", "sim", "model", "losses", "metrics", "training", "live"},
    "reports": {"core", "maps", "sampling", "data", "sim", "model", "losses", "metrics", "training", "baselines", "viz"},
    "cli": set(ALLOWED_ALL := {"core", "maps", "sampling", "data", "sim", "model", "losses", "metrics", "training",
                               "baselines", "viz", "reports", "reliability", "live"}),
}


def _imports(path: Path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("descent_pyg."):
            yield node.module.split(".")[1]
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("descent_pyg."):
                    yield alias.name.split(".")[1]


def test_every_subpackage_has_a_layer_and_an_init():
    subpackages = {p.name for p in PKG.iterdir() if p.is_dir() and p.name not in ("assets", "__pycache__")}
    assert subpackages <= set(ALLOWED), subpackages - set(ALLOWED)
    missing = [name for name in subpackages if not (PKG / name / "__init__.py").is_file()]
    assert not missing, f"not regular packages (find_packages would skip them): {missing}"


def test_imports_point_one_way():
    bad = []
    for layer, allowed in ALLOWED.items():
        for path in (PKG / layer).glob("*.py"):
            for target in _imports(path):
                if target != layer and target not in allowed:
                    bad.append(f"{path.relative_to(PKG)} imports descent_pyg.{target}")
    assert not bad, "\n".join(bad)
