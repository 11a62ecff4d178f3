"""Structure-aware mutators for the OSM map, limits.json, YAML config, semantic_graph.pkl and checkpoints.

Each follows :data:`descent_pyg.reliability.mutators.Mutator`; ``expect["error"]`` marks damage the
reader must refuse, ``expect["values"]`` a value it must return unchanged when it accepts the file.
"""

from __future__ import annotations

import gzip
import io
import json
import math
import pickle
import xml.etree.ElementTree as ET
from typing import Any, List, Tuple

import numpy as np
import torch
import yaml

from descent_pyg.reliability.mutators import GARBAGE_TOKENS, Mutation, Mutator

WRONG_VALUES: Tuple[Any, ...] = ("abc", None, [], {}, True, -1, 0, 1e308, float("nan"), float("inf"), "1e3", [1, 2])


def _choice(rng: np.random.Generator, items: List[Any]) -> Any:
    return items[int(rng.integers(len(items)))]


# ------------------------------------------------------------------------------------------- OSM
def osm_node_attr(data: bytes, rng: np.random.Generator) -> Mutation:
    """Remove or corrupt a node's id / lat / lon / node_type."""
    root = ET.fromstring(data)
    node = _choice(rng, root.findall("node"))
    attr = _choice(rng, ["id", "lat", "lon"])
    out_of_range = {"id": ["1.5", "x"], "lat": ["95", "-91"], "lon": ["200", "-181"]}[attr]
    bad = _choice(rng, [*out_of_range, *GARBAGE_TOKENS])
    if rng.random() < 0.3:
        del node.attrib[attr]
    elif rng.random() < 0.3:
        tag = node.find("tag")
        tag.set("v", _choice(rng, ["99", "-3", "x", ""]))
    else:
        node.set(attr, bad)
    return Mutation(ET.tostring(root), {"error": True})


def osm_good_lat(data: bytes, rng: np.random.Generator) -> Mutation:
    """Move one node slightly: accepted, and the reader must return the new coordinate."""
    root = ET.fromstring(data)
    node = _choice(rng, root.findall("node"))
    lat = round(float(node.get("lat")) + float(rng.uniform(-1e-3, 1e-3)), 7)
    node.set("lat", repr(lat))
    return Mutation(ET.tostring(root), {"values": [("lat", int(node.get("id")), lat)]})


def osm_way_damage(data: bytes, rng: np.random.Generator) -> Mutation:
    """A way with fewer than two refs, a dangling ref or a non-numeric ref."""
    root = ET.fromstring(data)
    way = _choice(rng, root.findall("way"))
    nds = way.findall("nd")
    kind = int(rng.integers(3))
    if kind == 0:
        for nd in nds[1:]:
            way.remove(nd)
    else:
        nds[0].set("ref", "999999999999" if kind == 1 else _choice(rng, ["x", "", "1.5", "nan"]))
    return Mutation(ET.tostring(root), {"error": True})


def osm_root_and_gzip(data: bytes, rng: np.random.Generator) -> Mutation:
    """Wrong root element, or a gzip stream (valid or cut short)."""
    kind = int(rng.integers(3))
    if kind == 0:
        return Mutation(data.replace(b"<osm ", b"<map ", 1).replace(b"</osm>", b"</map>"), {"error": True})
    packed = gzip.compress(data)
    if kind == 1:
        return Mutation(packed)
    return Mutation(packed[: int(rng.integers(2, len(packed) - 8))], {"error": True})


OSM_MUTATORS: Tuple[Mutator, ...] = (osm_node_attr, osm_good_lat, osm_way_damage, osm_root_and_gzip)


# ------------------------------------------------------------------------------------ limits.json
def _paths(obj: Any, prefix: Tuple = ()) -> List[Tuple]:
    out = [prefix] if prefix else []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.extend(_paths(v, prefix + (k,)))
    return out


def _set(obj: Any, path: Tuple, value: Any, delete: bool = False) -> None:
    for key in path[:-1]:
        obj = obj[key]
    if delete:
        del obj[path[-1]]
    else:
        obj[path[-1]] = value


def limits_values(data: bytes, rng: np.random.Generator) -> Mutation:
    """Delete a key or give it a wrong type / NaN / inf / absurd value."""
    obj = json.loads(data)
    path = _choice(rng, _paths(obj))
    _set(obj, path, _choice(rng, list(WRONG_VALUES)), delete=rng.random() < 0.3)
    return Mutation(json.dumps(obj).encode())


def limits_swap_altitude(data: bytes, rng: np.random.Generator) -> Mutation:
    obj = json.loads(data)
    alt = obj["limits"]["Altitude"]
    alt["min"], alt["max"] = alt["max"], alt["min"]
    return Mutation(json.dumps(obj).encode(), {"error": True})


def limits_good_ref(data: bytes, rng: np.random.Generator) -> Mutation:
    obj = json.loads(data)
    val = round(float(rng.uniform(-89, 89)), 6)
    obj["ref_lat"] = val
    return Mutation(json.dumps(obj).encode(), {"values": [("ref_lat", val)]})


LIMITS_MUTATORS: Tuple[Mutator, ...] = (limits_values, limits_swap_altitude, limits_good_ref)


# ------------------------------------------------------------------------------------ YAML config
def yaml_values(data: bytes, rng: np.random.Generator) -> Mutation:
    """Wrong type, NaN, negative or unknown key / section / airport code."""
    obj = yaml.safe_load(data)
    kind = int(rng.integers(4))
    if kind == 0:
        _set(obj, _choice(rng, _paths(obj)), _choice(rng, list(WRONG_VALUES)))
    elif kind == 1:
        _set(obj, _choice(rng, _paths(obj))[:-1] + ("no_such_key",), 1)
    elif kind == 2:
        obj["data"]["airports"] = [_choice(rng, ["ZZZZ", "kxyz", "", "K", "KMSY,QQQQ"])]
        return Mutation(yaml.safe_dump(obj).encode(), {"error": True, "stage": "airports"})
    else:
        obj = _choice(rng, [[1, 2], "text", 3])
        return Mutation(yaml.safe_dump(obj).encode(), {"error": True})
    return Mutation(yaml.safe_dump(obj).encode())


def yaml_good_value(data: bytes, rng: np.random.Generator) -> Mutation:
    obj = yaml.safe_load(data)
    lr = float(rng.uniform(1e-5, 1e-1))
    obj["train"]["lr"] = lr
    return Mutation(yaml.safe_dump(obj).encode(), {"values": [("train.lr", lr)]})


YAML_MUTATORS: Tuple[Mutator, ...] = (yaml_values, yaml_good_value)


# ------------------------------------------------------------------------------ pickles, checkpoints
class Payload:
    """An arbitrary object: pickling it must never be accepted by a restricted loader."""

    def __reduce__(self) -> Tuple:
        return (math.factorial, (5,))


def pkl_structure(data: bytes, rng: np.random.Generator) -> Mutation:
    """Forbidden classes, wrong top level, missing keys, nodes without attributes."""
    kind = int(rng.integers(4))
    if kind == 0:
        return Mutation(pickle.dumps({"map_infos": {}, "graph_networkx": Payload()}), {"error": True})
    if kind == 1:
        return Mutation(pickle.dumps(_choice(rng, [[1, 2], "x", 3, None])), {"error": True})
    obj = pickle.loads(data)
    if kind == 2:
        del obj[_choice(rng, ["map_infos", "graph_networkx"])]
    else:
        graph = obj["graph_networkx"]
        node = _choice(rng, list(graph.nodes))
        key = _choice(rng, ["x", "y", "node_type"])
        if rng.random() < 0.5:
            del graph.nodes[node][key]
        else:
            graph.nodes[node][key] = _choice(rng, ["abc", None, float("nan"), 95.0 if key == "y" else 1e9])
    return Mutation(pickle.dumps(obj), {"error": True})


def _torch_bytes(obj: Any) -> bytes:
    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


def ckpt_structure(data: bytes, rng: np.random.Generator) -> Mutation:
    """Arbitrary pickled object, missing keys, renamed or reshaped weights, a non-dict top level."""
    kind = int(rng.integers(5))
    if kind == 0:
        return Mutation(_torch_bytes({"model": {}, "config": {}, "epoch": 0, "evil": Payload()}), {"error": True})
    if kind == 1:
        return Mutation(_torch_bytes([1, 2, 3]), {"error": True})
    state = torch.load(io.BytesIO(data), weights_only=True)
    if kind == 2:
        del state[_choice(rng, ["model", "config", "epoch"])]
    else:
        name = _choice(rng, sorted(state["model"]))
        if kind == 3:
            state["model"][name + "_renamed"] = state["model"].pop(name)
        else:
            state["model"][name] = torch.zeros(tuple(s + 1 for s in state["model"][name].shape) or (2,))
    return Mutation(_torch_bytes(state), {"error": True})


PKL_MUTATORS: Tuple[Mutator, ...] = (pkl_structure,)
CKPT_MUTATORS: Tuple[Mutator, ...] = (ckpt_structure,)
