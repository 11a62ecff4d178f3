"""The tracked files describe the software, not how its development was organised.

Every tracked text file is scanned line by line for wording that only makes sense to someone who saw the
project's work being planned: development rounds, tracker and item numbers, ordinal work periods. Software
names that contain such words (the live module's ``LiveSession``, pytest's ``scope="session"``, "a live
session") are not matched by the patterns.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path
from typing import List

import pytest

REPO = Path(__file__).resolve().parents[1]
ORDINALS = ("first|second|third|fourth|fifth|sixth|seventh|eighth|ninth|tenth|eleventh|twelfth|thirteenth|"
            "fourteenth|fifteenth|sixteenth|seventeenth|eighteenth|nineteenth|twentieth|[0-9]+(?:st|nd|rd|th)")
PATTERNS = {
    "numbered round": r"\brounds?[ -]?[0-9]+",
    "a round of work": r"\b(?:this|that|next|previous|earlier|later|last|same|each|every) round\b|\bround[’']s\b",
    "tracker number": r"\bissues?[ -]?#?[0-9]+|#[0-9]+'s\b",
    "work item number": r"\bitems? [0-9]+\b",
    "ordinal work period": rf"\b(?:{ORDINALS}) (?:session|round|sitting|work period)\b",
    "work session": r"\b(?:this|that|the previous|the next|an earlier|a later|each|every|one) session\b",
}
COMPILED = {name: re.compile(pattern, re.IGNORECASE) for name, pattern in PATTERNS.items()}
BINARY_SUFFIXES = {".png", ".gz", ".npz", ".pkl", ".pt", ".jpg", ".pdf"}
THIS_FILE = Path(__file__).resolve().relative_to(REPO).as_posix()


def tracked_text_files() -> List[Path]:
    """Tracked files of the repository that are text (binary suffixes and undecodable files skipped)."""
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, text=True, timeout=60,
                             check=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:  # an sdist or a copy without .git
        pytest.skip(f"not a git checkout: {exc}")
    files = []
    for name in filter(None, out.split("\0")):
        path = REPO / name
        if name == THIS_FILE or path.suffix in BINARY_SUFFIXES or not path.is_file():
            continue
        files.append(path)
    return files


def narration_hits(text: str, source: str) -> List[str]:
    """``file:line: [pattern] line`` for every line of ``text`` that matches a pattern."""
    hits = []
    for number, line in enumerate(text.splitlines(), start=1):
        for name, regex in COMPILED.items():
            if regex.search(line):
                hits.append(f"{source}:{number}: [{name}] {line.strip()[:160]}")
    return hits


def test_no_tracked_file_narrates_the_work() -> None:
    files = tracked_text_files()
    assert len(files) > 100, "git ls-files returned too few files to be this repository"
    hits = []
    for path in files:
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        hits += narration_hits(text, path.relative_to(REPO).as_posix())
    assert not hits, "wording about how the work was organised:\n" + "\n".join(hits)


@pytest.mark.parametrize("line", [
    "the default since issue 13's round 21", "BENCHMARKS.md \"Round 7\"", "fixed in the same round",
    "measured in the fifteenth session", "item 3's figures", "in this session the tick took", "rounds 11-19",
    "see #44's list",
])
def test_the_patterns_catch_narration(line: str) -> None:
    assert narration_hits(line, "x.md"), line


@pytest.mark.parametrize("line", [
    "class LiveSession:", '@pytest.fixture(scope="session")', "map tokens are encoded once per live session",
    "from descent_pyg.live.session import run_session", "rounded to 0.1 m", "the first item of the list",
    "a session's airfield", "surround 30 m", "DDP fails on the second iteration",
])
def test_the_patterns_leave_software_alone(line: str) -> None:
    assert not narration_hits(line, "x.py"), line
