"""``descent inspect`` on a simulated root: chosen scene, statistics, PNG, GraphML, bad input."""

import json

import networkx as nx
import pytest

from descent_pyg.cli.main import main


def _run(capsys, *argv):
    code = main(["inspect", *argv])
    return code, capsys.readouterr()


def test_inspect_default_and_given_scene(sim_root_4days, tmp_path, capsys):
    code, cap = _run(capsys, "--data-root", str(sim_root_4days), "--airport", "KMDW", "--compare",
                     "--out", str(tmp_path), "--json")
    assert code == 0
    res = json.loads(cap.out.strip().splitlines()[-1])
    assert res["chosen"].startswith("most critical") and set(res["samplers"]) == {"prs", "radius", "topk"}
    prs = res["samplers"]["prs"]
    assert sum(prs["segments_by_type"].values()) == prs["num_segments"] > 0
    assert prs["reach_m"] > 0 and prs["farthest_segment_m"] > 0
    assert prs["focal"]["agent_id"] == res["agent_id"] and prs["focal"]["current_segment"]["global"] >= 0
    assert res["samplers"]["topk"]["num_segments"] == 50
    assert (tmp_path / res["png"].split("/")[-1]).stat().st_size > 10_000
    g = nx.read_graphml(res["graphml"]["prs"])
    assert g.number_of_nodes() == prs["num_segments"] and g.number_of_edges() == prs["edges"]["segment__succ__segment"]
    # the same scene, named explicitly, gives the same statistics
    code, cap = _run(capsys, "--data-root", str(sim_root_4days), "--airport", "KMDW", "--file", res["file"],
                     "--frame", str(res["frame"]), "--agent", str(res["agent_id"]), "--out", str(tmp_path), "--json")
    again = json.loads(cap.out.strip().splitlines()[-1])
    assert code == 0 and again["chosen"] == "given" and again["samplers"]["prs"] == prs


@pytest.mark.parametrize("args,word", [(["--file", "nope.csv", "--frame", "9", "--agent", "1"], "file"),
                                       (["--frame", "9"], "--file"),
                                       (["--frame", "-5", "--agent", "1"], "frame"),
                                       (["--frame", "9", "--agent", "-1"], "agent")])
def test_inspect_bad_input(sim_root_4days, tmp_path, capsys, args, word):
    from descent_pyg.data.amelia_csv import list_track_files

    name = list_track_files(sim_root_4days, "KMDW")[0].name
    if "--file" not in args and word != "--file":
        args = ["--file", name, *args]
    code, cap = _run(capsys, "--data-root", str(sim_root_4days), "--airport", "KMDW", "--out", str(tmp_path), *args)
    assert code == 2 and word in cap.err
