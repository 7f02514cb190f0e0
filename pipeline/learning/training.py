"""Baseline drive-by regressor: ``python -m pipeline.train`` -> ``data/models/<name>/``.

The configuration (``conf/train.yaml``, schema :class:`pipeline.learning.config.TrainConfig`)
is checked before anything is read: a bad value is one line, ``key = value is not allowed:
...``, and exit code 2. Then the run reads the dataset only through its Parquet files
(:func:`pipeline.storage.load`), builds the window feature table
(:mod:`pipeline.learning.features`: spectral features of the axle acceleration and the run
speed; never track parameters), splits it into training and held-out *runs* (no run has
windows on both sides: the held-out runs are the ``test`` split of the dataset's
``meta/splits.json``, or ``split.test_run_ids`` when given, or for a dataset without
splits.json ``split.test_fraction`` of the runs drawn with ``seed``; the training runs are
all the others, the ``validation`` split included) and fits and scores the estimators of
:mod:`pipeline.learning.estimators` (the baselines ``dummy``, ``physics_peak``,
``physics_calibrated`` and one scikit-learn ``Pipeline`` per entry of the ``model`` config
group, ``conf/model/``). Optionally (``label_max_hz``) samples whose label lies above what
the simulated subgrade mode can show are dropped before the split (their number is
reported in ``metrics.json``; why: docs/model.md, section 8); with ``observable_only`` the
models are fitted only on windows whose label is observable (``label_observable``), and
still scored on every held-out window.

Besides the grouped split, the models are scored on ``test_dataset_dir``, a separately
generated dataset (``dataset=test_small``: the conditions of ``train_small``, another seed)
that must be measured like the training data (:func:`pipeline.learning.bundle.check_fit`,
checked before any work), and a learning curve (``learning_curve``) refits every learned
model on fewer training runs. Scores are overall, by observability and by label band
(:func:`pipeline.learning.scoring.score`).

Output (written to a temporary sibling folder, then renamed into place)::

    data/models/<name>/
      model.skops            bundle of the best learned model (lowest held-out MAE):
                             {"name", "pipeline", "feature_names", "label", "window", "features"}
      models/<model>.skops   the same bundle for every model, baselines included
      metrics.json           MAE/RMSE/R2/MAPE per model on held-out runs (``models``; with
                             observability and bands: ``held_out``), on the test dataset
                             (``test_dataset``), the learning curve, dataset, sizes, split run
                             ids, feature names, resolved config, versions
      predictions.parquet    held-out windows: meta columns, y_true, one column per model
      pred_vs_true.png, error_vs_true.png, psd_windows.png   (:mod:`pipeline.learning.plots`)
      learning_curve.png     R2 and MAE against the number of training runs
      test_dataset/          the evaluation of the test dataset (report.json, predictions,
                             figures: :func:`pipeline.learning.evaluation_folder.write_evaluation`)
"""

from __future__ import annotations

import datetime as _dt
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipeline import storage
from pipeline.config.checks import config_error
from pipeline.config.typed import build, to_plain
from pipeline.learning.bundle import MODEL_FILE, SUFFIX, check_fit, dataset_fit, fit_config, save_bundle
from pipeline.learning.estimators import (Evaluation, build_models, fit_and_evaluate, is_blend, is_window_model,
                                          predict_all, split_runs)
from pipeline.learning.evaluation_folder import log_scores, score_dataset, write_evaluation
from pipeline.learning.feature_table import build_feature_table, usable_runs
from pipeline.learning.features import OBSERVABLE
from pipeline.learning.intervals import ConformalBands, calibrate, coverage_report
from pipeline.learning.plots import plot_learning_curve, plot_psd_windows, plot_scatter
from pipeline.learning.estimators import MODEL_LIBRARIES
from pipeline.support.strict_json import json_text
from pipeline.support.versions import versions
from pipeline.learning.config import BASELINES, TrainConfig
from pipeline.learning.scoring import learning_curve, observable_mask, score
from pipeline.learning.window_training import fit_window_models
from pipeline.storage.atomic import atomic_dir

__all__ = ["TEST_FOLDER", "run"]

log = logging.getLogger(__name__)

TEST_FOLDER = "test_dataset"  # <output>/test_dataset/: the evaluation of test_dataset_dir


def _test_dataset(config: TrainConfig, root: Path) -> tuple[Path | None, list[int]]:
    """The test dataset and its ok runs, checked before any work: it exists, is not the
    training dataset, holds the label and is measured like the training data."""
    if config.test_dataset_dir is None:
        return None, []
    test = Path(config.test_dataset_dir)
    if not test.exists():
        raise config_error("test_dataset_dir", str(test), "an existing dataset folder: no such folder; generate it "
                           "with python -m pipeline.generate dataset=test_small (make train does), or set "
                           "test_dataset_dir=null")
    ok, _ = usable_runs(test, config.window.length_m, "test_dataset_dir", min_runs=1, why="")
    if test.resolve() == root.resolve():
        raise config_error("test_dataset_dir", str(test), f"a dataset other than dataset_dir ({root}): a separately "
                           "generated one, e.g. python -m pipeline.generate dataset=test_small")
    check_fit(fit_config(storage.read_info(root).get("config") or {}), config.label, test, "test_dataset_dir",
              f"the training dataset {root}")
    return test, ok


def _held_out_runs(config: TrainConfig, root: Path, groups: np.ndarray) -> tuple[list[int] | None, str]:
    """The held-out run ids and how they were chosen (None: draw ``test_fraction`` of the runs)."""
    if config.split.test_run_ids is not None:
        return list(config.split.test_run_ids), "given held-out runs (split.test_run_ids)"
    try:
        test = storage.read_splits(root)["test"]
    except FileNotFoundError:
        return None, "random held-out runs (split.test_fraction; the dataset has no meta/splits.json)"
    have = {int(g) for g in np.unique(groups)}
    test = sorted(i for i in test if i in have)
    if not test or len(test) >= len(have):
        log.warning("the test split of %s/meta/splits.json leaves no held-out or no training run with windows; "
                    "drawing split.test_fraction of the runs instead", root)
        return None, "random held-out runs (split.test_fraction; the splits.json test runs have no windows)"
    return test, "test split of meta/splits.json"


def _validation_runs(config: TrainConfig, root: Path, groups: np.ndarray, held_out: list[int] | None) -> list[int]:
    """The ``validation`` split of the dataset's ``meta/splits.json`` (runs with windows, none
    held out): the models are not fitted on them, the intervals are calibrated on them. None
    without a splits.json, or with ``split.test_run_ids`` (the splits are then not the dataset's)."""
    if config.split.test_run_ids is not None or held_out is None:
        return []
    try:
        validation = storage.read_splits(root)["validation"]
    except FileNotFoundError:
        return []
    have = {int(g) for g in np.unique(groups)} - set(held_out)
    return sorted(int(i) for i in validation if int(i) in have)


def _fit(config: TrainConfig, root: Path, models: dict[str, Any], X: np.ndarray, y: np.ndarray, groups: np.ndarray,
         meta: pd.DataFrame, fit_mask: np.ndarray | None) -> tuple[Evaluation, dict[str, ConformalBands], list[int], str]:
    """Split the runs (held out, validation, training), fit every model on the training runs
    and calibrate its intervals on the validation runs; (evaluation, bands, validation run ids,
    how the held-out runs were chosen)."""
    held_out, method = _held_out_runs(config, root, groups)
    train_ids, test_ids = split_runs(groups, config.split.test_fraction, config.seed, held_out)
    validation = _validation_runs(config, root, groups, held_out)
    calibration = np.isin(groups, validation)
    fit_mask = ~calibration if fit_mask is None else fit_mask & ~calibration
    log.info("split (%s): %d training runs, %d validation runs (interval calibration), %d held-out runs %s",
             method, len(train_ids) - len(validation), len(validation), len(test_ids), test_ids)
    ev = fit_and_evaluate(X, y, groups, models, test_ids, config.split.cv_folds, fit_mask)
    fit_window_models(ev, models, root, meta, y, validation, config)
    return ev, _calibrate(config, ev, X, y, meta, root, calibration), validation, method


def _calibrate(config: TrainConfig, ev: Evaluation, X: np.ndarray, y: np.ndarray, meta: pd.DataFrame, root: Path,
               calibration: np.ndarray) -> dict[str, ConformalBands]:
    """Each model's conformal intervals from its predictions on the calibration windows
    (:mod:`pipeline.learning.intervals`); empty without calibration windows."""
    if not calibration.any():
        log.warning("no validation split in meta/splits.json: the models carry no prediction intervals")
        return {}
    preds = predict_all(ev.models, X[calibration], meta.loc[calibration], root, config.window, config.label)
    return {n: calibrate(y[calibration], p, config.intervals) for n, p in preds.items()}


def _bundle_common(config: TrainConfig, metrics: dict, root: Path) -> dict[str, Any]:
    """What every saved bundle carries besides its estimator (:mod:`pipeline.learning.bundle`)."""
    info = storage.read_info(root)
    return {"feature_names": metrics["feature_names"], "label": config.label, "window": metrics["window"],
            "features": metrics["features"]["spec"],
            "dataset": {"path": str(root), "name": metrics["dataset"]["name"],
                        "fit": fit_config(info.get("config") or {})},
            "training": {"label_max_hz": config.label_max_hz, "observable_only": config.observable_only,
                         "n_runs_train": len(metrics["split"]["train_run_ids"])}}


def _write_outputs(tmp: Path, config: TrainConfig, metrics: dict, ev: Evaluation, best: str, y: np.ndarray,
                   meta: pd.DataFrame, root: Path, bands: dict[str, ConformalBands]) -> None:
    (tmp / "models").mkdir()
    common = _bundle_common(config, metrics, root)
    intervals = {n: {"intervals": b.to_dict()} for n, b in bands.items()}
    saved = {n: m.to_state() if is_window_model(m) else m for n, m in ev.models.items()}  # no pickle, no torch type
    for n, model in saved.items():
        save_bundle({"name": n, "pipeline": model, **common, **intervals.get(n, {})}, tmp / "models" / f"{n}{SUFFIX}")
    save_bundle({"name": best, "pipeline": saved[best], **common, **intervals.get(best, {})}, tmp / MODEL_FILE)
    pred = meta.loc[ev.test_mask].reset_index(drop=True).rename(columns={"label": "y_true"})
    for n, p in ev.predictions.items():
        pred[f"pred_{n}"] = p
    if best in bands:
        pred["lower_hz"], pred["upper_hz"] = bands[best].interval(ev.predictions[best])
    pred.to_parquet(tmp / "predictions.parquet", index=False)
    yt = y[ev.test_mask]
    obs = observable_mask(meta.loc[ev.test_mask])
    plot_scatter(tmp / "pred_vs_true.png", yt, ev.predictions, ev.metrics, config.label, error=False, observable=obs)
    plot_scatter(tmp / "error_vs_true.png", yt, ev.predictions, ev.metrics, config.label, error=True, observable=obs)
    plot_psd_windows(tmp / "psd_windows.png", root, meta.loc[ev.test_mask], config.features,
                     config.plots.n_psd_windows)
    if metrics.get("learning_curve"):
        plot_learning_curve(tmp / "learning_curve.png", metrics["learning_curve"], config.label)


def _interval_summary(config: TrainConfig, bands: dict[str, ConformalBands], best: str, ev: Evaluation,
                      y: np.ndarray, obs: np.ndarray | None, n_validation_runs: int,
                      test: dict[str, Any] | None) -> dict[str, Any] | None:
    """metrics.json ``intervals``: the saved model's calibration and its coverage on the
    held-out runs and on the test dataset."""
    if best not in bands:
        return None
    band = bands[best]
    held = coverage_report(y[ev.test_mask], *band.interval(ev.predictions[best]), config.intervals.band_width_hz,
                           None if obs is None else obs[ev.test_mask])
    out = {"model": best, "calibration": {**band.to_dict(), "n_runs": n_validation_runs}, "held_out": held,
           "test_dataset": None}
    if test is not None:
        out["test_dataset"] = coverage_report(test["y"], *band.interval(test["preds"][best]),
                                              config.intervals.band_width_hz, test["obs"])
    return out


def _score_test_dataset(config: TrainConfig, test: Path, ok: list[int], models: dict[str, Any]) -> dict[str, Any]:
    """Features, predictions and scores of every model on the test dataset (kept for writing)."""
    scored = score_dataset(models, test, config.label, config.window, config.features, ok, config.n_jobs,
                           config.band_width_hz)
    name = dataset_fit(test)[2] or test.name
    log_scores(scored["scores"], f"test dataset {name}")
    obs = scored["obs"]
    return {**scored, "name": name,
            "summary": {"path": str(test), "name": name, "n_runs_used": int(len(np.unique(scored["groups"]))),
                        "n_windows": int(len(scored["y"])), "n_windows_observable": None if obs is None else int(obs.sum()),
                        "folder": TEST_FOLDER, "models": scored["scores"]}}


def _learning_curve(config: TrainConfig, models: dict[str, Any], X: np.ndarray, y: np.ndarray, groups: np.ndarray,
                    ev: Evaluation, test: dict[str, Any] | None) -> list[dict[str, Any]]:
    """Learning-curve rows of every learned model on the held-out runs and the test dataset
    (and its observable windows, when some are not)."""
    lc = config.learning_curve
    if not lc.n_runs:
        return []
    sets = {"held-out runs": (X[ev.test_mask], y[ev.test_mask])}
    if test is not None:
        sets[test["name"]] = (test["X"], test["y"])
        if test["obs"] is not None and test["obs"].any() and not test["obs"].all():
            sets[f"{test['name']} observable"] = (test["X"][test["obs"]], test["y"][test["obs"]])
    rows = []
    fit = ev.train_mask
    for n in models:
        if n in BASELINES or is_window_model(models[n]):  # a window model's curve: make train-cnn on subsets
            continue
        t0 = time.perf_counter()
        rows += [{"model": n, **r} for r in learning_curve(models[n], X[fit], y[fit], groups[fit], ev.train_run_ids,
                                                           sets, lc.n_runs, lc.repeats, config.seed)]
        log.info("learning curve of %s: %d fits (%.1f s)", n, len({(r["n_runs"], r["repeat"]) for r in rows
                                                                   if r["model"] == n}), time.perf_counter() - t0)
    return rows


def _check_window_models(config: TrainConfig, models: dict[str, Any], roots: list[Path]) -> None:
    """Before any work: every window model's channels are in each dataset, and it is not
    asked to fit only the observable windows (it is fitted on whole runs)."""
    for name, model in models.items():
        if not is_window_model(model):
            continue
        if config.observable_only:
            raise config_error("observable_only", True, f"false with the window model {name!r} (model.{name}), "
                               "which is fitted on every window of the training runs")
        if is_blend(model):  # its members are other entries of the model group
            bad = [m for m in model.members if m == name or m not in models or m in BASELINES]
            if bad:
                raise config_error(f"model.{name}.regressor.members", list(model.members),
                                   f"names of other entries of the model group ({sorted(set(models) - {name} - set(BASELINES))}); "
                                   f"not {bad}")
            continue
        for r in roots:
            model.check_dataset(r, f"model.{name}.regressor.channels")


def feature_table(config: TrainConfig, root: Path, ok: list[int]):
    """The feature table of the runs ``ok`` (X, y, groups, meta with the label), without the
    windows above ``label_max_hz``; and how many were dropped."""
    X, y, groups, meta = build_feature_table(root, config.label, config.window, config.features, run_ids=ok,
                                             n_jobs=config.n_jobs)
    n_above = 0
    if config.label_max_hz is not None:
        keep = y <= config.label_max_hz
        n_above = int((~keep).sum())
        log.info("label_max_hz=%g: dropped %d of %d samples with a larger %s", config.label_max_hz, n_above,
                 len(y), config.label)
        X, y, groups, meta = X[keep], y[keep], groups[keep], meta.loc[keep].reset_index(drop=True)
    meta["label"] = y
    return X, y, groups, meta, n_above


def _dataset_summary(root: Path, runs, ok: list[int], groups: np.ndarray, y: np.ndarray, ev: Evaluation,
                     n_above: int, obs: np.ndarray | None) -> dict[str, Any]:
    """The ``dataset`` block of metrics.json: where, which, and how many runs and windows."""
    info = storage.read_info(root)
    return {
        "path": str(root),
        "name": dataset_fit(root)[2] or (info.get("config") or {}).get("name"),
        "schema_version": info.get("schema_version"),
        "n_runs_total": int(len(runs)),
        "n_runs_ok": len(ok),
        "n_runs_used": int(len(np.unique(groups))),
        "n_windows": int(len(y)),
        "n_windows_train": int(ev.train_mask.sum()),
        "n_windows_test": int(ev.test_mask.sum()),
        "n_windows_above_label_max": n_above,
        "n_windows_observable": None if obs is None else int(obs.sum()),
    }


def run(cfg: Any) -> dict[str, Any]:
    """Train and evaluate as configured (``conf/train.yaml``); returns the metrics dict."""
    config = build(TrainConfig, cfg)
    plain = to_plain(config)
    root = Path(config.dataset_dir)
    out = Path(config.output_root) / config.name
    t_start = time.perf_counter()

    names = config.features.names()
    models = build_models(config.model, names)  # a regressor that does not build fails before any data is read
    ok, runs = usable_runs(root, config.window.length_m)
    if config.observable_only and OBSERVABLE not in dataset_fit(root)[1]:
        raise config_error("observable_only", True, f"false for a dataset without the {OBSERVABLE} column ({root})")
    test_root, test_ok = _test_dataset(config, root)
    _check_window_models(config, models, [root] + ([test_root] if test_root is not None else []))
    X, y, groups, meta, n_above = feature_table(config, root, ok)
    assert X.shape[1] == len(names)
    log.info("feature table: %d windows x %d features from %d runs (%.1f s)", *X.shape,
             len(np.unique(groups)), time.perf_counter() - t_start)
    obs = observable_mask(meta)
    fit_mask = obs if config.observable_only else None

    split = config.split
    ev, bands, validation, method = _fit(config, root, models, X, y, groups, meta, fit_mask)

    learned = [n for n in ev.metrics if n not in BASELINES]
    best = min(learned, key=lambda n: ev.metrics[n]["mae_hz"])
    obs_test = None if obs is None else obs[ev.test_mask]
    held_scores = {n: score(y[ev.test_mask], p, obs_test, config.band_width_hz) for n, p in ev.predictions.items()}
    test = _score_test_dataset(config, test_root, test_ok, ev.models) if test_root is not None else None
    curve = _learning_curve(config, models, X, y, groups, ev, test)
    intervals = _interval_summary(config, bands, best, ev, y, obs, len(validation), test)
    metrics = {
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "name": config.name,
        "label": config.label,
        "dataset": _dataset_summary(root, runs, ok, groups, y, ev, n_above, obs),
        "split": {
            "method": method,
            "test_fraction": split.test_fraction,
            "seed": config.seed,
            "train_run_ids": ev.train_run_ids,
            "validation_run_ids": validation,
            "test_run_ids": ev.test_run_ids,
        },
        "window": plain["window"],
        "features": {"spec": config.features.to_dict(), "names": names},
        "feature_names": names,
        "models": ev.metrics,
        "best_model": best,
        "held_out": held_scores,
        "test_dataset": None if test is None else test["summary"],
        "learning_curve": curve,
        "intervals": intervals,
        "cv": ev.cv,
        "versions": versions(*MODEL_LIBRARIES),
        "config": plain,
    }

    with atomic_dir(out) as tmp:
        _write_outputs(tmp, config, metrics, ev, best, y, meta, root, bands)
        if test is not None:
            (tmp / TEST_FOLDER).mkdir()
            report = {"label": config.label, "dataset": {k: v for k, v in test["summary"].items() if k != "models"},
                      "band_width_hz": config.band_width_hz, "main_model": best, "models": test["scores"],
                      "model": {"name": best, "trained_on": {"path": str(root)}}}
            write_evaluation(tmp / TEST_FOLDER, report, test["y"], test["meta"], test["preds"], test["scores"],
                             config.label, best, config.plots, f"test dataset {test['name']} (never trained on)",
                             test_root, config.features, bands.get(best), config.intervals.band_width_hz)
        metrics["wall_s"] = round(time.perf_counter() - t_start, 3)
        (tmp / "metrics.json").write_text(json_text(metrics, indent=2), encoding="utf-8")
    log.info("best model %s: MAE %.3f Hz (dummy %.3f Hz) -> %s", best, ev.metrics[best]["mae_hz"],
             ev.metrics["dummy"]["mae_hz"], out)
    return metrics
