"""Windows along the track: the ``window`` config group and :func:`make_windows`.

Per run, every axle's signal is cut into windows along the track: ``[x0, x0 + length_m)``
with ``x0 = x_start + k * hop_m``, where ``x_start`` / ``x_end`` bound the stretch of track
covered by *all* axles of the run; so each axle yields the same windows (same ``window``
index, same stretch of track).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from pipeline.config.checks import config_error, number, validate

__all__ = ["WindowConfig", "make_windows"]

_COLUMNS = ("run_id", "axle", "window", "x_start_m", "x_end_m", "row_start", "row_stop")


@dataclass(kw_only=True)
class WindowConfig:
    """Windows along the track, common to all axles (``window``)."""

    length_m: float = number(50.0, gt=0, doc="window length along the track [m]")
    hop_m: float = number(25.0, gt=0, doc="step between window starts [m]")


def _blocks(run: np.ndarray, axle: np.ndarray, x: np.ndarray) -> dict[int, list[tuple[int, int]]]:
    """Half-open row ranges of every (run, axle) block, grouped by run; errors for blocks
    that are not contiguous or whose ``x_m`` decreases."""
    n = run.size
    change = np.flatnonzero((run[1:] != run[:-1]) | (axle[1:] != axle[:-1])) + 1
    starts = np.concatenate([[0], change]).tolist() if n else []
    stops = np.concatenate([change, [n]]).tolist() if n else []
    seen: set[tuple[int, int]] = set()
    by_run: dict[int, list[tuple[int, int]]] = {}
    for a, b in zip(starts, stops):
        k = (int(run[a]), int(axle[a]))
        if k in seen:
            raise ValueError(f"make_windows: signals of run {k[0]} axle {k[1]} are not contiguous; sort by run_id, axle, t_s")
        seen.add(k)
        if b - a > 1 and np.any(np.diff(x[a:b]) < 0):
            raise ValueError(f"make_windows: x_m decreases along run {k[0]} axle {k[1]}; sort by t_s (train must run forward)")
        by_run.setdefault(k[0], []).append((a, b))
    return by_run


def _run_windows(rid: int, blocks: list[tuple[int, int]], axle: np.ndarray, x: np.ndarray,
                 window: WindowConfig) -> list[pd.DataFrame]:
    """The windows of one run: one frame per axle block, on the grid common to all axles."""
    length_m, hop_m = window.length_m, window.hop_m
    tol = 1e-9 * max(1.0, length_m)
    x_start = max(x[a] for a, _ in blocks)
    x_end = min(x[b - 1] for _, b in blocks)
    span = x_end - x_start
    if length_m > span + tol:
        raise config_error("window.length_m", length_m,
                           f"<= {max(span, 0.0):.3f} m, the track covered by all axles of run {rid} "
                           f"(x_m {x_start:.3f}..{x_end:.3f})")
    n_win = int(math.floor((span - length_m + tol) / hop_m)) + 1
    x0 = x_start + hop_m * np.arange(n_win)
    x1 = x0 + length_m
    frames = []
    for a, b in blocks:
        xa = x[a:b]
        r0 = a + np.searchsorted(xa, x0, side="left")
        r1 = a + np.searchsorted(xa, x1, side="left")
        # the last window ends exactly at the span's end: include that final sample
        r1 = np.where(x1 >= x_end - tol, np.maximum(r1, a + np.searchsorted(xa, x1, side="right")), r1)
        frames.append(pd.DataFrame({
            "run_id": np.full(n_win, rid, dtype=np.int64),
            "axle": np.full(n_win, int(axle[a]), dtype=np.int64),
            "window": np.arange(n_win, dtype=np.int64),
            "x_start_m": x0, "x_end_m": x1,
            "row_start": r0.astype(np.int64), "row_stop": r1.astype(np.int64),
        }))
    return frames


def make_windows(signals: pd.DataFrame, length_m: float, hop_m: float) -> pd.DataFrame:
    """Windows along the track of every (run, axle) block of ``signals``.

    ``signals`` holds tidy rows (``axle``, ``x_m``, optionally ``run_id``) sorted by run,
    axle and time, as :func:`pipeline.storage.load` returns them; ``x_m`` must not decrease
    within an axle. Returns one row per (run, axle, window) with ``run_id``, ``axle``,
    ``window`` (index along the run, common to all axles), ``x_start_m``, ``x_end_m`` and
    ``row_start`` / ``row_stop``: the half-open positional row range in ``signals`` of the
    samples with ``x_start_m <= x_m < x_end_m``. A bad length or hop is a
    :class:`~pipeline.config.checks.ConfigError` naming ``window.length_m`` / ``window.hop_m``.
    """
    window = validate(WindowConfig(length_m=length_m, hop_m=hop_m), "window")
    for c in ("axle", "x_m"):
        if c not in signals.columns:
            raise ValueError(f"make_windows: signals need column {c!r}; got {list(signals.columns)}")
    n = len(signals)
    run = signals["run_id"].to_numpy() if "run_id" in signals.columns else np.zeros(n, dtype=np.int64)
    axle = signals["axle"].to_numpy()
    x = signals["x_m"].to_numpy(dtype=np.float64)
    frames = [frame for rid, blocks in _blocks(run, axle, x).items()
              for frame in _run_windows(rid, blocks, axle, x, window)]
    if not frames:
        return pd.DataFrame({c: np.empty(0, dtype=np.float64 if c in ("x_start_m", "x_end_m") else np.int64)
                             for c in _COLUMNS})
    return pd.concat(frames, ignore_index=True)
