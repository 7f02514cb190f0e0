"""The window models of ``pipeline.train`` (``model=cnn``, :mod:`pipeline.learning.cnn`):
fitted on the raw windows of the training runs, early-stopped on the validation runs, and
scored on the held-out rows of the feature table, so that their scores, intervals and figures
are those of the feature models, on the same windows and labels."""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np
import pandas as pd

from pipeline.learning.estimators import Evaluation, is_blend, is_window_model, regression_metrics

__all__ = ["VALIDATION_FRACTION", "early_stopping_runs", "fit_window_models"]

log = logging.getLogger(__name__)

#: share of the training runs that early-stops a window model when the dataset has no validation split
VALIDATION_FRACTION = 0.15


def early_stopping_runs(train_run_ids: list[int], validation: list[int], seed: int) -> tuple[list[int], list[int]]:
    """(fitting runs, early-stopping runs): the validation split when there is one, else
    :data:`VALIDATION_FRACTION` of the training runs (at least 1) drawn with ``seed``."""
    if validation:
        return [r for r in train_run_ids if r not in set(validation)], sorted(validation)
    if len(train_run_ids) < 2:
        raise ValueError(f"a window model needs >= 2 training runs to early-stop on one; {len(train_run_ids)} given")
    n = max(1, int(round(VALIDATION_FRACTION * len(train_run_ids))))
    stop = sorted(int(r) for r in np.random.default_rng(seed).choice(train_run_ids, size=n, replace=False))
    log.info("no validation split: %d of the %d training runs early-stop the window models", n, len(train_run_ids))
    return [r for r in train_run_ids if r not in set(stop)], stop


def fit_window_models(ev: Evaluation, models: dict[str, Any], root: Any, meta: pd.DataFrame, y: np.ndarray,
                      validation: list[int], config: Any) -> None:
    """Fit every window model of ``models`` and add it, its held-out predictions and metrics
    to ``ev`` (``config``: :class:`~pipeline.learning.config.TrainConfig`); then bind every
    blend (:mod:`pipeline.learning.blend`) to its fitted members and score it likewise."""
    window, label = config.window, config.label
    for name, model in models.items():
        if not is_window_model(model) or is_blend(model):
            continue
        fit_runs, stop_runs = early_stopping_runs(ev.train_run_ids, validation, config.seed)
        t0 = time.perf_counter()
        train = model.windows(root, fit_runs, window.length_m, window.hop_m, label)
        stop = model.windows(root, stop_runs, window.length_m, window.hop_m, label)
        log.info("%s: %d training windows of %d runs, %d early-stopping windows of %d runs (%d samples x %d "
                 "channels; %.1f s to read)", name, len(train.y), len(fit_runs), len(stop.y), len(stop_runs),
                 train.X.shape[2], train.X.shape[1], time.perf_counter() - t0)
        model.fit_windows(train, stop)
        fit_s = time.perf_counter() - t0
        pred = model.predict_rows(root, meta.loc[ev.test_mask], window, label)
        m = regression_metrics(y[ev.test_mask], pred)
        best = min(model.history, key=lambda h: h["validation_mae_hz"])
        m.update(fit_s=round(fit_s, 4), epochs=len(model.history), best_epoch=int(best["epoch"]),
                 early_stopping_mae_hz=float(best["validation_mae_hz"]), early_stopping_run_ids=stop_runs)
        ev.metrics[name], ev.models[name], ev.predictions[name] = m, model, pred
        log.info("%-20s MAE %.3f Hz  RMSE %.3f Hz  R2 %s  (fit %.1f s, %d epochs)", name, m["mae_hz"], m["rmse_hz"],
                 "n/a" if m["r2"] is None else f"{m['r2']:.3f}", fit_s, m["epochs"])
    for name, model in models.items():  # the blends, once their members are fitted
        if is_blend(model):
            model.bind({m: ev.models[m] for m in model.members})
            held = ev.test_mask
            pred = np.mean([ev.predictions[m] for m in model.members], axis=0)  # predict() of the blend
            m = {**regression_metrics(y[held], pred), "fit_s": 0.0, "members": list(model.members)}
            ev.metrics[name], ev.models[name], ev.predictions[name] = m, model, pred
            log.info("%-20s MAE %.3f Hz  RMSE %.3f Hz  R2 %s  (the mean of %s)", name, m["mae_hz"], m["rmse_hz"],
                     "n/a" if m["r2"] is None else f"{m['r2']:.3f}", ", ".join(model.members))
