"""Training data for any ML stack: fixed-size windows of the signals as arrays (also
re-exported as :mod:`pipeline.data`; the PyTorch datasets built on them are in
:mod:`pipeline.learning.window_datasets`).

``windows(root, length_m, hop_m, channels, label, split)`` returns ``X[N, C, T]`` (float32),
``y[N]`` (float32), ``groups[N]`` (the run id of each window, for grouped cross-validation)
and a metadata DataFrame with one row per window.

Windows
-------
Window starts lie on a grid along the track, common to all axles of a run:
``x0 = x_start + k * hop_m`` (:func:`pipeline.learning.windows.make_windows`; ``x_start`` is
where the last axle enters the track). A window is the **T consecutive samples** of one axle
from the first sample at or after ``x0``: fixed in time, not resampled in space. ``T =
floor(length_m / v_max * fs)``, with ``fs`` the sample rate (``sim.output_rate_hz`` of the
dataset) and ``v_max`` the highest run speed among the dataset's ok runs, so that T is the
same for every split of a dataset and a window never reaches past ``x0 + length_m``: at
``v_max`` it covers ``length_m`` of track, at a lower speed ``v`` proportionally less
(``v / v_max * length_m``; ``x_end_m`` in the metadata says where it ends). ``n_samples``
sets T explicitly (e.g. to share it between datasets). Why fixed in time: the samples are
the measured ones (no interpolation, no anti-aliasing filter, bit-exact values) and the
time axis is the same for every run, so the subgrade resonance, a temporal frequency in Hz
(the label), falls on the same spectral bin whatever the speed; on a uniform x grid it
would sit at the wavenumber ``f / v``, which moves with the speed.

Labels and NaN
--------------
``y`` is the mean of the ``label`` column over the window's T samples; the metadata adds the
label's std, min, max and its NaN count. ``fsim_hz`` is NaN where the standstill mode is not
identifiable, so a window can hold NaN labels. ``nan_policy``:

* ``"drop"`` (default): a window with any NaN in its label (or in a channel) is left out;
  the counts are in ``meta.attrs["dropped"]`` (``label_nan``, ``channel_nan``) and logged;
* ``"keep"``: kept; ``y`` is the mean of the finite label values (NaN if there is none);
* ``"raise"``: :class:`ValueError` naming the first such window.

``normalize=True`` standardises each channel with the mean and std of the *train* split
from ``meta/stats.json`` (``meta.attrs["normalization"]`` records them).
"""

from __future__ import annotations

import logging
import math
import os
import warnings
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from pipeline import storage
from pipeline.config.checks import config_error
from pipeline.learning.windows import make_windows

__all__ = ["SPLIT_NAMES", "NAN_POLICIES", "Windows", "windows", "window_length_samples", "split_run_ids",
           "check_finished", "plan_windows", "run_windows", "block_bounds"]

log = logging.getLogger(__name__)

SPLIT_NAMES = ("train", "validation", "test", "all")
NAN_POLICIES = ("drop", "keep", "raise")
_META_COLUMNS = ["run_id", "axle", "window", "x_start_m", "x_end_m", "t_start_s", "speed_ms", "label_mean",
                 "label_std", "label_min", "label_max", "n_label_nan"]


class Windows(NamedTuple):
    """``X[N, C, T]`` float32, ``y[N]`` float32, ``groups[N]`` int64 (run ids), ``meta`` (one row per window)."""

    X: np.ndarray
    y: np.ndarray
    groups: np.ndarray
    meta: pd.DataFrame


def _ok_runs(root: Path) -> tuple[list[int], pd.DataFrame]:
    runs = storage.load_runs(root)
    return storage.ok_run_ids(root, runs), runs


def split_run_ids(root: str | os.PathLike, split: str | Iterable[int] | None = "train") -> list[int]:
    """The ok, complete run ids of ``split``: a name of ``meta/splits.json`` (``train``,
    ``validation``, ``test``), ``all`` / None (every ok run), or an explicit list of run ids."""
    root = Path(root)
    ok, _ = _ok_runs(root)
    if split is None or (isinstance(split, str) and split == "all"):
        return ok
    if isinstance(split, str):
        if split not in SPLIT_NAMES:
            raise config_error("split", split, f"one of {list(SPLIT_NAMES)}, or a list of run ids")
        return [i for i in storage.read_splits(root)[split] if i in set(ok)]
    ids = [int(i) for i in split]
    unknown = sorted(set(ids) - set(ok))
    if unknown:
        raise config_error("split", ids, f"run ids of complete runs with status 'ok' ({ok}); unknown: {unknown}")
    return sorted(set(ids))


def window_length_samples(root: str | os.PathLike, length_m: float) -> int:
    """T of :func:`windows` for ``length_m``: ``floor(length_m / v_max * fs)`` over the
    dataset's ok runs (module docstring)."""
    root = Path(root)
    ok, runs = _ok_runs(root)
    if not ok:
        raise ValueError(f"dataset {root} has no complete run with status 'ok'")
    v_max = float(runs.loc[runs["run_id"].isin(ok), "speed_ms"].astype(float).max())
    fs = ((storage.read_info(root).get("config") or {}).get("sim") or {}).get("output_rate_hz")
    if not isinstance(fs, (int, float)) or not fs > 0:  # not a generator config: measure it
        fs = storage.columns.sample_rate_hz(storage.load(root, run_ids=[ok[0]], axles=[1], columns=["t_s"])["t_s"])
    if not (math.isfinite(v_max) and v_max > 0):
        raise ValueError(f"dataset {root}: no run speed (speed_ms) in runs.parquet")
    n = int(math.floor(length_m / v_max * float(fs) + 1e-9))
    if n < 2:
        raise config_error("length_m", length_m, f"a window of >= 2 samples: > {2 * v_max / fs:.3g} m at the top speed "
                           f"{v_max:.3g} m/s and {fs:g} Hz")
    return n


def block_bounds(axle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For every row, the start and the end (exclusive) of its contiguous axle block."""
    n = axle.size
    change = np.flatnonzero(axle[1:] != axle[:-1]) + 1
    starts, ends = np.concatenate([[0], change]), np.concatenate([change, [n]])
    sizes = ends - starts
    return np.repeat(starts, sizes), np.repeat(ends, sizes)


def _run_windows(root: Path, rid: int, speed_ms: float, length_m: float, hop_m: float, channels: list[str],
                 label: str, n_samples: int, axles: list[int] | None, nan_policy: str,
                 dropped: dict[str, int]) -> tuple[np.ndarray, np.ndarray, pd.DataFrame]:
    cols = list(dict.fromkeys(["x_m", *channels, label]))
    sig = storage.load(root, run_ids=[rid], axles=axles, columns=cols)
    win = make_windows(sig, length_m, hop_m)
    start = win["row_start"].to_numpy()
    ends = block_bounds(sig["axle"].to_numpy())[1]
    fits = start + n_samples <= ends[np.minimum(start, len(sig) - 1)] if len(sig) else np.zeros(0, bool)
    dropped["short"] += int((~fits).sum())
    win, start = win.loc[fits].reset_index(drop=True), start[fits]
    idx = start[:, None] + np.arange(n_samples)[None, :]
    X = np.stack([sig[c].to_numpy(np.float32)[idx] for c in channels], axis=1) if len(win) else \
        np.empty((0, len(channels), n_samples), np.float32)
    lab = sig[label].to_numpy(np.float64)[idx] if len(win) else np.empty((0, n_samples))
    n_nan = np.isnan(lab).sum(axis=1)
    bad_channel = ~np.isfinite(X).all(axis=(1, 2))
    if nan_policy == "raise" and (n_nan.any() or bad_channel.any()):
        k = int(np.flatnonzero((n_nan > 0) | bad_channel)[0])
        raise ValueError(f"windows: run {rid} axle {int(win['axle'].iloc[k])} window {int(win['window'].iloc[k])} "
                         f"(x {win['x_start_m'].iloc[k]:.2f} m) has NaN in its "
                         f"{'label ' + label if n_nan[k] else 'channels'} (nan_policy='raise')")
    keep = np.ones(len(win), bool)
    if nan_policy == "drop":
        dropped["label_nan"] += int(((n_nan > 0) & ~bad_channel).sum())
        dropped["channel_nan"] += int(bad_channel.sum())
        keep = (n_nan == 0) & ~bad_channel
    with warnings.catch_warnings():  # all-NaN windows: their NaN counts are reported instead
        warnings.simplefilter("ignore", RuntimeWarning)
        stats = {"label_mean": np.nanmean(lab, axis=1), "label_std": np.nanstd(lab, axis=1),
                 "label_min": np.nanmin(lab, axis=1) if lab.size else np.zeros(0),
                 "label_max": np.nanmax(lab, axis=1) if lab.size else np.zeros(0)}
    x = sig["x_m"].to_numpy(np.float64)
    t = sig["t_s"].to_numpy(np.float64)
    meta = pd.DataFrame({
        "run_id": np.full(len(win), rid, np.int64), "axle": win["axle"].to_numpy(np.int64),
        "window": win["window"].to_numpy(np.int64), "x_start_m": x[start] if len(win) else np.zeros(0),
        "x_end_m": x[start + n_samples - 1] if len(win) else np.zeros(0),
        "t_start_s": t[start] if len(win) else np.zeros(0), "speed_ms": np.full(len(win), speed_ms),
        **stats, "n_label_nan": n_nan.astype(np.int64)})
    return X[keep], stats["label_mean"][keep].astype(np.float32), meta.loc[keep].reset_index(drop=True)


def check_finished(root: Path) -> None:
    """Refuse a dataset that is being written or did not finish, with advice that works: its
    splits, statistics and runs table (what windows need) are written when it finishes."""
    try:
        storage.reader.check_complete(root, allow_incomplete=False)
    except storage.DatasetError as exc:
        problem = str(exc).split("; pass allow_incomplete")[0]
        raise storage.DatasetError(
            f"{problem}; windows are cut from finished datasets only (runs.parquet, meta/splits.json and "
            f"meta/stats.json are written at the end): rerun the generating command, which resumes it, or read "
            f"its finished runs with pipeline.data.load({str(root)!r}, allow_incomplete=True)") from None


class _Plan(NamedTuple):
    """What :func:`windows` and the datasets read: checked once, before any signal is read."""

    root: Path
    channels: list[str]
    label: str
    run_ids: list[int]
    n_samples: int
    speeds: dict[int, float]
    axles: list[int] | None
    nan_policy: str
    normalization: dict[str, tuple[float, float]] | None


def plan_windows(root: str | os.PathLike, length_m: float, hop_m: float, channels: Sequence[str] = ("acc_ms2",),
                 label: str = "fsim_hz", split: str | Iterable[int] | None = "train", *,
                 n_samples: int | None = None, axles: Iterable[int] | None = None, nan_policy: str = "drop",
                 normalize: bool = False) -> _Plan:
    """Check the arguments of :func:`windows` against the dataset (no signal is read)."""
    root = Path(root)
    channels = [channels] if isinstance(channels, str) else list(channels)
    if nan_policy not in NAN_POLICIES:
        raise config_error("nan_policy", nan_policy, f"one of {list(NAN_POLICIES)}")
    if not channels:
        raise config_error("channels", channels, "at least one signal column, e.g. ['acc_ms2']")
    for key, value in (("length_m", length_m), ("hop_m", hop_m)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
            raise config_error(key, value, "a length > 0 m")
    check_finished(root)
    numeric = {c["name"] for c in storage.read_info(root)["schema"]["signals"]
               if c["dtype"].startswith(("float", "int")) and c["name"] not in ("run_id", "axle")}
    for key, names in (("channels", channels), ("label", [label])):
        unknown = [c for c in names if c not in numeric]
        if unknown:
            raise config_error(key, unknown if key == "channels" else label,
                               f"numeric signal columns of {root}: {sorted(numeric)}")
    ids = split_run_ids(root, split)
    T = window_length_samples(root, length_m) if n_samples is None else int(n_samples)
    if T < 1:
        raise config_error("n_samples", n_samples, "a whole number >= 1, or None (from length_m)")
    runs = storage.load_runs(root)
    speeds = dict(zip(runs["run_id"].astype(int), runs["speed_ms"].astype(float)))
    normalization = None
    if normalize:
        stats = storage.read_stats(root)
        source = (stats.get("splits") or {}).get("train", {}).get("columns") or stats["columns"]
        normalization = {c: (float(source[c]["mean"]), float(source[c]["std"])) for c in channels}
    return _Plan(root, channels, label, ids, T, speeds, None if axles is None else [int(a) for a in axles],
                 nan_policy, normalization)


def run_windows(plan: _Plan, rid: int, length_m: float, hop_m: float, dropped: dict[str, int]
                ) -> tuple[np.ndarray, np.ndarray, pd.DataFrame]:
    """The windows of run ``rid`` (one run's signals in memory), normalised as planned."""
    X, y, meta = _run_windows(plan.root, rid, plan.speeds.get(rid, math.nan), length_m, hop_m, plan.channels,
                              plan.label, plan.n_samples, plan.axles, plan.nan_policy, dropped)
    if plan.normalization:
        for k, c in enumerate(plan.channels):
            mean, std = plan.normalization[c]
            X[:, k] = (X[:, k] - np.float32(mean)) / np.float32(std if std > 0 else 1.0)
    return X, y, meta


def windows(root: str | os.PathLike, length_m: float, hop_m: float, channels: Sequence[str] = ("acc_ms2",),
            label: str = "fsim_hz", split: str | Iterable[int] | None = "train", *, n_samples: int | None = None,
            axles: Iterable[int] | None = None, nan_policy: str = "drop", normalize: bool = False) -> Windows:
    """Fixed-size windows of a dataset's signals (see the module docstring).

    ``channels``: signal columns stacked as C; ``label``: the signal column averaged into
    ``y``; ``split``: ``train`` / ``validation`` / ``test`` (``meta/splits.json``), ``all``
    or a list of run ids; ``axles``: restrict the axles (default all). A dataset that is
    being written or did not finish is refused (:func:`check_finished`). Returns :class:`Windows` ``(X, y, groups, meta)``;
    ``meta`` columns: run_id, axle, window, x_start_m, x_end_m, t_start_s, speed_ms,
    label_mean, label_std, label_min, label_max, n_label_nan, and ``meta.attrs``:
    ``n_samples``, ``channels``, ``label``, ``split``, ``dropped``, ``normalization``.
    """
    plan = plan_windows(root, length_m, hop_m, channels, label, split, n_samples=n_samples, axles=axles,
                        nan_policy=nan_policy, normalize=normalize)
    root, channels, T = plan.root, plan.channels, plan.n_samples
    dropped = {"label_nan": 0, "channel_nan": 0, "short": 0}
    parts = [run_windows(plan, rid, length_m, hop_m, dropped) for rid in plan.run_ids]
    if parts:
        X = np.concatenate([p[0] for p in parts])
        y = np.concatenate([p[1] for p in parts])
        meta = pd.concat([p[2] for p in parts], ignore_index=True)
    else:
        X, y = np.empty((0, len(channels), T), np.float32), np.empty(0, np.float32)
        meta = pd.DataFrame({c: pd.Series(dtype=np.int64 if c in ("run_id", "axle", "window", "n_label_nan")
                                          else np.float64) for c in _META_COLUMNS})
    if any(dropped.values()):
        log.info("windows of %s (%s): left out %d with NaN in %s, %d with NaN in a channel, %d too short",
                 root, split, dropped["label_nan"], label, dropped["channel_nan"], dropped["short"])
    meta.attrs.update(n_samples=T, channels=channels, label=label,
                      split=split if isinstance(split, str) else plan.run_ids,
                      length_m=float(length_m), hop_m=float(hop_m), nan_policy=nan_policy, dropped=dropped,
                      normalization=plan.normalization)
    return Windows(np.ascontiguousarray(X, dtype=np.float32), y.astype(np.float32),
                   meta["run_id"].to_numpy(np.int64), meta)

