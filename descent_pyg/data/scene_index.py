"""Amelia scene windows over track files, with validity and criticality (docs/format.md §3, §5).

Windows are ``frames[i : i + L]`` over the file's *unique* frames (``L = hist + fut = 60``), ``i`` every
``skip``; their count is ``ceil((T - L + 1) / skip)`` (Amelia's one extra, shorter window is always
rejected, so it is not generated). All window and agent rules are computed at once from cumulative
sums over the ``[N, T]`` masks. The index stores per scene ``(file, start)``, a CSR of kept agents with
their valid flags and scores, and the scene scores; :meth:`SceneIndex.scene` builds a sample on demand.

Deliberate difference: a kept agent's missing frames inside the window are filled by linear interpolation
in window order (mask False); Amelia's filler slices by absolute frame number and can put such rows out
of order (marked TODO in its code), which we do not reproduce unless ``cfg.amelia_compat``
(:mod:`descent_pyg.data.amelia_compat`).
"""

from __future__ import annotations

import functools
import hashlib
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

from descent_pyg.core.config import SceneConfig
from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.keys import EVAL_HORIZONS
from descent_pyg.data import amelia_compat as compat
from descent_pyg.data import criticality as crit
from descent_pyg.data.amelia_csv import (ANGLE_COLUMNS, SPEED, X, Y, TrackFile, airport_limits, list_track_files,
                                        read_track_file)

log = logging.getLogger(__name__)
PAIR_BLOCK = 4096
# Track files kept in memory by an index that re-reads them on demand, least recently used first out. A shuffled
# epoch touches every file of its split at random; with 8 files kept, a 12-file training split re-read a CSV for a
# large share of its scenes (3.7-3.9 s per batch of 32 against 0.7 s, RESULTS.md "Dataset throughput"). An hour
# of KMDW traffic holds ~18 MB, so the default keeps ~100 such files.
TRACK_CACHE_BYTES = 2 << 30


@dataclass
class Scene:
    """One Amelia scene, built on demand.

    Attributes:
        seq: ``[N, L, 9]`` float64, SEQ order (Speed kt, Heading deg, Lat, Lon, Range km, Bearing rad,
            x km, y km, z normalised), absolute frame.
        mask: ``[N, L]`` bool, True at ``[ORG]`` steps.
        valid: ``[N]`` bool, agent usable for evaluation.
        agent_ids, agent_types: ``[N]`` int.
        scores: ``[N, 3]`` (kinematic, interactive, critical).
        scene_scores: ``{crowdedness, kinematic, interactive, critical}``.
        file: the CSV; icao: upper-case airport; start_frame: Frame value at window start;
        start: position of the window in the unique-frame list; unix_epoch: ``unix_start + start``.
    """

    seq: np.ndarray
    mask: np.ndarray
    valid: np.ndarray
    agent_ids: np.ndarray
    agent_types: np.ndarray
    scores: np.ndarray
    scene_scores: Dict[str, float]
    file: Path
    icao: str
    start_frame: int
    start: int
    unix_epoch: int

    @property
    def num_agents(self) -> int:
        return int(self.seq.shape[0])


def _window_sum(cum: np.ndarray, starts: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """Sum over window steps ``[lo, hi)`` from a cumulative sum with a leading zero. ``[..., T+1] -> [..., W]``."""
    return cum[..., starts + hi] - cum[..., starts + lo]


def _cum(a: np.ndarray) -> np.ndarray:
    pad = np.zeros(a.shape[:-1] + (1,), dtype=np.int64)
    return np.concatenate([pad, np.cumsum(a, axis=-1, dtype=np.int64)], axis=-1)


def window_rules(tf: TrackFile, cfg: SceneConfig) -> Dict[str, np.ndarray]:
    """Amelia's window, agent and scene rules for one file.

    Returns:
        ``starts [W]``, ``kept [N, W]``, ``valid [N, W]``, ``accepted [W]`` and ``reject`` counts by rule.
    """
    if cfg.skip < 1 or cfg.hist_len < 1 or cfg.fut_len < 1:
        raise DescentInputError(f"skip, hist_len and fut_len must be >= 1 (got {cfg.skip}, {cfg.hist_len}, "
                                f"{cfg.fut_len})", field="scenes.skip")
    seq_len, hist = cfg.hist_len + cfg.fut_len, cfg.hist_len
    starts = np.arange(0, max(tf.num_frames - seq_len + 1, 0), cfg.skip)
    n_agents = tf.num_agents
    if starts.size == 0:
        empty = np.zeros((n_agents, 0), dtype=bool)
        return {"starts": starts, "kept": empty, "valid": empty, "accepted": np.zeros(0, dtype=bool), "reject": {}}
    n_unique = (_window_sum(_cum(tf.present), starts, 0, seq_len) > 0).sum(0)
    moving = _window_sum(_cum((tf.present & (tf.values[..., SPEED] != 0)).sum(0)), starts, 0, seq_len) > 0
    aircraft = _window_sum(_cum(tf.aircraft_row.sum(0)), starts, 0, seq_len) > 0
    kept = tf.present[:, starts] & tf.present[:, starts + seq_len - 1]
    org = _cum(tf.org)
    valid = kept & (_window_sum(org, starts, 0, hist) >= cfg.min_valid_points)
    horizons = sorted({h for h in EVAL_HORIZONS if h < cfg.fut_len} | {cfg.fut_len})
    for horizon in horizons:
        valid &= _window_sum(org, starts, hist, hist + horizon) >= cfg.min_valid_points
    if cfg.amelia_compat:  # the reference counts rows, not frames, where a kept agent has absent frames
        a, w = np.nonzero(kept & (_window_sum(_cum(tf.present), starts, 0, seq_len) < seq_len))
        t = starts[w][:, None] + np.arange(seq_len)[None, :]
        valid[a, w] = compat.row_valid(tf.present[a[:, None], t], tf.org[a[:, None], t], hist, horizons,
                                       cfg.min_valid_points)
    rules = {
        "still": ~moving,
        "no_aircraft": ~aircraft,
        "agent_count": (n_unique < cfg.min_agents) | (n_unique > cfg.max_agents),
        "no_valid_agent": ~valid.any(0),
        "too_few_kept": kept.sum(0) < cfg.min_agents,
    }
    accepted = ~np.logical_or.reduce(list(rules.values()))
    return {"starts": starts, "kept": kept, "valid": valid, "accepted": accepted,
            "reject": {k: int(v.sum()) for k, v in rules.items()}}


def _gather(arrs: Dict[str, np.ndarray], agents: np.ndarray, starts: np.ndarray, seq_len: int) -> Dict[str, np.ndarray]:
    """Agent-window slices of per-file arrays. Shapes: ``[P]`` -> ``[P, L, ...]`` per key."""
    t = starts[:, None] + np.arange(seq_len)[None, :]  # [P, L]
    a = agents[:, None]
    return {k: v[a, t] for k, v in arrs.items()}


def _pairs(e_scene: np.ndarray, valid: np.ndarray) -> tuple:
    """All (entry a, entry b), a < b, of valid agents sharing a scene (CSR entries are scene-major)."""
    vidx = np.flatnonzero(valid)
    scene_of = e_scene[vidx]
    bounds = np.flatnonzero(np.r_[True, scene_of[1:] != scene_of[:-1], True])
    counts = np.diff(bounds)
    pa, pb = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    for c in np.unique(counts[counts >= 2]):
        first = bounds[:-1][counts == c]
        iu, ju = np.triu_indices(int(c), 1)
        pa.append(vidx[(first[:, None] + iu[None, :]).ravel()])
        pb.append(vidx[(first[:, None] + ju[None, :]).ravel()])
    return np.concatenate(pa), np.concatenate(pb)


def _interactive(arrs: Dict[str, np.ndarray], e_agent: np.ndarray, e_start: np.ndarray, e_scene: np.ndarray,
                 valid: np.ndarray, weight: np.ndarray, seq_len: int) -> np.ndarray:
    """Sum of pair values per CSR entry over pairs of valid agents in the same scene. ``-> [E]``.

    Each distinct agent pair is laid out once, over the frames spanned by its windows, in flat arrays.
    """
    pa, pb = _pairs(e_scene, valid)
    s_int = np.zeros(e_agent.shape[0])
    if pa.size == 0:
        return s_int
    n_agents = arrs["speed"].shape[0]
    uniq, pair = np.unique(e_agent[pa].astype(np.int64) * n_agents + e_agent[pb], return_inverse=True)
    ai, aj = uniq // n_agents, uniq % n_agents
    lo = np.full(uniq.size, np.iinfo(np.int64).max)
    np.minimum.at(lo, pair, e_start[pa])
    hi = np.zeros(uniq.size, dtype=np.int64)
    np.maximum.at(hi, pair, e_start[pa] + seq_len)
    length = hi - lo
    off = np.r_[0, np.cumsum(length)]
    seg = np.repeat(np.arange(uniq.size), length)  # [F] pair of each flat step
    t = lo[seg] + np.arange(off[-1]) - off[seg]  # [F] frame index of each flat step
    fi, fj = ai[seg], aj[seg]
    val = crit.interactive_windows(arrs["xy"][fi, t], arrs["xy"][fj, t], arrs["speed"][fi, t], arrs["speed"][fj, t],
                                   arrs["mask"][fi, t], arrs["mask"][fj, t], off[seg], weight[pa], weight[pb],
                                   off[pair] + e_start[pa] - lo[pair], seq_len)
    return np.bincount(pa, val, minlength=s_int.size) + np.bincount(pb, val, minlength=s_int.size)


def index_file(tf: TrackFile, cfg: SceneConfig, hold_lines_km: np.ndarray) -> Dict[str, np.ndarray]:
    """Accepted scenes of one file with their CSR of kept agents, valid flags and scores.

    Returns:
        ``start [S]``, ``count [S]`` (kept agents per scene), ``agent [E]``, ``valid [E]``,
        ``agent_scores [E, 3]``, ``scene_scores [S, 4]``, ``reject`` (rejected windows by rule).
    """
    seq_len = cfg.hist_len + cfg.fut_len
    rules = window_rules(tf, cfg)
    win = np.flatnonzero(rules["accepted"])
    e_scene, e_agent = np.nonzero(rules["kept"][:, win].T)  # scene-major, agents in ID order
    e_start = rules["starts"][win][e_scene]
    valid = rules["valid"][e_agent, win[e_scene]]
    weight = crit.type_weight(tf.agent_type[e_agent])
    s_kin = np.zeros(e_agent.size)
    xy = np.ascontiguousarray(tf.values[..., [X, Y]])
    arrs = {"speed": np.ascontiguousarray(tf.values[..., SPEED]), "xy": xy, "mask": tf.org,
            "hold": crit.hold_line_distance_m(xy, hold_lines_km)}  # hold: [N, T] metres
    vi = np.flatnonzero(valid)
    for lo in range(0, vi.size, PAIR_BLOCK):
        v = vi[lo:lo + PAIR_BLOCK]
        g = _gather(arrs, e_agent[v], e_start[v], seq_len)
        s_kin[v] = crit.kinematic_scores(g["speed"], g["xy"], g["mask"], g["hold"], weight[v])
    s_int = _interactive(arrs, e_agent, e_start, e_scene, valid, weight, seq_len)
    count = np.bincount(e_scene, minlength=win.size)
    ptr = np.r_[0, np.cumsum(count)]
    if cfg.amelia_compat:
        compat.rescore_shifted(tf, ptr, e_agent, e_start, valid, hold_lines_km, seq_len, s_kin, s_int)
    scene_scores = crit.scene_scores_csr(ptr, weight, s_kin, s_int, valid)
    return {"start": rules["starts"][win], "count": count, "agent": e_agent, "valid": valid,
            "agent_scores": np.stack([s_kin, s_int, s_kin + s_int], axis=1), "scene_scores": scene_scores,
            "reject": rules["reject"]}


def track_bytes(tf: TrackFile) -> int:
    """Memory held by a track file's arrays (bytes)."""
    return sum(a.nbytes for a in (tf.frames, tf.agent_ids, tf.agent_type, tf.present, tf.org, tf.aircraft_row, tf.values))


_CSR_KEYS = ("scene_file", "scene_start", "ptr", "agent_idx", "agent_valid", "agent_scores", "scene_scores")


class SceneIndex:
    """Compact index of the accepted Amelia scenes of many track files.

    Arrays: ``scene_file [S]``, ``scene_start [S]`` (position in the file's unique frames), ``ptr [S+1]``
    CSR into ``agent_idx [E]`` (agent rows of the file), ``agent_valid [E]``, ``agent_scores [E, 3]``
    (kinematic, interactive, critical) and ``scene_scores [S, 4]`` (crowdedness, kinematic, interactive,
    critical). Track files are kept in memory when given, otherwise re-read on demand and kept, least recently
    used out first, while they fit in ``cache_bytes`` (at least one is always kept).
    """

    def __init__(self, paths: Sequence[Path], cfg: SceneConfig, arrays: Dict[str, np.ndarray],
                 loader: Optional[Callable[[Path], TrackFile]] = None, stats: Optional[Dict[str, Dict]] = None,
                 cache_bytes: int = TRACK_CACHE_BYTES) -> None:
        self.paths = [Path(p) for p in paths]
        self.cfg = cfg
        for key in _CSR_KEYS:
            setattr(self, key, arrays[key])
        self.stats = stats or {}
        self._loader = loader
        self._tracks: Dict[int, TrackFile] = {}  # insertion order = least recently used first
        self._cache_bytes = int(cache_bytes)

    @classmethod
    def build(cls, files: Sequence[TrackFile], cfg: SceneConfig, hold_lines_km: np.ndarray) -> "SceneIndex":
        """Index files already in memory (they stay attached to the index)."""
        by_path = {f.path: f for f in files}
        index = cls.build_streaming([f.path for f in files], lambda p: by_path[Path(p)], cfg, hold_lines_km)
        index._tracks = dict(enumerate(files))
        index._cache_bytes = max(sum(track_bytes(f) for f in files), index._cache_bytes)
        return index

    @classmethod
    def build_streaming(cls, paths: Sequence[Path], loader: Callable[[Path], TrackFile], cfg: SceneConfig,
                        hold_lines_km: np.ndarray) -> "SceneIndex":
        """Index files read one at a time with ``loader`` (so a month of CSVs never sits in memory)."""
        parts, stats = [], {"reject": {}, "dropped": {}, "scenes_per_file": [], "blacklist": []}
        for fi, path in enumerate(paths):
            tf = loader(Path(path))
            part = index_file(tf, cfg, hold_lines_km)
            part["file"] = np.full(part["start"].size, fi, dtype=np.int32)
            parts.append(part)
            for key, src in (("reject", part["reject"]), ("dropped", tf.dropped)):
                for k, v in src.items():
                    stats[key][k] = stats[key].get(k, 0) + v
            stats["scenes_per_file"].append(int(part["start"].size))
            if part["start"].size == 0:
                stats["blacklist"].append(tf.stem)
                log.info("%s yields no scenes (blacklisted)", path)
        return cls(paths, cfg, _concat(parts), loader=loader, stats=stats)

    def __len__(self) -> int:
        return int(self.scene_start.shape[0])

    @property
    def num_agents(self) -> np.ndarray:
        """Kept agents per scene ``[S]``."""
        return np.diff(self.ptr)

    def track(self, file_idx: int) -> TrackFile:
        """The track file behind scenes with ``scene_file == file_idx``."""
        tf = self._tracks.pop(file_idx, None)
        if tf is None:
            if self._loader is None:
                raise RuntimeError("index has no track loader")
            tf = self._loader(self.paths[file_idx])
            held = track_bytes(tf) + sum(track_bytes(t) for t in self._tracks.values())
            while self._tracks and held > self._cache_bytes:
                held -= track_bytes(self._tracks.pop(next(iter(self._tracks))))
        self._tracks[file_idx] = tf  # (re-)inserted last: the most recently used
        return tf

    def scene(self, i: int) -> Scene:
        """Build scene ``i`` (shapes in :class:`Scene`)."""
        tf = self.track(int(self.scene_file[i]))
        s, seq_len = int(self.scene_start[i]), self.cfg.hist_len + self.cfg.fut_len
        lo, hi = int(self.ptr[i]), int(self.ptr[i + 1])
        idx = self.agent_idx[lo:hi]
        seq = _fill_missing(tf.values[idx, s:s + seq_len], tf.present[idx, s:s + seq_len])
        mask = tf.org[idx, s:s + seq_len].copy()
        if self.cfg.amelia_compat:
            moved = np.flatnonzero(compat.shifted(tf, idx, np.full(idx.size, s), seq_len))
            seq[moved], mask[moved] = compat.reference_windows(tf, idx[moved], np.full(moved.size, s), seq_len)
        sc = self.scene_scores[i]
        return Scene(seq=seq, mask=mask, valid=self.agent_valid[lo:hi].copy(),
                     agent_ids=tf.agent_ids[idx].copy(), agent_types=tf.agent_type[idx].copy(),
                     scores=self.agent_scores[lo:hi].copy(),
                     scene_scores=dict(zip(crit.SCENE_SCORE_NAMES, map(float, sc))),
                     file=tf.path, icao=tf.icao, start_frame=int(tf.frames[s]), start=s,
                     unix_epoch=int(tf.unix_start + s))

    def save(self, path: Path, key: str = "") -> None:
        """One ``.npz`` with the CSR arrays, the file list, the scene config and a cache ``key``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {k: getattr(self, k) for k in _CSR_KEYS}
        cfg = np.array(_cfg_key(self.cfg))
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, paths=np.array([str(p) for p in self.paths]), cfg=cfg, key=np.array(key), **arrays)
        tmp.replace(path)

    @classmethod
    def load(cls, path: Path, loader: Callable[[Path], TrackFile], cfg: SceneConfig,
             key: str = "") -> Optional["SceneIndex"]:
        """Load a saved index; ``None`` when the file is missing or was built with another config/key."""
        path = Path(path)
        if not path.is_file():
            return None
        with np.load(path, allow_pickle=False) as z:
            if z["cfg"].tolist() != _cfg_key(cfg) or str(z["key"]) != key:
                return None
            return cls([Path(p) for p in z["paths"]], cfg, {k: z[k] for k in _CSR_KEYS}, loader=loader)


def _cfg_key(cfg: SceneConfig) -> List[int]:
    """The scene settings a saved index depends on, with the scoring version."""
    return [cfg.hist_len, cfg.fut_len, cfg.skip, cfg.min_agents, cfg.max_agents, cfg.min_valid_points,
            int(cfg.amelia_compat), crit.SCORES_VERSION]


def build_airport_index(data_root: Path, icao: str, cfg: SceneConfig, hold_lines_km: np.ndarray,
                        cache_dir: Optional[Path] = None) -> SceneIndex:
    """Index every CSV of one airport, reusing ``<cache_dir>/<icao>.npz`` when it matches.

    The cache key covers the file names, sizes and modification times and the hold lines, so editing a
    CSV or the map rebuilds the index. ``cache_dir`` defaults to ``<data_root>/scene_index``.
    """
    paths = list_track_files(data_root, icao)
    limits = airport_limits(data_root, icao)
    loader = functools.partial(read_track_file, limits=limits)
    digest = hashlib.sha1(np.ascontiguousarray(np.asarray(hold_lines_km, dtype=np.float64)).tobytes())
    for p in paths:
        st = p.stat()
        digest.update(f"{p.name}:{st.st_size}:{st.st_mtime_ns};".encode())
    key = digest.hexdigest()
    cache = Path(cache_dir if cache_dir is not None else Path(data_root) / "scene_index") / f"{icao.lower()}.npz"
    index = SceneIndex.load(cache, loader, cfg, key)
    if index is not None and [p.name for p in index.paths] == [p.name for p in paths]:
        # The saved paths are as the building run spelled them (relative to its working directory, or an old
        # location of the data); read the files from where this data root has them now.
        index.paths = list(paths)
        log.info("loaded scene index %s (%d scenes)", cache, len(index))
        return index
    index = SceneIndex.build_streaming(paths, loader, cfg, hold_lines_km)
    index.save(cache, key)
    return index


def _concat(parts: List[Dict[str, np.ndarray]]) -> Dict[str, np.ndarray]:
    if not parts:
        return {"scene_file": np.zeros(0, np.int32), "scene_start": np.zeros(0, np.int32), "ptr": np.zeros(1, np.int64),
                "agent_idx": np.zeros(0, np.int32), "agent_valid": np.zeros(0, bool),
                "agent_scores": np.zeros((0, 3)), "scene_scores": np.zeros((0, 4))}
    count = np.concatenate([p["count"] for p in parts])
    return {"scene_file": np.concatenate([p["file"] for p in parts]),
            "scene_start": np.concatenate([p["start"] for p in parts]).astype(np.int32),
            "ptr": np.r_[0, np.cumsum(count)].astype(np.int64),
            "agent_idx": np.concatenate([p["agent"] for p in parts]).astype(np.int32),
            "agent_valid": np.concatenate([p["valid"] for p in parts]),
            "agent_scores": np.concatenate([p["agent_scores"] for p in parts]),
            "scene_scores": np.concatenate([p["scene_scores"] for p in parts])}


def _fill_missing(seq: np.ndarray, present: np.ndarray) -> np.ndarray:
    """Linear interpolation (in window order) of absent steps; angles (Heading, Bearing) on the circle.

    Shapes: ``[N, L, D], [N, L] -> [N, L, D]``.
    """
    out = seq.copy()
    steps = np.arange(seq.shape[1])
    for n in np.flatnonzero(~present.all(1)):
        have = present[n]
        for d in range(seq.shape[2]):
            if d in ANGLE_COLUMNS:
                out[n, ~have, d] = _interp_angle(steps[~have], steps[have], seq[n, have, d], *ANGLE_COLUMNS[d])
            else:
                out[n, ~have, d] = np.interp(steps[~have], steps[have], seq[n, have, d])
    return out


def _interp_angle(t: np.ndarray, tp: np.ndarray, fp: np.ndarray, period: float, low: float,
                  low_closed: bool) -> np.ndarray:
    """``np.interp`` of angles along the shorter arc between known steps, wrapped into the column's range.

    The range is ``[low, low + period)`` when ``low_closed`` (Heading, degrees), else ``(low, low + period]``
    (Bearing, radians). Shapes: ``[M], [K], [K] -> [M]``.
    """
    filled = np.interp(t, tp, np.unwrap(fp, period=period))
    if low_closed:
        off = np.mod(filled - low, period)
        return low + np.where(off >= period, 0.0, off)  # mod may round up to exactly ``period``
    off = np.mod(low + period - filled, period)
    return low + period - np.where(off >= period, 0.0, off)
