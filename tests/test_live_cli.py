"""``descent live`` end to end in subprocesses: a damaged replay, a followed file stopped by SIGTERM."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from test_live_fixtures import csv_head, live_ckpt, live_root  # noqa: F401

ENV = {**os.environ, "OMP_NUM_THREADS": "1"}


def _cmd(ckpt: Path, root: Path, feed: Path, out: Path, alerts: Path, *extra: str) -> list:
    return [sys.executable, "-m", "descent_pyg.cli.main", "live", "--checkpoint", str(ckpt), "--airport", "KMDW",
            "--data-root", str(root), "--input", str(feed), "--out", str(out), "--alerts", str(alerts), *extra]


def _records(path: Path) -> list:
    return [json.loads(line) for line in path.read_text().splitlines()]


def _complete_seconds(path: Path) -> set:
    """The ``t`` of every finished line of a JSON-lines file that is still being written."""
    return {json.loads(line)["t"] for line in path.read_text().split("\n")[:-1]}


def test_live_replay_of_a_damaged_feed(tmp_path: Path, live_ckpt: Path, live_root: Path) -> None:  # noqa: F811
    lines = csv_head(live_root, 25).splitlines()
    body = lines[1:]
    body.insert(10, "%%garbage%%")
    body[30], body[31] = body[31], body[30]
    feed = tmp_path / "KMDW_1_1672574400.csv"
    feed.write_text("\n".join([lines[0]] + body) + "\n" + lines[-1][:20])
    out, alerts = tmp_path / "p.jsonl", tmp_path / "a.jsonl"
    res = subprocess.run(_cmd(live_ckpt, live_root, feed, out, alerts), capture_output=True, text=True, env=ENV, timeout=240)
    assert res.returncode == 0, res.stderr[-2000:]
    summary = json.loads(res.stderr.strip().splitlines()[-1])
    assert summary["bad"]["malformed"] == 1 and summary["bad"]["truncated"] == 1 and summary["ticks"] >= 20
    recs = _records(out)
    assert recs and {r["t"] for r in recs} >= {1672574400 + 20}
    r = recs[-1]
    assert r["airport"] == "KMDW" and abs(sum(m["p"] for m in r["modes"]) - 1.0) < 1e-3
    assert len(r["modes"][0]["lat"]) == 50 and abs(r["lat"] - 41.786) < 0.05
    assert alerts.is_file()
    for a in _records(alerts):  # may be none in 25 s; the alert logic has its own tests
        assert a["event"] in ("open", "update", "close") and a["kind"] in ("separation", "runway_incursion")


class _Child:
    """A ``descent live --follow`` child whose stderr goes to a file: polled while the test waits (a crash fails at
    once, with its output), always killed at the end."""

    def __init__(self, cmd: list, log: Path) -> None:
        self.log = log
        self._fh = open(log, "w")
        self.proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=self._fh, text=True, env=ENV)

    def output(self) -> str:
        return self.log.read_text(errors="replace")[-3000:]

    def wait_for(self, ready, what: str, deadline: float) -> None:
        """Poll ``ready()`` until true; fail with the child's stderr if it exits or ``deadline`` passes first."""
        while not ready():
            code = self.proc.poll()
            assert code is None, f"descent live exited ({code}) while waiting for {what}:\n{self.output()}"
            assert time.monotonic() < deadline, f"no {what} within the time limit:\n{self.output()}"
            time.sleep(0.2)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=60)
        self._fh.close()


def test_follow_then_sigterm_closes_outputs(tmp_path: Path, live_ckpt: Path, live_root: Path) -> None:  # noqa: F811
    text = csv_head(live_root, 12)
    feed = tmp_path / "growing.csv"
    feed.write_text(text)
    out, alerts = tmp_path / "p.jsonl", tmp_path / "a.jsonl"
    child = _Child(_cmd(live_ckpt, live_root, feed, out, alerts, "--follow"), tmp_path / "stderr.log")
    try:
        deadline = time.monotonic() + 180
        child.wait_for(lambda: out.exists() and out.read_text().strip(), "first prediction", deadline)
        # Two more seconds of rows and an unfinished last line in one write. Once the tick of the first of them is
        # out, the reader has read past it and holds the unfinished line (no sleep that a loaded machine outlasts).
        more = csv_head(live_root, 14)[len(text):]
        with open(feed, "a") as fh:
            fh.write(more + "13,999,0.00,1.0")
        # t: the feed's Frame (no time in its name)
        child.wait_for(lambda: max(_complete_seconds(out)) >= 12, "prediction of the appended seconds", deadline)
        child.proc.send_signal(signal.SIGTERM)
        child.proc.wait(timeout=60)
    finally:
        child.close()
    err = child.log.read_text()
    assert child.proc.returncode == 0, err[-2000:]
    summary = json.loads(err.strip().splitlines()[-1])
    assert summary["stopped_by_signal"] and summary["bad"].get("truncated") == 1, err[-2000:]
    assert _records(out) and out.read_text().endswith("\n")


def _traffic_feed(root: Path, seconds: int) -> str:
    from descent_pyg.data.amelia_csv import list_track_files
    from descent_pyg.live.feed_variants import baseline_records, read_truth, traffic_line

    truth = read_truth(list_track_files(root, "KMDW")[0], seconds)
    return "\n".join(traffic_line(r) for r in baseline_records(truth)) + "\n"


def test_stdin_replays_fast_every_second(tmp_path: Path, live_ckpt: Path, live_root: Path) -> None:  # noqa: F811
    """A recording piped in with ``--pace fast`` predicts every second (no skipping)."""
    out = tmp_path / "p.jsonl"
    cmd = _cmd(live_ckpt, live_root, Path("-"), out, tmp_path / "a.jsonl", "--pace", "fast")
    res = subprocess.run(cmd, input=_traffic_feed(live_root, 30), capture_output=True, text=True, env=ENV, timeout=240)
    assert res.returncode == 0, res.stderr[-2000:]
    summary = json.loads(res.stderr.strip().splitlines()[-1])
    assert summary["ticks"] == 30 and summary["skipped_ticks"] == 0 and not summary["bad"], summary
    assert {r["t"] for r in _records(out)} == set(range(1672574400, 1672574430))


def test_sigterm_on_stdin_counts_every_read_line(tmp_path: Path, live_ckpt: Path, live_root: Path) -> None:  # noqa: F811
    """In real time on standard input, SIGTERM stops the ticks; every line read is accepted or counted bad."""
    lines = _traffic_feed(live_root, 40).splitlines()
    out = tmp_path / "p.jsonl"
    proc = subprocess.Popen(_cmd(live_ckpt, live_root, Path("-"), out, tmp_path / "a.jsonl", "--pace", "realtime"),
                            stdin=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        proc.stdin.write("\n".join(lines[: len(lines) // 2]) + "\n" + "garbage\n" + lines[len(lines) // 2][:30])
        proc.stdin.flush()
        deadline = time.time() + 180
        while time.time() < deadline and (not out.exists() or not out.read_text().strip()):
            time.sleep(0.5)
        assert out.read_text().strip(), "no prediction before the deadline"
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 0, err[-2000:]
    summary = json.loads(err.strip().splitlines()[-1])
    assert summary["stopped_by_signal"]
    assert summary["lines"] == summary["accepted"] + sum(summary["bad"].values()), summary
    assert summary["bad"].get("malformed", 0) + summary["bad"].get("truncated", 0) <= 2
    assert out.read_text().endswith("\n")
