"""The estimators and their evaluation on held-out runs.

* ``dummy``: ``DummyRegressor`` (mean of the training labels);
* ``physics_peak``: the subgrade peak feature ``f_peak_hz`` taken as the frequency itself
  (:class:`PeakFrequencyRegressor`);
* ``physics_calibrated``: the same peak, linearly calibrated on the training runs;
* one ``Pipeline(scaler, regressor)`` per entry of the ``model`` config group
  (:class:`SeedAveragedRegressor` lets an entry average copies of a seeded regressor).

Lives in an importable module (not in an app that runs as ``__main__``) so that pickled
models load in another process.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin

from pipeline.config.checks import config_error
from pipeline.learning.blend import MeanOfModels
from pipeline.learning.config import ModelConfig

__all__ = ["PeakFrequencyRegressor", "SeedAveragedRegressor", "Evaluation", "build_models", "split_runs", "regression_metrics",
           "fit_and_evaluate", "is_window_model", "is_blend", "predict", "predict_all", "MODEL_LIBRARIES"]

log = logging.getLogger(__name__)

#: the libraries that decide a model's numbers (their versions go into every model and evaluation report)
MODEL_LIBRARIES = ("scikit-learn", "skops", "numpy", "pandas", "matplotlib", "torch")


def is_window_model(model: Any) -> bool:
    """A model that is not a scikit-learn estimator of the feature table: one that predicts from
    the dataset's raw windows (``predict_rows``: the CNN of :mod:`pipeline.learning.cnn`), or a
    blend of fitted models (:mod:`pipeline.learning.blend`)."""
    return callable(getattr(model, "predict_rows", None)) or is_blend(model)


def is_blend(model: Any) -> bool:
    """The mean of other fitted models (:mod:`pipeline.learning.blend`)."""
    return isinstance(model, MeanOfModels)


def predict(model: Any, X: np.ndarray, meta: Any, root: Any, window: Any, label: str) -> np.ndarray:
    """Predictions [Hz] of a fitted model for the feature-table rows ``X`` / ``meta`` of the
    dataset ``root``: a window model reads the rows' windows (on the grid ``window``), the
    others the features."""
    return _predict(model, X, meta, root, window, label, {})


def _predict(model: Any, X: np.ndarray, meta: Any, root: Any, window: Any, label: str,
             known: dict[int, np.ndarray]) -> np.ndarray:
    """:func:`predict`; ``known``: predictions already made for these rows, by ``id`` of the model
    object (a blend's member found there is not run again)."""
    if id(model) in known:
        return known[id(model)]
    if is_blend(model):
        return np.mean([_predict(m, X, meta, root, window, label, known) for m in model.models.values()], axis=0)
    if is_window_model(model):
        return np.asarray(model.predict_rows(root, meta, window, label), dtype=np.float64)
    return np.asarray(model.predict(X), dtype=np.float64)


def predict_all(models: Mapping[str, Any], X: np.ndarray, meta: Any, root: Any, window: Any,
                label: str) -> dict[str, np.ndarray]:
    """:func:`predict` of every model, in their order; a blend averages the predictions of those
    of its members that are among ``models`` instead of running them again."""
    known: dict[int, np.ndarray] = {}
    for m in sorted(models.values(), key=is_blend):  # the blends last
        known[id(m)] = _predict(m, X, meta, root, window, label, known)
    return {n: known[id(m)] for n, m in models.items()}


class PeakFrequencyRegressor(RegressorMixin, BaseEstimator):
    """Physics baseline: the prediction is the spectral-peak feature (column ``column``,
    ``f_peak_hz``), optionally calibrated by a straight line fitted on the training data."""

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


class SeedAveragedRegressor(RegressorMixin, BaseEstimator):
    """The mean prediction of ``n_seeds`` clones of ``estimator``, fitted with
    ``random_state`` = ``random_state``, +1, ... (for regressors whose fit depends on the
    seed, e.g. the initial weights of a neural network)."""

    def __init__(self, estimator=None, n_seeds: int = 3, random_state: int = 0):
        self.estimator = estimator
        self.n_seeds = n_seeds
        self.random_state = random_state

    def fit(self, X, y):
        from sklearn.base import clone

        if self.estimator is None or int(self.n_seeds) < 1:
            raise ValueError(f"SeedAveragedRegressor: needs an estimator and n_seeds >= 1 "
                             f"({self.estimator!r}, {self.n_seeds} given)")
        self.estimators_ = [clone(self.estimator).set_params(random_state=self.random_state + i).fit(X, y)
                            for i in range(int(self.n_seeds))]
        self.n_features_in_ = np.asarray(X).shape[1]
        return self

    def predict(self, X):
        return np.mean([est.predict(X) for est in self.estimators_], axis=0)


def _scaler(kind: str):
    from sklearn.preprocessing import RobustScaler, StandardScaler

    return {"standard": StandardScaler(), "robust": RobustScaler(), "none": "passthrough"}[kind]


def build_models(models: Mapping[str, ModelConfig], feature_names: list[str]) -> dict[str, Any]:
    """The baselines plus one ``Pipeline(scale, reg)`` per entry of the (validated) ``model`` config."""
    from hydra.utils import instantiate
    from sklearn.dummy import DummyRegressor
    from sklearn.pipeline import Pipeline

    peak = feature_names.index("f_peak_hz")
    out: dict[str, Any] = {
        "dummy": Pipeline([("reg", DummyRegressor(strategy="mean"))]),
        "physics_peak": Pipeline([("reg", PeakFrequencyRegressor(column=peak, calibrate=False))]),
        "physics_calibrated": Pipeline([("reg", PeakFrequencyRegressor(column=peak, calibrate=True))]),
    }
    for name, spec in models.items():
        try:
            reg = instantiate(spec.regressor)
        except Exception as exc:
            cause = exc.__cause__ or exc  # hydra wraps the class's own error
            raise config_error(f"model.{name}.regressor", spec.regressor, "arguments the class accepts "
                               f"({type(cause).__name__}: {str(cause).splitlines()[0]})") from exc
        if is_window_model(reg):
            if spec.scaler != "none":
                raise config_error(f"model.{name}.scaler", spec.scaler, "none: a window model normalises its "
                                   "input with the dataset's meta/stats.json")
            out[name] = reg
        else:
            out[name] = Pipeline([("scale", _scaler(spec.scaler)), ("reg", reg)])
    return out


def split_runs(groups: np.ndarray, test_fraction: float = 0.25, seed: int = 0,
               test_run_ids: list[int] | None = None) -> tuple[list[int], list[int]]:
    """Held-out runs: ``round(test_fraction * n_runs)`` runs (at least 1, leaving at least 1
    for training) drawn with ``seed``, or exactly ``test_run_ids``. Returns sorted
    (train_run_ids, test_run_ids); they never overlap."""
    runs = sorted(int(g) for g in np.unique(groups))
    if len(runs) < 2:
        raise ValueError(
            f"split: need >= 2 runs with status 'ok' and windows to hold runs out, got {len(runs)} ({runs})"
        )
    if test_run_ids is not None:
        test = sorted({int(i) for i in test_run_ids})
        unknown = [i for i in test if i not in runs]
        if unknown or not test or len(test) >= len(runs):
            raise config_error("split.test_run_ids", test, f"a non-empty proper subset of the runs {runs}"
                               + (f"; unknown: {unknown}" if unknown else ""))
    else:
        n_test = min(max(1, int(round(test_fraction * len(runs)))), len(runs) - 1)
        rng = np.random.default_rng(seed)
        test = sorted(int(i) for i in rng.choice(runs, size=n_test, replace=False))
    train = [i for i in runs if i not in set(test)]
    return train, test


def regression_metrics(y_true: np.ndarray, y_pred: np.ndarray) -> dict[str, float | None]:
    """``n`` windows, MAE, RMSE and bias (mean of prediction - truth) in Hz, R2 (None if
    y_true is constant or has < 2 values), MAPE in percent."""
    from sklearn.metrics import (mean_absolute_error, mean_absolute_percentage_error,
                                 mean_squared_error, r2_score)

    y_true = np.asarray(y_true, dtype=np.float64)
    y_pred = np.asarray(y_pred, dtype=np.float64)
    r2 = float(r2_score(y_true, y_pred)) if y_true.size >= 2 and np.ptp(y_true) > 0 else None
    return {
        "n": int(y_true.size),
        "mae_hz": float(mean_absolute_error(y_true, y_pred)),
        "rmse_hz": float(math.sqrt(mean_squared_error(y_true, y_pred))),
        "r2": r2,
        "mape_pct": float(100.0 * mean_absolute_percentage_error(y_true, y_pred)),
        "bias_hz": float(np.mean(y_pred - y_true)),
    }


@dataclass
class Evaluation:
    metrics: dict[str, dict[str, Any]]
    models: dict[str, Any]
    predictions: dict[str, np.ndarray]
    test_mask: np.ndarray
    train_run_ids: list[int]
    test_run_ids: list[int]
    cv: dict[str, dict[str, Any]] = field(default_factory=dict)
    train_mask: np.ndarray | None = None  # the windows the models were fitted on


def fit_and_evaluate(X: np.ndarray, y: np.ndarray, groups: np.ndarray, models: Mapping[str, Any],
                     test_run_ids: list[int], cv_folds: int = 0, fit_mask: np.ndarray | None = None) -> Evaluation:
    """Fit every model on the windows of the non-held-out runs (only those of ``fit_mask``
    when given) and score it on every window of ``test_run_ids``. With ``cv_folds >= 2`` also
    a ``GroupKFold`` (by run) MAE over the training windows."""
    from sklearn.base import clone
    from sklearn.model_selection import GroupKFold, cross_val_score

    test_mask = np.isin(groups, test_run_ids)
    train_mask = ~test_mask if fit_mask is None else ~test_mask & np.asarray(fit_mask, dtype=bool)
    if not test_mask.any() or not train_mask.any():
        raise ValueError(f"split: held-out runs {test_run_ids} leave no training or no test windows")
    assert not set(groups[train_mask]) & set(groups[test_mask])
    train_runs = sorted(int(g) for g in np.unique(groups[train_mask]))
    metrics, fitted, preds, cv = {}, {}, {}, {}
    if cv_folds and not 2 <= cv_folds <= len(train_runs):
        raise config_error("split.cv_folds", cv_folds, f"0 (off) or 2..{len(train_runs)} (the number of training runs)")
    for name, est in models.items():
        if is_window_model(est):  # fitted on the windows: pipeline.learning.window_training
            continue
        t0 = time.perf_counter()
        model = clone(est).fit(X[train_mask], y[train_mask])
        fit_s = time.perf_counter() - t0
        p = model.predict(X[test_mask])
        m = regression_metrics(y[test_mask], p)
        m["fit_s"] = round(fit_s, 4)
        metrics[name], fitted[name], preds[name] = m, model, np.asarray(p, dtype=np.float64)
        log.info("%-20s MAE %.3f Hz  RMSE %.3f Hz  R2 %s  MAPE %.2f %%  (fit %.2f s)", name, m["mae_hz"],
                 m["rmse_hz"], "n/a" if m["r2"] is None else f"{m['r2']:.3f}", m["mape_pct"], fit_s)
        if cv_folds:
            s = -cross_val_score(clone(est), X[train_mask], y[train_mask], groups=groups[train_mask],
                                 cv=GroupKFold(n_splits=cv_folds), scoring="neg_mean_absolute_error")
            cv[name] = {"mae_hz_mean": float(np.mean(s)), "mae_hz_std": float(np.std(s)),
                        "mae_hz_folds": [float(v) for v in s]}
    return Evaluation(metrics, fitted, preds, test_mask, train_runs, sorted(int(i) for i in test_run_ids), cv,
                      train_mask)
