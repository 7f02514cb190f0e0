"""Drive-by features: windows along the track and spectral features of the axle acceleration.

Only the measured quantities are used as inputs: the axle vertical acceleration
``acc_ms2`` (its time base ``t_s`` and position ``x_m``), the run's train speed
``speed_ms`` from ``runs.parquet`` and the sleeper spacing ``L_sl`` of the dataset config
(``infrastructure.sleeper_spacing_m`` in ``meta/info.json``). Track parameters
(``h_su_m``, ``e_su_pa``, ...) never enter the features; the ground truth (``f1_hz`` or
``fsim_hz``) only gives the label.

Windows
-------
Per run, every axle's signal is cut into windows along the track: ``[x0, x0 + length_m)``
with ``x0 = x_start + k * hop_m``, where ``x_start`` / ``x_end`` bound the stretch of track
covered by *all* axles of the run; so each axle yields the same windows (same ``window``
index, same stretch of track). With ``axle_average`` (default) a sample is one
(run, window): the PSD is averaged over the four axles that passed that stretch (4x the
averaging) and ``axle`` is 0 in the meta table; otherwise a sample is one (run, axle,
window). The label is the mean of the label column over the sample's rows.

Spectrum
--------
1. Sleeper lines: the sleeper-passing excitation is periodic in *position* (period L_sl),
   so per axle window its first ``sleeper_harmonics`` harmonics of ``2 pi x_m / L_sl`` (and
   the mean) are fitted by least squares and subtracted (0: off).
2. PSD: Welch (Hann, ``nperseg`` samples, 50 % overlap, constant detrend, one-sided density
   in (m/s^2)^2/Hz) of each axle window, averaged over the axles.
3. Peak / notch search: the log-PSD smoothed over ``smooth_bins`` bins, bins within
   ``sleeper_mask_hz`` of a sleeper line ``n v / L_sl`` (n = 1..6) excluded.

Feature vector (in this order, see :meth:`FeatureSpec.names`)
--------------------------------------------------------------
* ``logpsd_<lo>_<hi>hz`` (``band_min_hz`` .. ``band_max_hz`` in steps of
  ``band_width_hz``; default 20 bands of 5 Hz over 0-100 Hz): ``log10`` of the band power
  (PSD integrated over the bins with ``lo <= f < hi``) in (m/s^2)^2;
* ``shape_<lo>_<hi>hz`` (``shape_band_hz`` in steps of ``shape_width_hz``; default 36
  bands of 2 Hz over 8-80 Hz: the subgrade peak and notch, and the 55-70 Hz axle/ballast
  mode that moves up with the support stiffness): ``log10`` of the band power divided by
  the power of the whole shape band (spectral shape, independent of the excitation level);
* ``f_peak_hz``: the subgrade peak: in ``peak_band_hz`` (default 12-45 Hz) the bin ``i``
  maximising the drop of the smoothed log-PSD to its deepest bin ``j`` (the anti-resonance)
  with ``notch_ratio[0] < f_j / f_i <= notch_ratio[1]`` (physics baseline's input);
* ``f_notch_hz``: that anti-resonance ``f_j``;
* ``peak_notch_db``: the drop in dB (``10 log10 PSD_i / PSD_j``);
* ``f_centroid_hz``: power-weighted mean frequency of the PSD over ``peak_band_hz``;
* ``log10_rms_ms2``: ``log10`` of the window's RMS acceleration (mean removed; before the
  sleeper lines are removed; RMS over the axles);
* ``speed_ms``: the run's speed (only if ``use_speed``).
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy import signal as sps
from scipy.ndimage import uniform_filter1d
from sklearn.base import BaseEstimator, RegressorMixin

from pipeline.storage import dataset as D

__all__ = [
    "LABELS",
    "FeatureSpec",
    "make_windows",
    "remove_sleeper_lines",
    "window_psd",
    "mean_psd",
    "peak_and_notch",
    "window_features",
    "ok_run_ids",
    "sleeper_spacing_m",
    "build_feature_table",
    "PeakFrequencyRegressor",
]

log = logging.getLogger(__name__)

LABELS = ("f1_hz", "fsim_hz")
_TINY = 1e-30
_SIGNAL_INPUTS = ["axle", "t_s", "x_m", "acc_ms2"]
_N_SLEEPER_LINES = 6  # sleeper lines n v / L_sl masked in the peak / notch search, n = 1..6


# --------------------------------------------------------------------------- config


def _get(cfg: Any, key: str, default: Any = None) -> Any:
    if cfg is None:
        return default
    if isinstance(cfg, Mapping):
        return cfg.get(key, default)
    return getattr(cfg, key, default)


def _pair(value: Any, key: str, lo_min: float = 0.0) -> tuple[float, float]:
    v = tuple(float(x) for x in value)
    if len(v) != 2 or not (lo_min <= v[0] < v[1]):
        raise ValueError(f"features.{key}={list(value)!r}: need [lo, hi] with {lo_min:g} <= lo < hi")
    return v


def _edges(lo: float, hi: float, width: float) -> np.ndarray:
    return lo + width * np.arange(int(round((hi - lo) / width)) + 1)


@dataclass(frozen=True)
class FeatureSpec:
    """Feature settings (config group ``features``), see the module docstring."""

    nperseg: int = 512
    band_min_hz: float = 0.0
    band_max_hz: float = 100.0
    band_width_hz: float = 5.0
    shape_band_hz: tuple[float, float] = (8.0, 80.0)
    shape_width_hz: float = 2.0
    peak_band_hz: tuple[float, float] = (12.0, 45.0)
    notch_ratio: tuple[float, float] = (1.03, 1.4)
    smooth_bins: int = 3
    sleeper_harmonics: int = 6
    sleeper_mask_hz: float = 5.0
    axle_average: bool = True
    use_speed: bool = True

    def __post_init__(self) -> None:
        for key in ("nperseg", "smooth_bins", "sleeper_harmonics"):
            v = getattr(self, key)
            lo = {"nperseg": 16, "smooth_bins": 1, "sleeper_harmonics": 0}[key]
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < lo:
                raise ValueError(f"features.{key}={v!r}: must be an integer >= {lo}")
        for key in ("band_width_hz", "shape_width_hz"):
            if not (getattr(self, key) > 0):
                raise ValueError(f"features.{key}={getattr(self, key)!r}: must be > 0")
        if not (0 <= self.band_min_hz < self.band_max_hz):
            raise ValueError(
                f"features.band_min_hz={self.band_min_hz!r}, features.band_max_hz={self.band_max_hz!r}: "
                "need 0 <= band_min_hz < band_max_hz"
            )
        if not (self.sleeper_mask_hz >= 0):
            raise ValueError(f"features.sleeper_mask_hz={self.sleeper_mask_hz!r}: must be >= 0")
        object.__setattr__(self, "shape_band_hz", _pair(self.shape_band_hz, "shape_band_hz"))
        object.__setattr__(self, "peak_band_hz", _pair(self.peak_band_hz, "peak_band_hz"))
        object.__setattr__(self, "notch_ratio", _pair(self.notch_ratio, "notch_ratio", lo_min=1.0))
        for width, (lo, hi), key in ((self.band_width_hz, (self.band_min_hz, self.band_max_hz), "band_width_hz"),
                                     (self.shape_width_hz, self.shape_band_hz, "shape_width_hz")):
            n = (hi - lo) / width
            if abs(n - round(n)) > 1e-6:
                raise ValueError(
                    f"features.{key}={width!r}: must divide the band {lo:g}-{hi:g} Hz into whole bands"
                )

    @classmethod
    def from_config(cls, cfg: Any) -> "FeatureSpec":
        if cfg is None:
            return cls()
        known = {f for f in cls.__dataclass_fields__}
        keys = list(cfg.keys()) if hasattr(cfg, "keys") else []
        unknown = [k for k in keys if k not in known]
        if unknown:
            raise ValueError(f"features: unknown key(s) {unknown}; allowed: {sorted(known)}")
        kw = {k: _get(cfg, k) for k in keys}
        for k in ("shape_band_hz", "peak_band_hz", "notch_ratio"):
            if k in kw:
                kw[k] = tuple(kw[k])
        return cls(**kw)

    def to_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in ((f, getattr(self, f)) for f in self.__dataclass_fields__)}

    @property
    def band_edges_hz(self) -> np.ndarray:
        return _edges(self.band_min_hz, self.band_max_hz, self.band_width_hz)

    @property
    def shape_edges_hz(self) -> np.ndarray:
        return _edges(*self.shape_band_hz, self.shape_width_hz)

    def names(self) -> list[str]:
        out = []
        for prefix, e in (("logpsd", self.band_edges_hz), ("shape", self.shape_edges_hz)):
            out += [f"{prefix}_{lo:g}_{hi:g}hz" for lo, hi in zip(e[:-1], e[1:])]
        out += ["f_peak_hz", "f_notch_hz", "peak_notch_db", "f_centroid_hz", "log10_rms_ms2"]
        if self.use_speed:
            out.append("speed_ms")
        return out

    def check_sampling(self, fs_hz: float, where: str = "") -> None:
        """Errors for a sampling rate the bands cannot be resolved with."""
        nyq = fs_hz / 2.0
        hi = max(self.band_max_hz, self.shape_band_hz[1], self.peak_band_hz[1] * self.notch_ratio[1])
        if hi > nyq:
            raise ValueError(
                f"features.band_max_hz={self.band_max_hz:g} / shape_band_hz={list(self.shape_band_hz)} / "
                f"peak_band_hz={list(self.peak_band_hz)} x notch_ratio: up to {hi:g} Hz, above the Nyquist "
                f"frequency {nyq:g} Hz{where}; allowed: <= {nyq:g}"
            )
        df = fs_hz / self.nperseg
        for key in ("band_width_hz", "shape_width_hz"):
            if getattr(self, key) < df:
                raise ValueError(
                    f"features.{key}={getattr(self, key):g}: narrower than the PSD resolution "
                    f"fs/nperseg = {df:.3g} Hz{where}; raise features.nperseg or widen the bands"
                )


# --------------------------------------------------------------------------- windows


def make_windows(signals: pd.DataFrame, length_m: float, hop_m: float) -> pd.DataFrame:
    """Windows along the track of every (run, axle) block of ``signals``.

    ``signals`` holds tidy rows (``axle``, ``x_m``, optionally ``run_id``) sorted by run,
    axle and time, as :func:`pipeline.dataset.load` returns them; ``x_m`` must not decrease
    within an axle. Returns one row per (run, axle, window) with ``run_id``, ``axle``,
    ``window`` (index along the run, common to all axles), ``x_start_m``, ``x_end_m`` and
    ``row_start`` / ``row_stop``: the half-open positional row range in ``signals`` of the
    samples with ``x_start_m <= x_m < x_end_m``.
    """
    length_m = float(length_m)
    hop_m = float(hop_m)
    if not (math.isfinite(length_m) and length_m > 0):
        raise ValueError(f"window.length_m={length_m!r}: must be a finite length > 0 m")
    if not (math.isfinite(hop_m) and hop_m > 0):
        raise ValueError(f"window.hop_m={hop_m!r}: must be a finite step > 0 m")
    for c in ("axle", "x_m"):
        if c not in signals.columns:
            raise ValueError(f"make_windows: signals need column {c!r}; got {list(signals.columns)}")
    n = len(signals)
    run = signals["run_id"].to_numpy() if "run_id" in signals.columns else np.zeros(n, dtype=np.int64)
    axle = signals["axle"].to_numpy()
    x = signals["x_m"].to_numpy(dtype=np.float64)
    key_change = np.flatnonzero((run[1:] != run[:-1]) | (axle[1:] != axle[:-1])) + 1
    starts = np.concatenate([[0], key_change]) if n else np.empty(0, dtype=np.int64)
    stops = np.concatenate([key_change, [n]]) if n else np.empty(0, dtype=np.int64)
    blocks = list(zip(starts.tolist(), stops.tolist()))
    seen: set[tuple[int, int]] = set()
    for a, b in blocks:
        k = (int(run[a]), int(axle[a]))
        if k in seen:
            raise ValueError(f"make_windows: signals of run {k[0]} axle {k[1]} are not contiguous; sort by run_id, axle, t_s")
        seen.add(k)
        if b - a > 1 and np.any(np.diff(x[a:b]) < 0):
            raise ValueError(f"make_windows: x_m decreases along run {k[0]} axle {k[1]}; sort by t_s (train must run forward)")

    rows = []
    by_run: dict[int, list[tuple[int, int]]] = {}
    for a, b in blocks:
        by_run.setdefault(int(run[a]), []).append((a, b))
    tol = 1e-9 * max(1.0, length_m)
    for rid, rblocks in by_run.items():
        x_start = max(x[a] for a, b in rblocks)
        x_end = min(x[b - 1] for a, b in rblocks)
        span = x_end - x_start
        if length_m > span + tol:
            raise ValueError(
                f"window.length_m={length_m:g} is longer than run {rid}: the track covered by all its "
                f"axles is {max(span, 0.0):.3f} m (x_m {x_start:.3f}..{x_end:.3f}); allowed: "
                f"0 < window.length_m <= {max(span, 0.0):.3f}"
            )
        n_win = int(math.floor((span - length_m + tol) / hop_m)) + 1
        x0 = x_start + hop_m * np.arange(n_win)
        x1 = x0 + length_m
        for a, b in rblocks:
            xa = x[a:b]
            r0 = a + np.searchsorted(xa, x0, side="left")
            r1 = a + np.searchsorted(xa, x1, side="left")
            # the last window ends exactly at the span's end: include that final sample
            r1 = np.where(x1 >= x_end - tol, np.maximum(r1, a + np.searchsorted(xa, x1, side="right")), r1)
            rows.append(pd.DataFrame({
                "run_id": np.full(n_win, rid, dtype=np.int64),
                "axle": np.full(n_win, int(axle[a]), dtype=np.int64),
                "window": np.arange(n_win, dtype=np.int64),
                "x_start_m": x0, "x_end_m": x1,
                "row_start": r0.astype(np.int64), "row_stop": r1.astype(np.int64),
            }))
    if not rows:
        return pd.DataFrame({c: np.empty(0, dtype=np.int64 if c not in ("x_start_m", "x_end_m") else np.float64)
                             for c in ("run_id", "axle", "window", "x_start_m", "x_end_m", "row_start", "row_stop")})
    return pd.concat(rows, ignore_index=True)


# -------------------------------------------------------------------------- features


def remove_sleeper_lines(acc: np.ndarray, x_m: np.ndarray, spacing_m: float, n_harmonics: int) -> np.ndarray:
    """``acc`` minus its least-squares fit by the mean and ``n_harmonics`` harmonics of
    ``2 pi x_m / spacing_m`` (the sleeper-passing excitation is periodic in position)."""
    acc = np.asarray(acc, dtype=np.float64)
    if n_harmonics <= 0:
        return acc
    phase = 2.0 * np.pi * np.asarray(x_m, dtype=np.float64) / float(spacing_m)
    n = np.arange(1, n_harmonics + 1)
    basis = np.column_stack([np.ones_like(phase), np.cos(np.outer(phase, n)), np.sin(np.outer(phase, n))])
    coef, *_ = np.linalg.lstsq(basis, acc, rcond=None)
    return acc - basis @ coef


def window_psd(acc: np.ndarray, fs_hz: float, nperseg: int = 512) -> tuple[np.ndarray, np.ndarray]:
    """Welch PSD (Hann, 50 % overlap, constant detrend, one-sided density) of one window."""
    acc = np.asarray(acc, dtype=np.float64)
    if acc.ndim != 1:
        raise ValueError(f"window_psd: acc must be 1-D, got shape {acc.shape}")
    if acc.size < nperseg:
        raise ValueError(f"window_psd: window has {acc.size} samples, fewer than features.nperseg={nperseg}")
    return sps.welch(acc, fs=fs_hz, window="hann", nperseg=nperseg, noverlap=nperseg // 2,
                     detrend="constant", scaling="density")


def _as_list(a: Any) -> list[np.ndarray]:
    if isinstance(a, np.ndarray) and a.ndim == 1:
        return [a]
    return [np.asarray(s, dtype=np.float64) for s in a]


def mean_psd(accs: np.ndarray | Sequence[np.ndarray], fs_hz: float, spec: FeatureSpec,
             x_m: np.ndarray | Sequence[np.ndarray] | None = None,
             sleeper_spacing_m: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """PSD of one window averaged over its axle segments ``accs`` (one 1-D array or a list),
    each with its sleeper lines removed first when ``x_m`` and ``sleeper_spacing_m`` are given."""
    segs = _as_list(accs)
    xs = _as_list(x_m) if x_m is not None else [None] * len(segs)
    psds = []
    for acc, x in zip(segs, xs):
        if x is not None and sleeper_spacing_m:
            acc = remove_sleeper_lines(acc, x, sleeper_spacing_m, spec.sleeper_harmonics)
        f, p = window_psd(acc, fs_hz, spec.nperseg)
        psds.append(p)
    return f, np.mean(psds, axis=0)


def _sleeper_mask(f: np.ndarray, spec: FeatureSpec, speed_ms: float | None, spacing_m: float | None) -> np.ndarray:
    keep = np.ones(f.size, dtype=bool)
    if speed_ms and spacing_m and spec.sleeper_mask_hz > 0 and math.isfinite(speed_ms):
        for n in range(1, _N_SLEEPER_LINES + 1):
            keep &= np.abs(f - n * speed_ms / spacing_m) > spec.sleeper_mask_hz
    return keep


def peak_and_notch(f: np.ndarray, p: np.ndarray, spec: FeatureSpec, speed_ms: float | None = None,
                   sleeper_spacing_m: float | None = None) -> tuple[float, float, float]:
    """(f_peak_hz, f_notch_hz, peak_notch_db): the subgrade peak and the anti-resonance above it.

    Over the smoothed log-PSD (sleeper lines masked), the peak bin ``i`` in
    ``spec.peak_band_hz`` and notch bin ``j`` with ``notch_ratio[0] < f_j/f_i <= notch_ratio[1]``
    that maximise ``log PSD_i - log PSD_j``. Without any admissible pair: the band's maximum,
    the notch at ``notch_ratio[1]`` times it and 0 dB.
    """
    logp = np.log10(np.asarray(p, dtype=np.float64) + _TINY)
    if spec.smooth_bins > 1:
        logp = uniform_filter1d(logp, spec.smooth_bins, mode="nearest")
    keep = _sleeper_mask(f, spec, speed_ms, sleeper_spacing_m)
    lo, hi = spec.peak_band_hz
    cand = np.flatnonzero((f >= lo) & (f <= hi) & keep)
    if cand.size == 0:
        cand = np.flatnonzero((f >= lo) & (f <= hi))
    if cand.size == 0:
        raise ValueError(f"features.peak_band_hz={list(spec.peak_band_hz)}: no PSD bin inside the band")
    r0, r1 = spec.notch_ratio
    masked = np.where(keep, logp, np.inf)
    best = (-np.inf, 0, 0)
    for i in cand:
        js = np.flatnonzero((f > r0 * f[i]) & (f <= r1 * f[i]))
        if js.size == 0:
            continue
        j = int(js[np.argmin(masked[js])])
        drop = logp[i] - masked[j]
        if drop > best[0]:
            best = (drop, int(i), j)
    if not math.isfinite(best[0]):
        i = int(cand[np.argmax(logp[cand])])
        return float(f[i]), float(r1 * f[i]), 0.0
    return float(f[best[1]]), float(f[best[2]]), float(10.0 * best[0])


def _band_powers(f: np.ndarray, p: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """PSD integrated over the bins with ``lo <= f < hi`` of each band."""
    idx = np.searchsorted(edges, f, side="right") - 1
    valid = (idx >= 0) & (idx < edges.size - 1)
    return np.bincount(idx[valid], weights=p[valid], minlength=edges.size - 1) * float(f[1] - f[0])


def window_features(acc: np.ndarray | Sequence[np.ndarray], fs_hz: float, spec: FeatureSpec | None = None,
                    speed_ms: float | None = None, x_m: np.ndarray | Sequence[np.ndarray] | None = None,
                    sleeper_spacing_m: float | None = None) -> np.ndarray:
    """Feature vector of one window (see the module docstring for the names).

    ``acc``: the window's acceleration, one 1-D array or one per axle (the PSD is averaged
    over them); ``x_m`` the matching positions (needed to remove the sleeper lines, with
    ``sleeper_spacing_m``). Returns a float64 array of length ``len(spec.names())``;
    ``speed_ms`` is required when ``spec.use_speed``.
    """
    spec = spec or FeatureSpec()
    segs = _as_list(acc)
    f, p = mean_psd(segs, fs_hz, spec, x_m, sleeper_spacing_m)
    logbands = np.log10(_band_powers(f, p, spec.band_edges_hz) + _TINY)
    shape = _band_powers(f, p, spec.shape_edges_hz)
    shape = np.log10((shape + _TINY) / (shape.sum() + _TINY))
    f_peak, f_notch, drop_db = peak_and_notch(f, p, spec, speed_ms, sleeper_spacing_m)
    lo, hi = spec.peak_band_hz
    sel = (f >= lo) & (f <= hi)
    ps = p[sel]
    centroid = float(np.sum(f[sel] * ps) / np.sum(ps)) if np.sum(ps) > 0 else 0.5 * (lo + hi)
    rms = math.sqrt(np.mean([np.var(s) for s in segs]))
    feats = [*logbands, *shape, f_peak, f_notch, drop_db, centroid, math.log10(rms + _TINY)]
    if spec.use_speed:
        if speed_ms is None or not math.isfinite(speed_ms):
            raise ValueError("window_features: speed_ms is required with features.use_speed=true")
        feats.append(float(speed_ms))
    return np.asarray(feats, dtype=np.float64)


# ----------------------------------------------------------------------- whole dataset


def ok_run_ids(root: str | os.PathLike) -> tuple[list[int], pd.DataFrame]:
    """Complete runs with status 'ok' (sorted) and the runs table. Errors name the path."""
    r = Path(root)
    if not r.is_dir():
        raise FileNotFoundError(f"dataset folder not found: {r} (set dataset_dir=<path of a generated dataset>)")
    try:
        D.read_info(r)
    except D.NotADatasetError as exc:
        raise D.NotADatasetError(f"{exc}; dataset_dir must point at a folder written by pipeline.generate") from exc
    runs = D.load_runs(r)
    done = D.completed_run_ids(r)
    ok = sorted(int(i) for i in runs.loc[runs["status"] == "ok", "run_id"] if int(i) in done)
    return ok, runs


def sleeper_spacing_m(root: str | os.PathLike) -> float:
    """The dataset's sleeper spacing L_sl: ``config.infrastructure.sleeper_spacing_m`` of
    ``meta/info.json`` (error naming the file when it is missing)."""
    info = D.read_info(Path(root))
    v = ((info.get("config") or {}).get("infrastructure") or {}).get("sleeper_spacing_m")
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not (v > 0):
        raise ValueError(f"{Path(root) / 'meta' / 'info.json'}: config.infrastructure.sleeper_spacing_m={v!r} "
                         "must be a spacing > 0 m (needed to remove and mask the sleeper-passing lines)")
    return float(v)


def _sampling_rate(t: np.ndarray) -> float:
    dt = np.diff(t)
    dt = dt[dt > 0]
    if dt.size == 0:
        raise ValueError("cannot determine the sampling rate: t_s does not increase")
    return float(1.0 / np.median(dt))


def _run_features(root: str, rid: int, speed_ms: float, label: str, gt_cols: list[str],
                  length_m: float, hop_m: float, spec: FeatureSpec, spacing_m: float
                  ) -> tuple[np.ndarray, np.ndarray, pd.DataFrame, int]:
    from threadpoolctl import threadpool_limits

    # many tiny least-squares fits: a threaded BLAS only adds overhead (~40x on a busy machine)
    with threadpool_limits(limits=1, user_api="blas"):
        return _run_features_1(root, rid, speed_ms, label, gt_cols, length_m, hop_m, spec, spacing_m)


def _run_features_1(root: str, rid: int, speed_ms: float, label: str, gt_cols: list[str],
                    length_m: float, hop_m: float, spec: FeatureSpec, spacing_m: float
                    ) -> tuple[np.ndarray, np.ndarray, pd.DataFrame, int]:
    cols = list(dict.fromkeys(_SIGNAL_INPUTS + [label, *gt_cols]))
    sig = D.load(root, run_ids=[rid], columns=cols)
    if sig.empty:
        raise ValueError(f"run {rid} of {root} has no signal rows")
    win = make_windows(sig, length_m, hop_m)
    t = sig["t_s"].to_numpy(np.float64)
    x = sig["x_m"].to_numpy(np.float64)
    a0, b0 = int(win["row_start"].iloc[0]), int(win["row_stop"].iloc[0])
    fs = _sampling_rate(t[a0:b0])
    spec.check_sampling(fs, f" (run {rid}, fs = {fs:g} Hz)")
    if not math.isfinite(speed_ms):  # fall back to the measured position track
        speed_ms = float(np.polyfit(t[a0:b0], x[a0:b0], 1)[0])
    counts = (win["row_stop"] - win["row_start"]).to_numpy()
    if counts.min() < spec.nperseg:
        raise ValueError(
            f"window.length_m={length_m:g}: windows of run {rid} hold only {int(counts.min())} samples "
            f"(fs = {fs:g} Hz, speed {speed_ms:.3g} m/s), fewer than features.nperseg={spec.nperseg}; "
            f"allowed: window.length_m >= {spec.nperseg / fs * speed_ms:.3g} m or a smaller nperseg"
        )
    acc = sig["acc_ms2"].to_numpy(np.float64)
    gts = {c: sig[c].to_numpy(np.float64) for c in dict.fromkeys([label, *gt_cols])}
    win["n_samples"] = counts
    # one sample per (window) with axle 0, or per (axle, window)
    samples = ([(0, w) for _, w in win.groupby("window", sort=True)] if spec.axle_average
               else [(int(r.axle), win.iloc[[k]]) for k, r in enumerate(win.itertuples())])
    X, y, rows = [], [], []
    n_bad = 0
    for axle, w in samples:
        spans = [slice(a, b) for a, b in zip(w["row_start"].to_numpy(), w["row_stop"].to_numpy())]
        segs = [acc[s] for s in spans]
        lab = np.concatenate([gts[label][s] for s in spans])
        if not (all(np.all(np.isfinite(s)) for s in segs) and np.all(np.isfinite(lab))):
            n_bad += 1
            continue
        X.append(window_features(segs, fs, spec, speed_ms, [x[s] for s in spans], spacing_m))
        y.append(float(np.mean(lab)))
        row = {"run_id": rid, "axle": axle, "window": int(w["window"].iloc[0]),
               "x_start_m": float(w["x_start_m"].iloc[0]), "x_end_m": float(w["x_end_m"].iloc[0]),
               "n_samples": int(w["n_samples"].sum())}
        for c in gt_cols:
            v = np.concatenate([gts[c][s] for s in spans])
            row[f"{c}_mean"] = float(np.nanmean(v)) if np.any(np.isfinite(v)) else math.nan
        rows.append(row)
    meta = pd.DataFrame(rows, columns=["run_id", "axle", "window", "x_start_m", "x_end_m", "n_samples",
                                       *[f"{c}_mean" for c in gt_cols]])
    meta = meta.astype({"run_id": np.int64, "axle": np.int64, "window": np.int64, "n_samples": np.int64})
    meta["fs_hz"] = fs
    meta["speed_ms"] = speed_ms
    d = len(spec.names())
    return (np.asarray(X, dtype=np.float64).reshape(-1, d), np.asarray(y, dtype=np.float64), meta, n_bad)


def build_feature_table(root: str | os.PathLike, cfg: Any, run_ids: list[int] | None = None
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, pd.DataFrame]:
    """Feature table of a dataset, read through :func:`pipeline.dataset.load` one run at a time.

    ``cfg`` provides ``label`` (``f1_hz`` or ``fsim_hz``), ``window.length_m``,
    ``window.hop_m``, ``features`` (:class:`FeatureSpec` keys) and optionally ``n_jobs``.
    ``run_ids`` defaults to the complete runs with status 'ok'. Returns ``X`` (n_samples x
    n_features, float64), ``y`` (sample mean of the label), ``groups`` (run id per sample)
    and ``meta`` (one row per sample: run_id, axle (0: mean over the axles), window,
    x_start_m, x_end_m, n_samples, fs_hz, speed_ms, and ``<gt>_mean`` for each ground-truth
    column present).
    """
    from joblib import Parallel, delayed

    label = _get(cfg, "label", "f1_hz")
    if label not in LABELS:
        raise ValueError(f"label={label!r}: unknown label; allowed: {list(LABELS)}")
    win_cfg = _get(cfg, "window")
    length_m = float(_get(win_cfg, "length_m", 50.0))
    hop_m = float(_get(win_cfg, "hop_m", 25.0))
    spec = FeatureSpec.from_config(_get(cfg, "features"))
    n_jobs = int(_get(cfg, "n_jobs", 1) or 1)
    root = str(Path(root))
    ok, runs = ok_run_ids(root)
    spacing = sleeper_spacing_m(root)
    ids = ok if run_ids is None else [int(i) for i in run_ids]
    if not ids:
        raise ValueError(f"dataset {root} has no complete run with status 'ok'")
    schema_cols = set(D.load(root, run_ids=[ids[0]], axles=[], columns=None).columns)
    if label not in schema_cols:
        raise ValueError(f"label={label!r}: column not in the signals of {root}; available: {sorted(schema_cols)}")
    gt_cols = [c for c in LABELS if c in schema_cols]
    speeds = dict(zip(runs["run_id"].astype(int), runs["speed_ms"].astype(float)))

    jobs = (delayed(_run_features)(root, rid, speeds.get(rid, math.nan), label, gt_cols, length_m, hop_m, spec,
                                   spacing)
            for rid in ids)
    results = []
    step = max(1, len(ids) // 10)
    for k, res in enumerate(Parallel(n_jobs=n_jobs, return_as="generator")(jobs), start=1):
        results.append(res)
        if k % step == 0 or k == len(ids):
            log.info("features: %d/%d runs, %d samples so far", k, len(ids), sum(len(r[1]) for r in results))
    n_bad = sum(r[3] for r in results)
    if n_bad:
        log.warning("features: dropped %d sample(s) with non-finite acceleration or label", n_bad)
    X = np.concatenate([r[0] for r in results], axis=0)
    y = np.concatenate([r[1] for r in results])
    meta = pd.concat([r[2] for r in results], ignore_index=True)
    groups = meta["run_id"].to_numpy(np.int64)
    return X, y, groups, meta


# ------------------------------------------------------------------ physics baseline


class PeakFrequencyRegressor(RegressorMixin, BaseEstimator):
    """Physics baseline: the prediction is the spectral-peak feature (column ``column``,
    ``f_peak_hz``), optionally calibrated by a straight line fitted on the training data.

    Lives here (not in :mod:`pipeline.train`, which runs as ``__main__``) so that pickled
    models refer to an importable module."""

    def __init__(self, column: int = 0, calibrate: bool = True):
        self.column = column
        self.calibrate = calibrate

    def fit(self, X, y):
        x = np.asarray(X, dtype=np.float64)[:, self.column]
        y = np.asarray(y, dtype=np.float64)
        if self.calibrate and x.size >= 2 and np.ptp(x) > 0:
            self.slope_, self.intercept_ = (float(v) for v in np.polyfit(x, y, 1))
        elif self.calibrate:
            self.slope_, self.intercept_ = 0.0, float(np.mean(y))
        else:
            self.slope_, self.intercept_ = 1.0, 0.0
        self.n_features_in_ = np.asarray(X).shape[1]
        return self

    def predict(self, X):
        x = np.asarray(X, dtype=np.float64)[:, self.column]
        return self.slope_ * x + self.intercept_
