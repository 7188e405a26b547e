"""Time-axis helpers: checking an array of sample times, and turning per-sample
flags (stance, contact, valid) into runs and into bars on the time axis.
"""

from __future__ import annotations

import numpy as np


def _as_time(t, n: int) -> np.ndarray:
    t = np.asarray(t, dtype=float).reshape(-1)
    if t.shape[0] != n:
        raise ValueError(f"t has {t.shape[0]} samples but the data has {n}")
    return t


def _runs(mask: np.ndarray):
    """Start/stop indices (stop exclusive) of the True runs of a 1-D bool array."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return edges[0::2], edges[1::2]


def _sample_edges(t: np.ndarray) -> np.ndarray:
    """Left edges of the samples plus the right edge of the last one."""
    if t.shape[0] == 1:
        return np.array([t[0], t[0] + 1.0])
    dt_last = t[-1] - t[-2]
    return np.concatenate([t, [t[-1] + dt_last]])


def _contact_bars(t_edges, mask):
    starts, stops = _runs(mask)
    return [(t_edges[a], t_edges[b] - t_edges[a]) for a, b in zip(starts, stops)]
