"""Scoring saved models on a dataset's windows and writing the evaluation folder (shared by
``python -m pipeline.evaluate`` and the test-dataset report of ``python -m pipeline.train``).

The folder (written inside :func:`pipeline.storage.atomic.atomic_dir` by the caller)::

    report.json            the caller's report (dataset, models, scores per model: overall,
                           observable / not observable, by label band), the figures' names
    predictions.parquet    one row per window: meta columns, y_true, observable, pred_<model>
    pred_vs_true.png, error_vs_true.png   every model; crosses: label not observable
    error_along_x.png      a few runs (best, median, worst MAE of the main model) along the track
    error_by_band.png      MAE per band of the true label, every model
    psd_windows.png        the PSD of a few windows spread over the label range
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipeline.learning.estimators import predict_all
from pipeline.learning.intervals import ConformalBands, coverage_report
from pipeline.learning.feature_table import build_feature_table
from pipeline.learning.features import FeatureSpec
from pipeline.learning.plots import plot_along_x, plot_band_errors, plot_psd_windows, plot_scatter
from pipeline.support.strict_json import json_text
from pipeline.learning.scoring import observable_mask, score

__all__ = ["FIGURES", "score_models", "score_dataset", "log_scores", "runs_to_plot", "write_evaluation"]

log = logging.getLogger(__name__)

FIGURES = ("pred_vs_true.png", "error_vs_true.png", "error_along_x.png", "error_by_band.png", "psd_windows.png")


def score_models(models: Mapping[str, Any], X: np.ndarray, y: np.ndarray, meta: pd.DataFrame,
                 band_width_hz: float, root: Path, window: Any, label: str) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
    """(predictions, :func:`~pipeline.learning.scoring.score` of each) of every fitted model
    on the feature-table rows ``X`` / ``meta`` of ``root`` (window models read their windows)."""
    obs = observable_mask(meta)
    preds = predict_all(models, X, meta, root, window, label)
    return preds, {n: score(y, p, obs, band_width_hz) for n, p in preds.items()}


def score_dataset(models: Mapping[str, Any], root: Path, label: str, window: Any, spec: FeatureSpec,
                  run_ids: list[int], n_jobs: int, band_width_hz: float) -> dict[str, Any]:
    """The feature table of the runs ``run_ids`` of ``root`` and :func:`score_models` on it:
    ``X``, ``y``, ``groups``, ``meta`` (with a ``label`` column = ``y``), ``preds``, ``scores``
    and ``obs`` (:func:`~pipeline.learning.scoring.observable_mask`)."""
    X, y, groups, meta = build_feature_table(root, label, window, spec, run_ids=run_ids, n_jobs=n_jobs)
    meta["label"] = y
    preds, scores = score_models(models, X, y, meta, band_width_hz, root, window, label)
    return {"X": X, "y": y, "groups": groups, "meta": meta, "preds": preds, "scores": scores,
            "obs": observable_mask(meta)}


def log_scores(scores: Mapping[str, dict], where: str) -> None:
    """One log line per model: MAE, RMSE and R2 on ``where``, and on its observable windows."""
    for n, s in scores.items():
        o, ob = s["overall"], s["observable"]
        log.info("%-20s %s: MAE %.3f Hz  RMSE %.3f Hz  R2 %s%s", n, where, o["mae_hz"], o["rmse_hz"],
                 "n/a" if o["r2"] is None else f"{o['r2']:.3f}",
                 "" if not ob or ob["r2"] is None else f"  (observable: R2 {ob['r2']:.3f}, MAE {ob['mae_hz']:.3f} Hz)")


def runs_to_plot(meta: pd.DataFrame, y: np.ndarray, pred: np.ndarray, n: int) -> list[int]:
    """``n`` run ids spread over the runs ordered by the MAE of ``pred``, worst first
    (worst, ..., median, ..., best)."""
    err = pd.Series(np.abs(np.asarray(pred) - np.asarray(y))).groupby(meta["run_id"].to_numpy()).mean()
    order = err.sort_values(ascending=False).index.to_numpy()
    if n <= 0 or order.size == 0:
        return []
    pick = np.unique(np.linspace(0, order.size - 1, min(n, order.size)).round().astype(int))
    return [int(order[i]) for i in pick]


def write_evaluation(folder: Path, report: dict[str, Any], y: np.ndarray, meta: pd.DataFrame,
                     preds: dict[str, np.ndarray], scores: dict[str, dict], label: str, main: str,
                     plots: Any, title: str, root: Path, spec: FeatureSpec, bands: ConformalBands | None = None,
                     band_width_hz: float = 10.0) -> dict[str, Any]:
    """Write predictions, figures (``plots``: :class:`~pipeline.learning.config.PlotsConfig`)
    and ``report.json`` (``report`` plus ``figures``, ``runs_along_x`` and ``intervals``) into
    ``folder``; ``meta`` has a ``label`` column (= ``y``). With the main model's calibrated
    ``bands``, the predictions gain ``lower_hz`` / ``upper_hz`` and ``intervals`` their
    coverage overall, on the observable windows and per ``band_width_hz`` band of the true
    label (None without). Returns the completed report."""
    obs = observable_mask(meta)
    pred = meta.reset_index(drop=True).copy()
    pred["y_true"] = y
    if obs is not None:
        pred["observable"] = obs
    for n, p in preds.items():
        pred[f"pred_{n}"] = p
    intervals = None
    if bands is not None:
        pred["lower_hz"], pred["upper_hz"] = bands.interval(preds[main])
        intervals = {"model": main, "calibration": bands.to_dict(),
                     **coverage_report(y, pred["lower_hz"].to_numpy(), pred["upper_hz"].to_numpy(), band_width_hz, obs)}
    pred.to_parquet(folder / "predictions.parquet", index=False)
    overall = {n: s["overall"] for n, s in scores.items()}
    plot_scatter(folder / "pred_vs_true.png", y, preds, overall, label, error=False, observable=obs, title=title)
    plot_scatter(folder / "error_vs_true.png", y, preds, overall, label, error=True, observable=obs, title=title)
    runs = runs_to_plot(meta, y, preds[main], plots.n_runs_along_x)
    plot_along_x(folder / "error_along_x.png", meta, y, preds, runs, label, main, obs,
                 f"{title}: {main} along the track (worst, median and best runs by MAE)")
    plot_band_errors(folder / "error_by_band.png", scores, label, f"{title}: MAE by band of the true {label}")
    plot_psd_windows(folder / "psd_windows.png", root, meta, spec, plots.n_psd_windows)
    figures = [f for f in FIGURES if (folder / f).is_file()]
    report = {**report, "runs_along_x": runs, "figures": figures, "intervals": intervals}
    (folder / "report.json").write_text(json_text(report, indent=2), encoding="utf-8")
    return report
