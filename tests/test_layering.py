"""Imports point one way: core -> maps -> sampling -> data -> training -> reports/cli, and no module imports itself
back through others (parsed with ast)."""

import ast
from pathlib import Path

import networkx as nx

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
    "experiments": {"core", "maps", "sampling", "data", "model", "losses", "metrics", "training", "baselines", "viz"},
    "cli": set(ALLOWED_ALL := {"core", "maps", "sampling", "data", "sim", "model", "losses", "metrics", "training",
                               "baselines", "viz", "reports", "reliability", "live", "experiments"}),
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


def module_names(root: Path) -> dict:
    """Dotted module name -> file, for every ``.py`` under the package directory ``root``."""
    out = {}
    for path in root.rglob("*.py"):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def import_graph(root: Path) -> nx.DiGraph:
    """Module -> imported module edges inside the package ``root``, from every import statement (module level
    and inside functions alike; ``from pkg import mod`` points at ``pkg.mod`` when that is a module)."""
    mods = module_names(root)
    graph = nx.DiGraph()
    for name, path in mods.items():
        graph.add_node(name)
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = name.split(".")[: len(name.split(".")) - node.level + (1 if is_pkg else 0)]
                    base = ".".join(anchor + ([node.module] if node.module else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
            else:
                continue
            graph.add_edges_from((name, t) for t in targets if t in mods and t != name)
    return graph


def import_cycles(root: Path) -> list:
    """The strongly connected sets of more than one module of :func:`import_graph`, each with one circle in it."""
    graph = import_graph(root)
    out = []
    for scc in nx.strongly_connected_components(graph):
        if len(scc) > 1:
            out.append((set(scc), nx.find_cycle(graph.subgraph(scc))))
    return out


def test_no_import_cycles():
    found = import_cycles(PKG)
    assert not found, "import circles:\n" + "\n".join(" -> ".join(u for u, _ in cycle) + f" -> {cycle[-1][1]}"
                                                      for _, cycle in found)


def test_cycle_finder_sees_function_level_and_package_imports(tmp_path):
    pkg = tmp_path / "pkgx"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "a.py").write_text("from pkgx.sub import b\n")
    (pkg / "sub" / "b.py").write_text("def f():\n    from pkgx.sub.a import g\n")
    (pkg / "c.py").write_text("from . import sub\n")
    cycles = import_cycles(pkg)
    assert [scc for scc, _ in cycles] == [{"pkgx.sub.a", "pkgx.sub.b"}]
