"""Every subprocess a test or tool starts and waits for has a time limit (a hung child fails, not freezes, CI)."""

import ast
from pathlib import Path
from typing import List

ROOT = Path(__file__).resolve().parents[1]
WAITING_CALLS = {"run", "call", "check_call", "check_output"}


def calls_without_timeout(path: Path) -> List[str]:
    """``file:line`` of each ``subprocess.run/call/check_call/check_output`` call without ``timeout=``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in WAITING_CALLS
                and isinstance(node.func.value, ast.Name) and node.func.value.id == "subprocess"
                and not any(k.arg == "timeout" for k in node.keywords)):
            out.append(f"{path.name}:{node.lineno}")
    return out


def test_the_scan_finds_a_call_without_timeout(tmp_path: Path) -> None:
    path = tmp_path / "probe.py"
    path.write_text("import subprocess\nsubprocess.run(['true'])\nsubprocess.run(['true'], timeout=5)\n")
    assert calls_without_timeout(path) == ["probe.py:2"]


def test_every_waiting_subprocess_call_has_a_timeout() -> None:
    files = sorted((ROOT / "tests").glob("*.py"))
    assert len(files) > 40
    missing = [hit for path in files for hit in calls_without_timeout(path)]
    assert not missing, missing
