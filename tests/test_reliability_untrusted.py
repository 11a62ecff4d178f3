"""Untrusted files: checkpoints load with weights_only=True, pickles only through the restricted unpickler."""

from __future__ import annotations

import pickle
import time
from pathlib import Path

import pytest
import torch

from descent_pyg.core.errors import DescentInputError
from descent_pyg.maps.amelia_pkl import read_semantic_graph
from descent_pyg.training import checkpoints
from descent_pyg.training.checkpoints import load_checkpoint, save_checkpoint


class Touch:
    """Unpickling this creates a file: a stand-in for arbitrary code."""

    def __init__(self, target: Path) -> None:
        self.target = target

    def __reduce__(self) -> tuple:
        return (Path.touch, (self.target,))


def test_checkpoint_with_arbitrary_object_refused(tmp_path: Path) -> None:
    flag = tmp_path / "pwned"
    path = tmp_path / "evil.pt"
    torch.save({"model": {}, "config": {}, "epoch": 0, "x": Touch(flag)}, path)
    with pytest.raises(DescentInputError, match="evil.pt"):
        load_checkpoint(path)
    assert not flag.exists()


def test_checkpoint_uses_weights_only(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    seen = []
    real = torch.load

    def spy(*args, **kwargs):
        seen.append(kwargs.get("weights_only"))
        return real(*args, **kwargs)

    monkeypatch.setattr(checkpoints.torch, "load", spy)
    path = tmp_path / "ok.pt"
    save_checkpoint(path, {"model": {"w": torch.ones(2)}, "config": {}, "epoch": 1})
    assert torch.equal(load_checkpoint(path)["model"]["w"], torch.ones(2))
    assert seen == [True]


@pytest.mark.parametrize("payload", ["touch", "eval", "os"])
def test_pkl_forbidden_classes(tmp_path: Path, payload: str) -> None:
    flag = tmp_path / "pwned"
    obj = {"touch": Touch(flag), "eval": _Reduce(eval, (f"open({str(flag)!r}, 'w')",)),
           "os": _Reduce(__import__("os").system, (f"touch {flag}",))}[payload]
    path = tmp_path / "semantic_graph.pkl"
    path.write_bytes(pickle.dumps({"map_infos": {}, "graph_networkx": obj}))
    with pytest.raises(DescentInputError, match="forbidden class"):
        read_semantic_graph(path)
    assert not flag.exists()


class _Reduce:
    def __init__(self, fn, args) -> None:
        self.fn, self.args = fn, args

    def __reduce__(self) -> tuple:
        return (self.fn, self.args)


def test_pkl_huge_memo_index_is_fast(tmp_path: Path) -> None:
    """A damaged PUT index once made the C unpickler allocate gigabytes (42 s); now it fails at once."""
    path = tmp_path / "semantic_graph.pkl"
    path.write_bytes(b"\x80\x04}r\xeb\x8e\xb9=0.")  # EMPTY_DICT, LONG_BINPUT 1035570923, POP, STOP
    t0 = time.perf_counter()
    with pytest.raises(DescentInputError):
        read_semantic_graph(path)
    assert time.perf_counter() - t0 < 10.0  # bounded well under the 42 s of the bug, with room for a loaded machine
