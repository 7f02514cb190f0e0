"""Change detection on repeated passages, the estimates: per passage and window along the track,
an estimate whose fall tells a loss of subgrade stiffness (``python -m pipeline.detect``,
docs/fleet.md; the detector is :mod:`pipeline.detection.detector`).

``estimator``: f1 [Hz] from the model of ``pipeline.train`` (``model``, its own window and
features), the spectral subgrade peak ``f_peak_hz`` of :mod:`pipeline.learning.features`
(``peak``), the true f1 (``label``, an oracle that checks the detector itself); or (``shift``,
the default) the frequency ratio by which the window's spectrum moved against the track's
baseline spectrum there: the log-PSD of the axle box (``features.mean_psd``: sleeper lines
removed, averaged over the axles) on a log-frequency grid over ``shift.band_hz``, detrended,
against the mean of the baseline passages (a baseline passage against the mean of the
others, so that its spread is the noise of a new passage); the lag of the largest normalized
cross-correlation (parabolic refinement) is ln of the ratio. The windows of one track are
matched between passages by their start on the window grid. Each row carries the labels
(window means of ``e_su_change`` and ``f1_hz`` of ``profiles/``) for the evaluation.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline import storage
from pipeline.detection.config import ShiftConfig
from pipeline.config.checks import config_error
from pipeline.learning.estimators import predict
from pipeline.learning.feature_table import build_feature_table, sleeper_spacing_m
from pipeline.learning.features import FeatureSpec, mean_psd
from pipeline.learning.windows import WindowConfig, make_windows

__all__ = ["SECTION", "check_fleet", "window_spectra", "spectral_shifts", "passage_estimates"]

#: a section: one window of one track
SECTION = ["track_id", "window"]


def check_fleet(root: Path, key: str) -> pd.DataFrame:
    """The passages of a fleet dataset (error naming ``key`` otherwise)."""
    if not (root / storage.columns.INFO_RELPATH).is_file():
        raise config_error(key, str(root), "a dataset of repeated passages written by pipeline.generate "
                           "(make dataset ARGS=\"dataset=fleet_small ...\", docs/fleet.md); no such dataset")
    try:
        runs = storage.passages(root)
    except ValueError as exc:
        raise config_error(key, str(root), str(exc)) from None
    if runs.empty:
        raise config_error(key, str(root), "a dataset with complete passages; it has none")
    return runs


def _label_windows(root: Path, meta: pd.DataFrame) -> dict[str, np.ndarray]:
    """Window means of the labels ``e_su_change`` and ``f1_hz`` of ``profiles/``, per row of ``meta``."""
    prof = storage.load_profiles(root, run_ids=sorted(meta["run_id"].unique()), columns=["e_su_change", "f1_hz"])
    out = {name: np.full(len(meta), np.nan) for name in ("e_su_change", "f1_hz")}
    grid = {rid: p for rid, p in prof.groupby("run_id")}
    for rid, rows in meta.groupby("run_id").indices.items():
        p = grid[rid]
        x = p["x_m"].to_numpy()
        lo = np.searchsorted(x, meta["x_start_m"].to_numpy()[rows], side="left")
        hi = np.searchsorted(x, meta["x_end_m"].to_numpy()[rows], side="left")
        for name, values in out.items():
            total = np.concatenate([[0.0], np.cumsum(p[name].to_numpy(float))])
            values[rows] = (total[hi] - total[lo]) / np.maximum(hi - lo, 1)
    return out


def _run_spectra(root: str, rid: int, window: WindowConfig, spec: FeatureSpec, spacing_m: float,
                 grid_hz: np.ndarray) -> list[dict]:
    from threadpoolctl import threadpool_limits

    sig = storage.load(root, run_ids=[rid], columns=["x_m", "acc_ms2"])
    win = make_windows(sig, window.length_m, window.hop_m)
    acc, x = sig["acc_ms2"].to_numpy(np.float64), sig["x_m"].to_numpy(np.float64)
    fs_hz = storage.columns.sample_rate_hz(sig["t_s"].to_numpy()[: min(len(sig), 1000)])
    rows = []
    with threadpool_limits(limits=1, user_api="blas"):  # many small fits: a threaded BLAS only adds overhead
        for w, g in win.groupby("window", sort=True):
            spans = [slice(a, b) for a, b in zip(g["row_start"].to_numpy(), g["row_stop"].to_numpy())]
            f, p = mean_psd([acc[s] for s in spans], fs_hz, spec, [x[s] for s in spans], spacing_m)
            log_psd = np.interp(np.log(grid_hz), np.log(f[1:]), np.log(p[1:] + 1e-30))
            rows.append({"run_id": rid, "x_start_m": float(g["x_start_m"].iloc[0]),
                         "x_end_m": float(g["x_end_m"].iloc[0]), "log_psd": log_psd})
    return rows


def window_spectra(root: str | os.PathLike, run_ids: list[int], window: WindowConfig, shift: ShiftConfig,
                   n_jobs: int = 1) -> tuple[pd.DataFrame, np.ndarray]:
    """Per (run, window): the axle-box log-PSD (``features.mean_psd``, sleeper lines removed,
    averaged over the axles) on a log-frequency grid over ``shift.band_hz``; and the grid [Hz]."""
    from joblib import Parallel, delayed

    grid_hz = np.exp(np.linspace(*np.log(shift.band_hz), shift.n_points))
    spec = FeatureSpec(nperseg=shift.nperseg, sleeper_harmonics=shift.sleeper_harmonics)
    spacing = sleeper_spacing_m(root)
    jobs = (delayed(_run_spectra)(str(root), rid, window, spec, spacing, grid_hz) for rid in run_ids)
    rows = [row for result in Parallel(n_jobs=n_jobs)(jobs) for row in result]
    return pd.DataFrame(rows), grid_hz


def _detrended(log_psd: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``log_psd`` less its straight-line fit in ln f (the excitation's slope, which moves with speed)."""
    design = np.vstack([np.ones_like(u), u - u.mean()]).T
    return log_psd - design @ np.linalg.lstsq(design, log_psd, rcond=None)[0]


def spectral_shifts(log_psd: np.ndarray, template: np.ndarray, du: float, max_fall: float,
                    max_rise: float) -> np.ndarray:
    """ln of the frequency ratio by which each row of ``log_psd`` (n x m, on a log-frequency
    grid of step ``du``) moved against ``template`` (m): the lag of the largest normalized
    cross-correlation of the detrended curves, refined by a parabola through its neighbours."""
    u = du * np.arange(template.size)
    tmpl = _detrended(template, u)
    lags = np.arange(-int(round(max_fall / du)), int(round(max_rise / du)) + 1)
    out = np.empty(log_psd.shape[0])
    for k, row in enumerate(log_psd):
        a = _detrended(row, u)
        score = np.empty(lags.size)
        for j, lag in enumerate(lags):  # a moved down by |lag| steps: a(u) ~ template(u - lag du)
            x1, x2 = (a[lag:], tmpl[: tmpl.size - lag]) if lag >= 0 else (a[:lag], tmpl[-lag:])
            x1, x2 = x1 - x1.mean(), x2 - x2.mean()
            score[j] = x1 @ x2 / math.sqrt((x1 @ x1) * (x2 @ x2) + 1e-300)
        i = int(np.argmax(score))
        refine = 0.0
        if 0 < i < lags.size - 1:
            y0, y1, y2 = score[i - 1: i + 2]
            curvature = y0 - 2.0 * y1 + y2
            refine = 0.5 * (y0 - y2) / curvature if curvature < 0 else 0.0
        out[k] = (lags[i] + refine) * du
    return out


def passage_estimates(root: str | os.PathLike, estimator: str, window: WindowConfig, model_path: str | None = None,
                      n_jobs: int = 1, key: str = "dataset_dir", baseline_passages: int = 4,
                      shift: ShiftConfig | None = None) -> pd.DataFrame:
    """One row per (passage, window): ``run_id, track_id, passage, passage_time_days, window,
    x_start_m, x_end_m, vehicle_name, speed_kmh, estimate`` (f1 [Hz], or for ``shift`` the
    frequency ratio against the first ``baseline_passages``) and the labels ``change`` (window
    mean of ``e_su_change``) and ``f1_hz``. ``window`` is the grid of ``shift``, ``peak`` and
    ``label``; a model uses its own. Windows present in every passage of their track only."""
    root = Path(root)
    runs = check_fleet(root, key)
    if estimator == "shift":
        shift = shift or ShiftConfig()
        meta, grid_hz = window_spectra(root, runs["run_id"].tolist(), window, shift, n_jobs)
        meta = meta.merge(runs[["run_id", "track_id", "passage"]], on="run_id")
        meta["window"] = np.round(meta["x_start_m"] / window.hop_m).astype(np.int64)
        du = float(np.log(grid_hz[1] / grid_hz[0]))
        meta["estimate"] = np.nan
        for _, rows in meta.groupby(SECTION).indices.items():
            spectra = np.stack(meta["log_psd"].to_numpy()[rows])
            base = np.flatnonzero(meta["passage"].to_numpy()[rows] < baseline_passages)
            if base.size < 2:
                continue
            ln_ratio = spectral_shifts(spectra, spectra[base].mean(axis=0), du, shift.max_fall, shift.max_rise)
            for i in base:  # a baseline passage against the others' template: its spread is the honest noise
                others = spectra[base[base != i]].mean(axis=0)
                ln_ratio[i] = spectral_shifts(spectra[i:i + 1], others, du, shift.max_fall, shift.max_rise)[0]
            meta.loc[meta.index[rows], "estimate"] = np.exp(ln_ratio)
        meta = meta.drop(columns=["log_psd", "track_id", "passage"])
    elif estimator == "model":
        from pipeline.learning.bundle import bundle_specs, load_bundle

        bundle = load_bundle(model_path, "model_path")
        window, spec = bundle_specs(bundle, "model_path", str(model_path))
        label = bundle["label"]
    else:  # peak, label: the PSD settings of the shift estimator
        shift = shift or ShiftConfig()
        spec, label = FeatureSpec(nperseg=shift.nperseg, sleeper_harmonics=shift.sleeper_harmonics), "f1_hz"
    if estimator != "shift":
        X, y, _, meta = build_feature_table(root, label, window, spec, run_ids=runs["run_id"].tolist(),
                                            n_jobs=n_jobs)
        if estimator == "model":
            meta["estimate"] = predict(bundle["pipeline"], X, meta, root, window, label)
        elif estimator == "peak":
            meta["estimate"] = X[:, spec.names().index("f_peak_hz")]
        else:
            meta["estimate"] = y
    meta = meta.merge(runs[["run_id", "track_id", "passage", "passage_time_days", "vehicle_name", "speed_kmh"]],
                      on="run_id").reset_index(drop=True)
    meta["window"] = np.round(meta["x_start_m"] / window.hop_m).astype(np.int64)  # the grid index along the track
    meta = meta.reset_index(drop=True)
    labels = _label_windows(root, meta)
    meta["change"], meta["f1_hz"] = labels["e_su_change"], labels["f1_hz"]
    n_passages = meta.groupby("track_id")["passage"].transform("nunique")
    complete = meta.groupby(SECTION)["passage"].transform("nunique") == n_passages
    meta = meta[complete & (meta["estimate"] > 0)]
    columns = ["run_id", "track_id", "passage", "passage_time_days", "window", "x_start_m", "x_end_m",
               "vehicle_name", "speed_kmh", "estimate", "change", "f1_hz"]
    return meta[columns].sort_values(["track_id", "passage", "window"], ignore_index=True)
