"""The generated tables of README.md and RESULTS.md equal what the generator prints from docs/results/*.json."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from descent_pyg.core.errors import DescentInputError
from descent_pyg.reports.results_doc import BLOCK_RE, REGISTRY, Block, fill_text, render_files, render_headline

REPO = Path(__file__).resolve().parents[1]
RESULTS_DIR = REPO / "docs" / "results"
DOCUMENTS = (REPO / "README.md", REPO / "RESULTS.md")


def run_tool(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    proc = subprocess.Popen([sys.executable, str(REPO / "tools" / "render_results.py"), *args], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def test_committed_blocks_equal_the_generator() -> None:
    stale, messages = render_files(DOCUMENTS, RESULTS_DIR, write=False)
    assert not stale, f"run `python tools/render_results.py`: {stale}\n" + "\n".join(messages)


def test_every_block_is_registered_and_the_headline_is_in_both_documents() -> None:
    names = {path.name: [m.group("name") for m in BLOCK_RE.finditer(path.read_text())] for path in DOCUMENTS}
    assert "headline" in names["README.md"] and "headline" in names["RESULTS.md"]
    assert {"quickstart_runs", "experiments"} <= set(names["RESULTS.md"])
    assert set(sum(names.values(), [])) <= set(REGISTRY)


def test_the_headline_names_every_run_and_its_provenance() -> None:
    results = json.loads((RESULTS_DIR / "headline.json").read_text())
    table = render_headline(results)
    assert [run["label"] for run in results["runs"]] == ["KMDW", "KMDW, other traffic (`--seed 7`)", "KSFO", "KBOS"]
    for run in results["runs"]:
        assert run["label"] in table and run["commit"] and run["date"] and run["command"].startswith("descent ")
        assert set(run["predictors"]) == {"DESCENT", "constant velocity", "map following"}
    kmdw = results["runs"][0]["predictors"]
    assert f"| KMDW | {kmdw['DESCENT']['critical_mfde50']:.0f} / " in table
    assert "simulated" in results["caveat"].lower()


def test_check_fails_on_a_stale_block_and_a_rerun_restores_it(tmp_path: Path) -> None:
    copy = tmp_path / "README.md"
    shutil.copy(REPO / "README.md", copy)
    committed = copy.read_text()
    first_row = next(line for line in committed.splitlines() if line.startswith("| KMDW |"))
    copy.write_text(committed.replace(first_row, first_row.replace("| KMDW |", "| KMDW (edited) |")))
    check = run_tool("--check", str(copy), "--results-dir", str(RESULTS_DIR), cwd=tmp_path)
    assert check.returncode == 1, check.stdout + check.stderr
    assert "differ" in check.stderr
    write = run_tool(str(copy), "--results-dir", str(RESULTS_DIR), cwd=tmp_path)
    assert write.returncode == 0, write.stdout + write.stderr
    assert copy.read_text() == committed
    assert run_tool("--check", str(copy), "--results-dir", str(RESULTS_DIR), cwd=tmp_path).returncode == 0


def test_a_block_whose_json_does_not_exist_yet_is_left_as_committed(tmp_path: Path) -> None:
    text = "intro\n<!-- BEGIN GENERATED: experiments -->\nkept\n<!-- END GENERATED: experiments -->\n"
    new, messages = fill_text(text, tmp_path, "doc.md")
    assert new == text
    assert len(messages) == 1 and "experiments.json does not exist yet" in messages[0]


def test_a_registered_block_is_filled_from_its_json(tmp_path: Path) -> None:
    (tmp_path / "tiny.json").write_text(json.dumps({"rows": [1, 2]}))
    registry = {"tiny": Block("tiny.json", lambda r: "\n".join(f"| {v} |" for v in r["rows"]))}
    text = "a\n<!-- BEGIN GENERATED: tiny -->\nold\n<!-- END GENERATED: tiny -->\nb\n"
    new, _ = fill_text(text, tmp_path, "doc.md", registry)
    assert new == "a\n<!-- BEGIN GENERATED: tiny -->\n| 1 |\n| 2 |\n<!-- END GENERATED: tiny -->\nb\n"


@pytest.mark.parametrize("text, message", [
    ("<!-- BEGIN GENERATED: nosuch -->\n<!-- END GENERATED: nosuch -->\n", "no renderer"),
    ("x\n<!-- BEGIN GENERATED: headline -->\nrow\n", "no END marker"),
    ("x\n<!-- END GENERATED: headline -->\n", "unmatched"),
])
def test_bad_markers_are_errors_naming_the_file(text: str, message: str) -> None:
    with pytest.raises(DescentInputError, match=message) as info:
        fill_text(text, RESULTS_DIR, "doc.md")
    assert "doc.md" in str(info.value)


def test_broken_json_names_the_file_and_row(tmp_path: Path) -> None:
    (tmp_path / "headline.json").write_text('{"runs": [\n  oops]}')
    with pytest.raises(DescentInputError, match=r"headline\.json.*row 2"):
        fill_text("<!-- BEGIN GENERATED: headline -->\n<!-- END GENERATED: headline -->\n", tmp_path, "doc.md")
