"""Generated tables in README.md and RESULTS.md, filled from the JSON files under ``docs/results/``.

A generated block is the text between two marker lines::

    <!-- BEGIN GENERATED: headline -->
    ...
    <!-- END GENERATED: headline -->

:data:`REGISTRY` maps each block name to the JSON file it reads and the function that turns that JSON into
markdown. :func:`fill_text` replaces every block's body with what its function prints; a block whose JSON
file does not exist yet is left as committed, with a message. ``tools/render_results.py`` is the command
(``--check`` compares instead of writing).
"""

from __future__ import annotations

import importlib
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

from descent_pyg.core.errors import DescentInputError

Renderer = Callable[[dict], str]

BLOCK_RE = re.compile(r"^<!-- BEGIN GENERATED: (?P<name>[\w-]+) -->\n(?P<body>.*?)^<!-- END GENERATED: (?P=name) -->$",
                      re.MULTILINE | re.DOTALL)
MARKER_RE = re.compile(r"^<!-- (BEGIN|END) GENERATED: ([\w-]+) -->$", re.MULTILINE)

# Headline columns: (label, metric key in a predictor's figures, kind).
HEADLINE_COLUMNS = (("critical mFDE@50", "critical_mfde50", "m"), ("random mFDE@50", "random_mfde50", "m"),
                    ("turning mFDE@50", "turning_mfde50", "m"), ("turning lateral hit", "turning_lateral_hit", "rate"),
                    ("branch hit (critical)", "branch_hit", "rate"))
PREDICTORS = ("DESCENT", "constant velocity", "map following")
DETAIL_COLUMNS = (("critical", "critical_mfde50", "m1"), ("random", "random_mfde50", "m1"),
                  ("turning", "turning_mfde50", "m1"), ("turning lateral hit", "turning_lateral_hit", "rate3"),
                  ("straight", "straight_mfde50", "m1"), ("starting", "starting_mfde50", "m1"),
                  ("off-map", "off_map", "pct"), ("branch hit", "branch_hit", "rate3"))


def _number(value: Optional[float], kind: str) -> str:
    if value is None:
        return "–"
    if kind == "m":
        return f"{value:.0f}"
    if kind == "m1":
        return f"{value:.1f}"
    if kind == "pct":
        return f"{100 * value:.1f} %"
    return f"{value:.3f}" if kind == "rate3" else f"{value:.2f}"


def render_headline(results: dict) -> str:
    """One row per quickstart run; each cell DESCENT / constant velocity / map following (rounded)."""
    lines = ["| quickstart (simulated traffic) | " + " | ".join(label for label, _, _ in HEADLINE_COLUMNS) + " |",
             "|---|" + "---|" * len(HEADLINE_COLUMNS)]
    for run in results["runs"]:
        cells = [" / ".join(_number(run["predictors"][p].get(key), kind) for p in PREDICTORS)
                 for _, key, kind in HEADLINE_COLUMNS]
        lines.append(f"| {run['label']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def render_quickstart_runs(results: dict) -> str:
    """Every quickstart run of ``headline.json`` in full: its command and provenance, then one row per predictor."""
    out: List[str] = []
    for run in results["runs"]:
        out += [f"**{run['label']}**: `{run['command']}`; config `{run['config']}`; {run['epochs']} epochs in the "
                f"training budget, {run['wall']} end to end; DESCENT figures from commit `{run['commit']}`, "
                f"{run['date']}; baselines from commit `{results['baselines']['commit']}`, "
                f"{results['baselines']['date']}. Test split: {run['critical_scenes']} critical scenes, "
                f"{run['turning_scenes']} of them turning.", "",
                "| predictor | " + " | ".join(label for label, _, _ in DETAIL_COLUMNS) + " |",
                "|---|" + "---|" * len(DETAIL_COLUMNS)]
        for name in PREDICTORS:
            figures = run["predictors"][name]
            out.append(f"| {name} | " + " | ".join(_number(figures.get(key), kind) for _, key, kind in DETAIL_COLUMNS)
                       + " |")
        out.append("")
    return "\n".join(out)


def lazy(module: str, function: str) -> Renderer:
    """A renderer imported only when its block is rendered (for modules that may not exist yet)."""

    def render(results: dict) -> str:
        return getattr(importlib.import_module(module), function)(results)

    return render


@dataclass(frozen=True)
class Block:
    """A registered block: the JSON file under the results folder and its renderer."""

    source: str
    render: Renderer


REGISTRY: Dict[str, Block] = {
    "headline": Block("headline.json", render_headline),
    "quickstart_runs": Block("headline.json", render_quickstart_runs),
    "experiments": Block("experiments.json", lazy("descent_pyg.experiments.report", "render_markdown")),
}


def render_block(name: str, results_dir: Path, registry: Mapping[str, Block] = REGISTRY) -> Tuple[Optional[str], str]:
    """``(markdown, message)`` of one block; markdown is ``None`` when its JSON file does not exist yet."""
    if name not in registry:
        raise DescentInputError(f"generated block {name!r} has no renderer (known: {', '.join(sorted(registry))})",
                                field=name)
    path = Path(results_dir) / registry[name].source
    if not path.is_file():
        return None, f"block {name!r}: {path} does not exist yet, block left as committed"
    try:
        results = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise DescentInputError(f"not valid JSON ({exc.msg})", file=path, row=exc.lineno) from None
    text = registry[name].render(results)
    return (text if text.endswith("\n") or not text else text + "\n"), f"block {name!r}: rendered from {path}"


def _check_markers(text: str, source: str) -> None:
    """Every BEGIN marker has its END marker, and no block is nested in another."""
    open_name = None
    for match in MARKER_RE.finditer(text):
        kind, name = match.groups()
        row = text.count("\n", 0, match.start()) + 1
        if kind == "BEGIN" and open_name is None:
            open_name = name
        elif kind == "END" and name == open_name:
            open_name = None
        else:
            raise DescentInputError(f"unmatched generated-block marker {kind} {name!r}", file=source, row=row)
    if open_name is not None:
        raise DescentInputError(f"generated block {open_name!r} has no END marker", file=source)


def fill_text(text: str, results_dir: Path, source: str = "<text>",
              registry: Mapping[str, Block] = REGISTRY) -> Tuple[str, List[str]]:
    """``text`` with every generated block's body replaced by its renderer's output, and one message per block."""
    _check_markers(text, source)
    messages: List[str] = []

    def replace(match: re.Match) -> str:
        try:
            body, message = render_block(match.group("name"), results_dir, registry)
        except DescentInputError as exc:
            if exc.file is not None:
                raise
            raise DescentInputError(exc.message, file=source, row=text.count("\n", 0, match.start()) + 1,
                                    field=exc.field) from None
        messages.append(f"{source}: {message}")
        body = match.group("body") if body is None else body
        name = match.group("name")
        return f"<!-- BEGIN GENERATED: {name} -->\n{body}<!-- END GENERATED: {name} -->"

    return BLOCK_RE.sub(replace, text), messages


def render_files(paths: Sequence[Union[str, Path]], results_dir: Path, write: bool,
                 registry: Mapping[str, Block] = REGISTRY) -> Tuple[List[str], List[str]]:
    """Fill the blocks of each file. Returns ``(files whose blocks differ from the generator, messages)``;
    with ``write`` those files are rewritten."""
    stale, messages = [], []
    for path in map(Path, paths):
        if not path.is_file():
            raise DescentInputError("file not found", file=path)
        text = path.read_text()
        new, notes = fill_text(text, results_dir, str(path), registry)
        messages += notes
        if new != text:
            stale.append(str(path))
            if write:
                path.write_text(new)
    return stale, messages
