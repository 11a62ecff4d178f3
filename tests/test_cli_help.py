"""Every option, positional argument and subcommand of the ``descent`` parser has a help string."""

from __future__ import annotations

import argparse
from typing import Iterator, List, Tuple

from descent_pyg.cli.main import build_parser


def walk(parser: argparse.ArgumentParser, prog: str) -> Iterator[Tuple[str, argparse.Action]]:
    """``(command path, action)`` for every action of ``parser`` and of its subcommands, depth first."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helped = {choice.dest: choice.help for choice in action._choices_actions}
            for name, sub in action.choices.items():
                if not (helped.get(name) or "").strip():
                    yield f"{prog} {name}", argparse.Action([], name, help=None)
                yield from walk(sub, f"{prog} {name}")
        elif not isinstance(action, argparse._HelpAction):
            yield prog, action


def missing_help(parser: argparse.ArgumentParser) -> List[str]:
    """``'descent CMD --flag'`` (or the subcommand / positional name) of every entry without help text."""
    out = []
    for prog, action in walk(parser, "descent"):
        if action.help == argparse.SUPPRESS:
            continue
        if not (action.help or "").strip():
            out.append(f"{prog} {'/'.join(action.option_strings) or action.dest}".strip())
    return out


def test_walk_reaches_every_subcommand():
    progs = {prog for prog, _ in walk(build_parser(), "descent")}
    for expected in ("descent maps stats", "descent bench latency", "descent bench live", "descent scenes",
                     "descent simulate", "descent train", "descent experiments", "descent alerts-eval"):
        assert expected in progs, expected


def test_missing_help_names_an_option_without_help():
    parser = argparse.ArgumentParser(prog="descent")
    sub = parser.add_subparsers(dest="command")
    p = sub.add_parser("demo", help="a demo")
    p.add_argument("--with-help", help="documented")
    p.add_argument("--bare")
    sub.add_parser("quiet")
    assert missing_help(parser) == ["descent demo --bare", "descent quiet quiet"]


def test_every_cli_option_has_help():
    missing = missing_help(build_parser())
    assert not missing, f"{len(missing)} without help:\n" + "\n".join(missing)
