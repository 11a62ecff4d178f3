"""The fuzzer's modules import one another in one direction: no circle, counting imports inside functions too."""

import ast
from pathlib import Path
from typing import Dict, List, Set

PKG = Path(__file__).resolve().parents[1] / "descent_pyg"


def _module_name(path: Path) -> str:
    parts = path.relative_to(PKG.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> Dict[str, Set[str]]:
    """``{module: package modules it imports}`` from every ``import`` statement (module level or not)."""
    modules = {_module_name(p): p for p in PKG.rglob("*.py")}
    graph: Dict[str, Set[str]] = {}
    for name, path in modules.items():
        targets: Set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("descent_pyg"):
                names = [f"{node.module}.{a.name}" for a in node.names]
                targets |= {n for n in names if n in modules} or {node.module}
            elif isinstance(node, ast.Import):
                targets |= {a.name for a in node.names if a.name in modules}
        graph[name] = {t for t in targets if t in modules and t != name}
    return graph


def cycles_through(graph: Dict[str, Set[str]], prefix: str) -> List[List[str]]:
    """Each circle of imports that passes through a module starting with ``prefix`` (found by depth-first search)."""
    found: List[List[str]] = []
    for start in sorted(m for m in graph if m.startswith(prefix)):
        stack = [(start, [start])]
        while stack:
            node, path = stack.pop()
            for nxt in sorted(graph[node]):
                if nxt == start:
                    found.append(path + [start])
                elif nxt not in path and nxt.startswith(prefix):
                    stack.append((nxt, path + [nxt]))
    return found


def test_the_cycle_finder_sees_a_circle():
    graph = {"p.a": {"p.b"}, "p.b": {"p.c"}, "p.c": {"p.a"}, "p.d": {"p.a"}}
    assert cycles_through(graph, "p.")[0] == ["p.a", "p.b", "p.c", "p.a"]
    assert cycles_through({"p.a": {"p.b"}, "p.b": set()}, "p.") == []


def test_reliability_modules_import_without_a_circle():
    graph = import_graph()
    assert {"descent_pyg.reliability.seeds", "descent_pyg.reliability.mutators"} <= set(graph)
    assert "descent_pyg.reliability.kinds" in graph["descent_pyg.reliability.mutators"]
    circles = cycles_through(graph, "descent_pyg.reliability")
    assert not circles, "\n".join(" -> ".join(c) for c in circles)
