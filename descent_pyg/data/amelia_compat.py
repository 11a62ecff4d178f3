"""AmeliaScenes' row-based reading of agent windows with absent frames (``scenes.amelia_compat``).

The reference ``SceneProcessor`` (AmeliaCMU/AmeliaScenes@5b38cca, ``processing/scene_processor.py``
``process_seq`` and ``utils/common.py`` ``impute``) reads a kept agent's window as its list of CSV rows,
not as frames. Where the agent has no row at some frames of the window this shifts its data in time:

- **validity** counts ``[ORG]`` rows among the first ``hist_len`` *rows* and among rows
  ``hist_len .. hist_len + t`` (``t`` in the prediction lengths), so reports after a gap count as history;
- **imputation** inserts one empty row per missing ``Frame`` value ``f`` at row position
  ``min(f, rows so far)``, i.e. it slices by the absolute frame number (marked "needs to be debugged" in
  the reference), fills empty rows by linear interpolation over row positions (trailing ones take the
  last value, as pandas ``interpolate(method="linear")``), keeps the first ``L`` rows and masks the
  ``[ORG]`` ones. Past frame ``L`` of a file every empty row lands at the end: the agent's later reports
  move to earlier steps and are scored against the other agents' reports of other times.

This project reads windows by frame (``scene_index`` and docs/format.md §3); the functions here rebuild
the reference's layout only for the agent-windows where it differs, so that ``amelia_compat`` reproduces
the reference's validity flags, scores and scene arrays exactly.
"""

from __future__ import annotations

from typing import Sequence, Tuple

import numpy as np

from descent_pyg.data import criticality as crit
from descent_pyg.data.amelia_csv import TrackFile


def row_valid(present: np.ndarray, org: np.ndarray, hist_len: int, horizons: Sequence[int],
              min_valid_points: int) -> np.ndarray:
    """The reference's validity of agent-windows, counted over rows (present frames) instead of frames.

    Shapes:
        present ``[P, L]``, org ``[P, L]`` (``[ORG]`` rows, a subset of present) -> ``[P]`` bool.
    """
    rank = np.cumsum(present, axis=1) - 1  # [P, L] row position of each present frame
    ok = (org & (rank < hist_len)).sum(1) >= min_valid_points
    for h in horizons:
        ok &= (org & (rank >= hist_len) & (rank < hist_len + h)).sum(1) >= min_valid_points
    return ok


def row_layout(frame_values: np.ndarray, present: np.ndarray) -> np.ndarray:
    """Source step of each step of the reference's imputed window, ``-1`` for an inserted (empty) row.

    Shapes:
        frame_values ``[L]`` (Frame value of each window step), present ``[L]`` -> ``[L]`` int.
    """
    seq_len = present.shape[0]
    out = np.flatnonzero(present).tolist()
    have = set(frame_values[present].tolist())
    for f in range(int(frame_values[present][0]), int(frame_values[present][-1]) + 1):
        if f in have:
            continue
        pos = min(f, len(out))
        if pos >= seq_len:  # this and every later insertion fall past the kept rows
            break
        out.insert(pos, -1)
    return np.asarray((out + [-1] * seq_len)[:seq_len], dtype=np.int64)


def shifted(tf: TrackFile, agents: np.ndarray, starts: np.ndarray, seq_len: int) -> np.ndarray:
    """Agent-windows whose reference layout may differ from frame order (absent frames, or Frame
    values that are not consecutive). Shapes: ``[P], [P] -> [P]`` bool."""
    t = starts[:, None] + np.arange(seq_len)[None, :]
    gap = ~tf.present[agents[:, None], t].all(1)
    span = tf.frames[starts + seq_len - 1].astype(np.int64) - tf.frames[starts].astype(np.int64)
    return gap | (span != seq_len - 1)


def reference_windows(tf: TrackFile, agents: np.ndarray, starts: np.ndarray,
                      seq_len: int) -> Tuple[np.ndarray, np.ndarray]:
    """The reference's ``agent_sequences`` and ``agent_masks`` rows of kept agent-windows.

    Shapes:
        agents, starts ``[P]`` -> seq ``[P, L, 9]`` (SEQ order), mask ``[P, L]``.
    """
    steps = np.arange(seq_len)
    seq = np.empty((agents.size, seq_len, tf.values.shape[-1]))
    mask = np.zeros((agents.size, seq_len), dtype=bool)
    for p, (a, s) in enumerate(zip(agents.tolist(), starts.tolist())):
        src = row_layout(tf.frames[s:s + seq_len], tf.present[a, s:s + seq_len])
        have = src >= 0
        seq[p, have] = tf.values[a, s + src[have]]
        mask[p, have] = tf.org[a, s + src[have]]
        for d in range(seq.shape[-1]):
            seq[p, ~have, d] = np.interp(steps[~have], steps[have], seq[p, have, d])
    return seq, mask


def rescore_shifted(tf: TrackFile, ptr: np.ndarray, e_agent: np.ndarray, e_start: np.ndarray, valid: np.ndarray,
                    hold_lines_km: np.ndarray, seq_len: int, s_kin: np.ndarray, s_int: np.ndarray) -> int:
    """Re-score, in place, every scene holding a valid agent-window whose reference layout differs.

    Shapes:
        ptr ``[S+1]`` CSR over the entries; e_agent, e_start, valid, s_kin, s_int ``[E]``.
    Returns:
        The number of scenes re-scored.
    """
    moved = np.flatnonzero(valid & shifted(tf, e_agent, e_start, seq_len))
    scenes = np.unique(np.searchsorted(ptr, moved, side="right") - 1)
    for sc in scenes.tolist():
        ent = np.arange(ptr[sc], ptr[sc + 1])
        seq, mask = reference_windows(tf, e_agent[ent], e_start[ent], seq_len)
        agent = crit.score_scene(seq, mask, valid[ent], tf.agent_type[e_agent[ent]], hold_lines_km)["agent"]
        s_kin[ent], s_int[ent] = agent[:, 0], agent[:, 1]
    return int(scenes.size)


def agent_order(scores: np.ndarray) -> np.ndarray:
    """The reference's descending order (``utils/common.py`` ``get_sorted_order``: ``argsort`` reversed).

    Ties follow numpy's default sort, which differs between CPUs (SIMD sorts do not keep ties in
    order); :func:`descent_pyg.data.export_amelia.sorted_order` is the portable order. ``[N] -> [N]``.
    """
    return np.argsort(scores)[::-1]
