"""Baseline drive-by regressor: ``python -m pipeline.train`` -> ``data/models/<name>/``.

The configuration (``conf/train.yaml``, schema :class:`pipeline.learning.schema.TrainConfig`)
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
reported in ``metrics.json``; why: docs/model.md, section 8).

Output (written to a temporary sibling folder, then renamed into place)::

    data/models/<name>/
      model.joblib           bundle of the best learned model (lowest held-out MAE):
                             {"name", "pipeline", "feature_names", "label", "window", "features"}
      models/<model>.joblib  the same bundle for every model, baselines included
      metrics.json           MAE/RMSE/R2/MAPE per model on held-out runs, dataset, sizes,
                             split run ids, feature names, resolved config, versions
      predictions.parquet    held-out windows: meta columns, y_true, one column per model
      pred_vs_true.png, error_vs_true.png, psd_windows.png   (:mod:`pipeline.learning.plots`)
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipeline import storage as D
from pipeline.config.app import run_app
from pipeline.config.checks import config_error
from pipeline.config.typed import build, to_plain
from pipeline.learning.estimators import Evaluation, build_models, fit_and_evaluate, split_runs
from pipeline.learning.features import build_feature_table, ok_run_ids
from pipeline.learning.plots import plot_psd_windows, plot_scatter
from pipeline.learning.schema import BASELINES, TrainConfig
from pipeline.storage.atomic import atomic_dir

__all__ = ["run", "main"]

log = logging.getLogger(__name__)


def _json_safe(o: Any) -> Any:
    if isinstance(o, dict):
        return {str(k): _json_safe(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_json_safe(v) for v in o]
    if isinstance(o, np.generic):
        o = o.item()
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, Path):
        return str(o)
    return o


def _versions() -> dict[str, str]:
    import matplotlib
    import sklearn

    import pipeline

    return {"pipeline": pipeline.__version__, "scikit-learn": sklearn.__version__, "numpy": np.__version__,
            "pandas": pd.__version__, "matplotlib": matplotlib.__version__}


def _usable_runs(config: TrainConfig, root: Path) -> tuple[list[int], pd.DataFrame]:
    """The complete ok runs and the runs table; errors for too few runs or too long windows."""
    ok, runs = ok_run_ids(root)
    log.info("dataset %s: %d runs, %d complete with status ok", root, len(runs), len(ok))
    if len(ok) < 2:
        raise config_error("dataset_dir", str(root), "a dataset with >= 2 complete runs with status 'ok' "
                           f"(to hold runs out); it has {len(ok)} ({ok})")
    lengths = runs.loc[runs["run_id"].isin(ok), "length_m"].astype(float)
    if lengths.notna().any() and config.window.length_m > lengths.min():
        raise config_error("window.length_m", config.window.length_m,
                           f"<= {lengths.min():g} m, the shortest run (less the axle spread)")
    return ok, runs


def _held_out_runs(config: TrainConfig, root: Path, groups: np.ndarray) -> tuple[list[int] | None, str]:
    """The held-out run ids and how they were chosen (None: draw ``test_fraction`` of the runs)."""
    if config.split.test_run_ids is not None:
        return list(config.split.test_run_ids), "given held-out runs (split.test_run_ids)"
    try:
        test = D.read_splits(root)["test"]
    except FileNotFoundError:
        return None, "random held-out runs (split.test_fraction; the dataset has no meta/splits.json)"
    have = {int(g) for g in np.unique(groups)}
    test = sorted(i for i in test if i in have)
    if not test or len(test) >= len(have):
        log.warning("the test split of %s/meta/splits.json leaves no held-out or no training run with windows; "
                    "drawing split.test_fraction of the runs instead", root)
        return None, "random held-out runs (split.test_fraction; the splits.json test runs have no windows)"
    return test, "test split of meta/splits.json"


def _write_outputs(tmp: Path, config: TrainConfig, metrics: dict, ev: Evaluation, best: str, y: np.ndarray,
                   meta: pd.DataFrame, root: Path) -> None:
    import joblib

    (tmp / "models").mkdir()
    bundle_common = {"feature_names": metrics["feature_names"], "label": config.label,
                     "window": metrics["window"], "features": metrics["features"]["spec"]}
    for n, model in ev.models.items():
        joblib.dump({"name": n, "pipeline": model, **bundle_common}, tmp / "models" / f"{n}.joblib")
    joblib.dump({"name": best, "pipeline": ev.models[best], **bundle_common}, tmp / "model.joblib")
    pred = meta.loc[ev.test_mask].reset_index(drop=True).rename(columns={"label": "y_true"})
    for n, p in ev.predictions.items():
        pred[f"pred_{n}"] = p
    pred.to_parquet(tmp / "predictions.parquet", index=False)
    yt = y[ev.test_mask]
    plot_scatter(tmp / "pred_vs_true.png", yt, ev.predictions, ev.metrics, config.label, error=False)
    plot_scatter(tmp / "error_vs_true.png", yt, ev.predictions, ev.metrics, config.label, error=True)
    plot_psd_windows(tmp / "psd_windows.png", root, meta.loc[ev.test_mask], config.features,
                     config.plots.n_psd_windows)


def run(cfg: Any) -> dict[str, Any]:
    """Train and evaluate as configured (``conf/train.yaml``); returns the metrics dict."""
    config = build(TrainConfig, cfg)
    plain = to_plain(config)
    root = Path(config.dataset_dir)
    out = Path(config.output_root) / config.name
    t_start = time.perf_counter()

    names = config.features.names()
    models = build_models(config.model, names)  # a regressor that does not build fails before any data is read
    ok, runs = _usable_runs(config, root)
    X, y, groups, meta = build_feature_table(root, config.label, config.window, config.features, run_ids=ok,
                                             n_jobs=config.n_jobs)
    assert X.shape[1] == len(names)
    n_above = 0
    if config.label_max_hz is not None:
        keep = y <= config.label_max_hz
        n_above = int((~keep).sum())
        log.info("label_max_hz=%g: dropped %d of %d samples with a larger %s", config.label_max_hz, n_above,
                 len(y), config.label)
        X, y, groups, meta = X[keep], y[keep], groups[keep], meta.loc[keep].reset_index(drop=True)
    meta["label"] = y
    log.info("feature table: %d windows x %d features from %d runs (%.1f s)", *X.shape,
             len(np.unique(groups)), time.perf_counter() - t_start)

    split = config.split
    held_out, method = _held_out_runs(config, root, groups)
    train_ids, test_ids = split_runs(groups, split.test_fraction, config.seed, held_out)
    log.info("split (%s): %d training runs, %d held-out runs %s", method, len(train_ids), len(test_ids), test_ids)
    ev = fit_and_evaluate(X, y, groups, models, test_ids, split.cv_folds)

    learned = [n for n in ev.metrics if n not in BASELINES]
    best = min(learned, key=lambda n: ev.metrics[n]["mae_hz"])
    info = D.read_info(root)
    metrics = {
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "name": config.name,
        "label": config.label,
        "dataset": {
            "path": str(root),
            "name": (info.get("config") or {}).get("name"),
            "schema_version": info.get("schema_version"),
            "n_runs_total": int(len(runs)),
            "n_runs_ok": len(ok),
            "n_runs_used": int(len(np.unique(groups))),
            "n_windows": int(len(y)),
            "n_windows_train": int((~ev.test_mask).sum()),
            "n_windows_test": int(ev.test_mask.sum()),
            "n_windows_above_label_max": n_above,
        },
        "split": {
            "method": method,
            "test_fraction": split.test_fraction,
            "seed": config.seed,
            "train_run_ids": ev.train_run_ids,
            "test_run_ids": ev.test_run_ids,
        },
        "window": plain["window"],
        "features": {"spec": config.features.to_dict(), "names": names},
        "feature_names": names,
        "models": ev.metrics,
        "best_model": best,
        "cv": ev.cv,
        "versions": _versions(),
        "config": plain,
    }

    with atomic_dir(out) as tmp:
        _write_outputs(tmp, config, metrics, ev, best, y, meta, root)
        metrics["wall_s"] = round(time.perf_counter() - t_start, 3)
        text = json.dumps(_json_safe(metrics), indent=2, allow_nan=False) + "\n"
        (tmp / "metrics.json").write_text(text, encoding="utf-8")
    log.info("best model %s: MAE %.3f Hz (dummy %.3f Hz) -> %s", best, ev.metrics[best]["mae_hz"],
             ev.metrics["dummy"]["mae_hz"], out)
    return metrics


def main() -> None:
    """``python -m pipeline.train [overrides]``: configuration errors are one line, exit code 2."""
    import matplotlib

    matplotlib.use("Agg")
    run_app("train", run, TrainConfig)


if __name__ == "__main__":
    main()
