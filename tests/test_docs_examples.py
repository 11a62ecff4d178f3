"""Every ``descent ...`` example in README.md and docs/*.md parses with the real CLI, and reads what came before.

Commands are taken from the fenced code blocks of README.md and then docs/*.md (in name order), and from the
first cell of each row of README.md's command table (optional parts in ``[...]`` are unbracketed). Each is parsed
with the parser of ``descent_pyg.cli.main``: an unknown subcommand, flag or choice fails. Placeholders in
capitals (``ROOT``, ``RUN/best.pt``, ``ICAO``) pass where the parser takes a string.

The code-block commands are then walked in order, as a newcomer would run them: each records what it writes
(the quickstart its ``OUT/run/best.pt`` and ``OUT/data``, ``descent simulate`` its data root and track files,
``descent train`` its run folder), and a checkpoint, data root or input file an example reads must have been
written by an example before it, unless it is a placeholder or the user's own Amelia-10 download.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as dt
import io
import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import List, Optional, Set

import pytest

from descent_pyg.cli.main import build_parser

REPO = Path(__file__).resolve().parents[1]
FENCE_RE = re.compile(r"^```[^\n]*\n(.*?)^```", re.MULTILINE | re.DOTALL)
INLINE_RE = re.compile(r"^\| `(descent [^`]+)`", re.MULTILINE)
PLACEHOLDER_RE = re.compile(r"^[A-Z][A-Z0-9_]*$")
# The user's own Amelia-10 download, named in README "Training on the real Amelia-10 data".
EXTERNAL_ROOTS = {"/data/amelia"}
QUICKSTART_OUT = "out/quickstart"


@dataclass
class Example:
    source: str
    line: int
    argv: List[str]
    in_block: bool

    def where(self) -> str:
        return f"{self.source}:{self.line}: descent {' '.join(self.argv)}"


def documents() -> List[Path]:
    docs = sorted((REPO / "docs").glob("*.md"))
    return [REPO / "README.md", *docs]


def _commands(text: str) -> List[tuple]:
    """``(line offset, argv)`` of every ``descent`` command in a code block (continuations joined)."""
    out, joined, start = [], "", 0
    for offset, raw in enumerate(text.splitlines()):
        if not joined:
            start = offset
        line = raw.rstrip()
        if line.endswith("\\"):
            joined += line[:-1] + " "
            continue
        joined += line
        words = shlex.split(joined, comments=True)
        joined = ""
        part: List[str] = []
        for word in words + ["&&"]:
            if word in ("&&", "||", "|", ";"):
                if part and part[0] == "descent":
                    out.append((start, part[1:]))
                part = []
            else:
                part.append(word)
    return out


def examples() -> List[Example]:
    found = []
    for path in documents():
        text = path.read_text(encoding="utf-8")
        name = path.relative_to(REPO).as_posix()
        for match in FENCE_RE.finditer(text):
            first = text.count("\n", 0, match.start(1)) + 1
            found += [Example(name, first + off, argv, True) for off, argv in _commands(match.group(1))]
        if path.name == "README.md":
            for match in INLINE_RE.finditer(text):
                command = re.sub(r"\[([^\]]*)\]", r"\1", match.group(1))
                found.append(Example(name, text.count("\n", 0, match.start()) + 1, shlex.split(command)[1:], False))
    return found


def parse(argv: List[str]) -> Optional[argparse.Namespace]:
    """The parsed namespace, ``None`` for a help request; raises AssertionError with argparse's message."""
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            return build_parser().parse_args(argv)
    except SystemExit as exc:
        if exc.code == 0:
            return None
        raise AssertionError(err.getvalue().strip().splitlines()[-1]) from None


ALL = examples()


def test_the_documents_hold_examples() -> None:
    in_blocks = [e for e in ALL if e.in_block]
    assert len(in_blocks) >= 8, [e.where() for e in ALL]
    assert any(e.argv[:1] == ["quickstart"] for e in in_blocks)
    commands = {e.argv[0] for e in ALL if e.argv}
    registered = set(build_parser()._subparsers._group_actions[0].choices)
    assert registered <= commands, f"subcommands without an example in README.md: {sorted(registered - commands)}"


@pytest.mark.parametrize("example", ALL, ids=[e.where()[:90] for e in ALL])
def test_every_example_parses(example: Example) -> None:
    try:
        parse(example.argv)
    except AssertionError as exc:
        pytest.fail(f"{example.where()}\n  {exc}")


@dataclass
class Written:
    """Paths the examples so far have written (POSIX strings, normalised)."""

    paths: Set[str] = field(default_factory=set)

    def add(self, *paths: str) -> None:
        self.paths.update(_norm(p) for p in paths)

    def holds(self, path: str) -> bool:
        p = _norm(path)
        return p in self.paths

    def under(self, path: str) -> bool:
        p = PurePosixPath(_norm(path))
        return any(p == PurePosixPath(w) or PurePosixPath(w) in p.parents for w in self.paths)


def _norm(path: object) -> str:
    return str(PurePosixPath(str(path).rstrip("/")))


def _placeholder(path: object) -> bool:
    return str(path) == "-" or bool(PLACEHOLDER_RE.match(PurePosixPath(str(path)).parts[0]))


def record_writes(args: argparse.Namespace, written: Written, data_roots: Written) -> None:
    """Add what one parsed example writes."""
    from descent_pyg.core.config import load_config
    from descent_pyg.sim.writer import csv_path

    if args.command == "quickstart":
        written.add(f"{args.out}/run/best.pt", f"{args.out}/run/last.pt", f"{args.out}/report")
        data_roots.add(f"{args.out}/data")
    elif args.command == "simulate":
        data_roots.add(args.out)
        start = dt.datetime.strptime(args.start, "%Y-%m-%d").replace(tzinfo=dt.timezone.utc)
        for icao in args.airport:
            count = 0
            for day in range(args.days):
                for hour in range(args.hours):
                    count += 1
                    unix = int(start.timestamp()) + day * 86400 + (args.start_hour + hour) * 3600
                    written.add(csv_path(Path(args.out), icao, count, unix).as_posix())
    elif args.command == "train":
        overrides = dict(kv.split("=", 1) for kv in args.set)
        if args.out:
            out = args.out
        elif "train.out_dir" in overrides:
            out = overrides["train.out_dir"]
        else:
            out = load_config(REPO / args.config, {}).train.out_dir
        written.add(f"{out}/best.pt", f"{out}/last.pt")
    elif args.command == "calibrate" and args.out:
        written.add(args.out)


def test_examples_read_what_earlier_examples_write() -> None:
    written, data_roots, problems, walked = Written(), Written(), [], 0
    for example in (e for e in ALL if e.in_block):
        args = parse(example.argv)
        if args is None:
            continue
        walked += 1
        checkpoint = getattr(args, "checkpoint", None)
        if checkpoint and not _placeholder(checkpoint) and not written.holds(checkpoint):
            problems.append(f"{example.where()}\n  reads checkpoint {checkpoint}, which no earlier example writes")
        root = getattr(args, "data_root", None)
        if root and not _placeholder(root) and _norm(root) not in EXTERNAL_ROOTS and not data_roots.holds(root):
            problems.append(f"{example.where()}\n  reads data root {root}, which no earlier example writes")
        source = getattr(args, "input", None)
        if source and not _placeholder(source) and not written.holds(source):
            problems.append(f"{example.where()}\n  reads {source}, which no earlier example writes")
        record_writes(args, written, data_roots)
    assert walked >= 6
    assert not problems, "\n".join(problems)


def test_the_quickstart_chain_is_checked() -> None:
    """The README's quickstart is followed by examples that read its checkpoint (the chain the walk verifies)."""
    readers = [e for e in ALL if e.in_block and f"{QUICKSTART_OUT}/run/best.pt" in e.argv]
    assert any(e.argv[0] == "live" for e in readers), [e.where() for e in readers]
    first = next(e for e in ALL if e.in_block and e.argv[:1] == ["quickstart"])
    assert parse(first.argv).out == QUICKSTART_OUT and first.source == "README.md"


def test_a_wrong_checkpoint_path_is_caught() -> None:
    """The walk fails on the path the quickstart never wrote (``runs/quickstart/best.pt``)."""
    written = Written()
    record_writes(parse(["quickstart", "--out", QUICKSTART_OUT]), written, Written())
    assert written.holds(f"{QUICKSTART_OUT}/run/best.pt")
    assert not written.holds("runs/quickstart/best.pt")
    with pytest.raises(AssertionError, match="unrecognized arguments|invalid choice"):
        parse(["live", "--checkpoint", "C", "--airport", "KMDW", "--input", "-", "--no-such-flag"])
