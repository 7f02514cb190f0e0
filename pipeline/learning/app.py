"""Baseline drive-by regressor: ``python -m pipeline.train`` -> ``data/models/<name>/``.

Reads a dataset only through its Parquet files (:func:`pipeline.dataset.load`), builds the
window feature table (:mod:`pipeline.features`: spectral features of the axle acceleration
and the run speed; never track parameters), splits it into training and held-out *runs*
(no run has windows on both sides) and fits and scores scikit-learn models. Optionally
(``label_max_hz``) samples whose label lies above what the simulated subgrade mode can
show are dropped before the split (their number is reported in ``metrics.json``):

* ``dummy``: ``DummyRegressor`` (mean of the training labels);
* ``physics_peak``: the subgrade peak of the axle-averaged PSD (feature ``f_peak_hz``: the
  peak in ``features.peak_band_hz`` before the deepest anti-resonance, sleeper lines
  ``n v / L_sl`` removed and masked) taken as the frequency itself;
* ``physics_calibrated``: the same peak, linearly calibrated on the training runs;
* one model per entry of the ``model`` config group (``conf/model/``): a ``Pipeline`` of a
  scaler and a regressor (``ridge``: Ridge, ``gbrt``: HistGradientBoostingRegressor; the
  default ``all`` trains both).

Output (written to a temporary sibling folder, then renamed into place)::

    data/models/<name>/
      model.joblib           bundle of the best learned model (lowest held-out MAE):
                             {"name", "pipeline", "feature_names", "label", "window", "features"}
      models/<model>.joblib  the same bundle for every model, baselines included
      metrics.json           MAE/RMSE/R2/MAPE per model on held-out runs, dataset, sizes,
                             split run ids, feature names, resolved config, versions
      predictions.parquet    held-out windows: meta columns, y_true, one column per model
      pred_vs_true.png, error_vs_true.png, psd_windows.png
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import hydra
import numpy as np
import pandas as pd
from omegaconf import DictConfig

from pipeline.storage import dataset as D
from pipeline.storage.atomic import atomic_dir
from pipeline.physics.parameters import to_plain
from pipeline.config.paths import CONF_DIR
from pipeline.learning.features import (LABELS, FeatureSpec, PeakFrequencyRegressor, build_feature_table, mean_psd,
                                        ok_run_ids, sleeper_spacing_m)

__all__ = [
    "BASELINES",
    "SCALERS",
    "PeakFrequencyRegressor",
    "Evaluation",
    "validate_config",
    "build_models",
    "split_runs",
    "regression_metrics",
    "fit_and_evaluate",
    "run",
    "main",
]

log = logging.getLogger(__name__)

BASELINES = ("dummy", "physics_peak", "physics_calibrated")
SCALERS = ("standard", "robust", "none")


# ----------------------------------------------------------------------------- models


def _scaler(kind: str):
    from sklearn.preprocessing import RobustScaler, StandardScaler

    return {"standard": StandardScaler(), "robust": RobustScaler(), "none": "passthrough"}[kind]


def _check_model_cfg(model_cfg: Any) -> dict[str, dict]:
    models = to_plain(model_cfg) or {}
    if not isinstance(models, Mapping) or not models:
        raise ValueError(f"model={models!r}: need at least one model, e.g. model=ridge, model=gbrt or model=all")
    for name, spec in models.items():
        if name in BASELINES:
            raise ValueError(f"model.{name}: name clashes with a built-in baseline; baselines: {list(BASELINES)}")
        if not isinstance(spec, Mapping) or not isinstance(spec.get("regressor"), Mapping) \
                or "_target_" not in spec["regressor"]:
            raise ValueError(f"model.{name}={spec!r}: need model.{name}.regressor._target_ (a scikit-learn regressor class)")
        scaler = spec.get("scaler", "standard")
        if scaler not in SCALERS:
            raise ValueError(f"model.{name}.scaler={scaler!r}: unknown scaler; allowed: {list(SCALERS)}")
    return dict(models)


def build_models(model_cfg: Any, feature_names: list[str]) -> dict[str, Any]:
    """The baselines plus one ``Pipeline(scale, reg)`` per entry of ``model_cfg``."""
    from hydra.utils import instantiate
    from sklearn.dummy import DummyRegressor
    from sklearn.pipeline import Pipeline

    models = _check_model_cfg(model_cfg)
    peak = feature_names.index("f_peak_hz")
    out: dict[str, Any] = {
        "dummy": Pipeline([("reg", DummyRegressor(strategy="mean"))]),
        "physics_peak": Pipeline([("reg", PeakFrequencyRegressor(column=peak, calibrate=False))]),
        "physics_calibrated": Pipeline([("reg", PeakFrequencyRegressor(column=peak, calibrate=True))]),
    }
    for name, spec in models.items():
        try:
            reg = instantiate(spec["regressor"])
        except Exception as exc:
            raise ValueError(f"model.{name}.regressor: cannot build {spec['regressor'].get('_target_')!r}: {exc}") from exc
        out[name] = Pipeline([("scale", _scaler(spec.get("scaler", "standard"))), ("reg", reg)])
    return out


# ------------------------------------------------------------------------------ split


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
            raise ValueError(
                f"split.test_run_ids={test}: must be a non-empty proper subset of the runs {runs}"
                + (f"; unknown: {unknown}" if unknown else "")
            )
    else:
        if not (isinstance(test_fraction, (int, float)) and 0 < test_fraction < 1):
            raise ValueError(f"split.test_fraction={test_fraction!r}: must be in (0, 1)")
        n_test = min(max(1, int(round(test_fraction * len(runs)))), len(runs) - 1)
        rng = np.random.default_rng(seed)
        test = sorted(int(i) for i in rng.choice(runs, size=n_test, replace=False))
    train = [i for i in runs if i not in set(test)]
    return train, test


def regression_metrics(y_true: np.ndarray, y_pred: np.ndarray) -> dict[str, float | None]:
    """MAE and RMSE in Hz, R2 (None if y_true is constant), MAPE in percent."""
    from sklearn.metrics import (mean_absolute_error, mean_absolute_percentage_error,
                                 mean_squared_error, r2_score)

    y_true = np.asarray(y_true, dtype=np.float64)
    y_pred = np.asarray(y_pred, dtype=np.float64)
    r2 = float(r2_score(y_true, y_pred)) if y_true.size >= 2 and np.ptp(y_true) > 0 else None
    return {
        "mae_hz": float(mean_absolute_error(y_true, y_pred)),
        "rmse_hz": float(math.sqrt(mean_squared_error(y_true, y_pred))),
        "r2": r2,
        "mape_pct": float(100.0 * mean_absolute_percentage_error(y_true, y_pred)),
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


def fit_and_evaluate(X: np.ndarray, y: np.ndarray, groups: np.ndarray, models: Mapping[str, Any],
                     test_run_ids: list[int], cv_folds: int = 0) -> Evaluation:
    """Fit every model on the windows of the non-held-out runs and score it on the
    windows of ``test_run_ids``. With ``cv_folds >= 2`` also a ``GroupKFold`` (by run) MAE
    over the training runs."""
    from sklearn.base import clone
    from sklearn.model_selection import GroupKFold, cross_val_score

    test_mask = np.isin(groups, test_run_ids)
    train_mask = ~test_mask
    if not test_mask.any() or not train_mask.any():
        raise ValueError(f"split: held-out runs {test_run_ids} leave no training or no test windows")
    assert not set(groups[train_mask]) & set(groups[test_mask])
    train_runs = sorted(int(g) for g in np.unique(groups[train_mask]))
    metrics, fitted, preds, cv = {}, {}, {}, {}
    if cv_folds:
        if cv_folds < 2 or cv_folds > len(train_runs):
            raise ValueError(
                f"split.cv_folds={cv_folds}: must be 0 (off) or 2..{len(train_runs)} (the number of training runs)"
            )
    for name, est in models.items():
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
    return Evaluation(metrics, fitted, preds, test_mask, train_runs, sorted(int(i) for i in test_run_ids), cv)


# ----------------------------------------------------------------------------- config


def _cfg_get(cfg: Any, dotted: str, default: Any = None) -> Any:
    cur = cfg
    for part in dotted.split("."):
        if cur is None:
            return default
        cur = cur.get(part, None) if isinstance(cur, Mapping) or hasattr(cur, "get") else getattr(cur, part, None)
    return default if cur is None else cur


def validate_config(cfg: Any) -> None:
    """Config errors before any data is read (ValueError naming key, value, what is allowed)."""
    label = _cfg_get(cfg, "label")
    if label not in LABELS:
        raise ValueError(f"label={label!r}: unknown label; allowed: {list(LABELS)}")
    for key in ("window.length_m", "window.hop_m"):
        v = _cfg_get(cfg, key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ValueError(f"{key}={v!r}: must be a number > 0 (metres along the track)")
    tf = _cfg_get(cfg, "split.test_fraction", 0.25)
    if _cfg_get(cfg, "split.test_run_ids") is None and (
            isinstance(tf, bool) or not isinstance(tf, (int, float)) or not 0 < tf < 1):
        raise ValueError(f"split.test_fraction={tf!r}: must be in (0, 1)")
    cvf = _cfg_get(cfg, "split.cv_folds", 0)
    if isinstance(cvf, bool) or not isinstance(cvf, int) or cvf < 0 or cvf == 1:
        raise ValueError(f"split.cv_folds={cvf!r}: must be 0 (off) or an integer >= 2")
    lmax = _cfg_get(cfg, "label_max_hz")
    if lmax is not None and (isinstance(lmax, bool) or not isinstance(lmax, (int, float)) or not lmax > 0):
        raise ValueError(f"label_max_hz={lmax!r}: must be null (keep all samples) or a frequency > 0 Hz")
    name = _cfg_get(cfg, "name")
    if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
        raise ValueError(f"name={name!r}: must be a non-empty folder name (no '/', not starting with '.')")
    FeatureSpec.from_config(_cfg_get(cfg, "features"))
    _check_model_cfg(_cfg_get(cfg, "model"))


def _abs(path: str) -> Path:
    from hydra.utils import to_absolute_path

    return Path(to_absolute_path(str(path)))


# ----------------------------------------------------------------------------- output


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


def _plot_scatter(path: Path, y: np.ndarray, preds: dict[str, np.ndarray], metrics: dict, label: str,
                  error: bool) -> None:
    from matplotlib.figure import Figure

    names = list(preds)
    ncol = min(3, len(names))
    nrow = int(math.ceil(len(names) / ncol))
    fig = Figure(figsize=(4.2 * ncol, 3.8 * nrow), layout="constrained")
    axes = fig.subplots(nrow, ncol, squeeze=False, sharex=True, sharey=True)
    lo, hi = float(np.min(y)), float(np.max(y))
    pad = 0.05 * (hi - lo + 1e-9)
    for ax, n in zip(axes.flat, names):
        p = preds[n]
        if error:
            ax.scatter(y, p - y, s=6, alpha=0.5)
            ax.axhline(0.0, color="k", lw=0.8)
            ax.set_ylabel(f"predicted - true {label} [Hz]")
        else:
            ax.scatter(y, p, s=6, alpha=0.5)
            ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], "k-", lw=0.8)
            ax.set_ylabel(f"predicted {label} [Hz]")
        ax.set_xlabel(f"true {label} [Hz]")
        ax.set_title(f"{n}: MAE {metrics[n]['mae_hz']:.2f} Hz")
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[len(names):]:
        ax.set_visible(False)
    fig.suptitle("held-out runs: " + ("error vs true frequency" if error else "predicted vs true"))
    fig.savefig(path, dpi=110)


def _plot_psd(path: Path, root: Path, meta_test: pd.DataFrame, spec: FeatureSpec, n: int) -> None:
    from matplotlib.figure import Figure

    n = min(n, len(meta_test))
    if n <= 0:
        return
    spacing = sleeper_spacing_m(root)
    order = meta_test.sort_values("label").index.to_numpy()
    pick = order[np.unique(np.linspace(0, len(order) - 1, n).round().astype(int))]
    fig = Figure(figsize=(7.5, 4.5), layout="constrained")
    ax = fig.subplots()
    for i in pick:
        row = meta_test.loc[i]
        axles = None if int(row.axle) == 0 else [int(row.axle)]  # axle 0: mean over the axles
        sig = D.load(root, run_ids=[int(row.run_id)], axles=axles, columns=["axle", "x_m", "acc_ms2"])
        segs, xs = [], []
        for _, s in sig.groupby("axle"):
            x = s["x_m"].to_numpy()
            m = (x >= row.x_start_m) & (x < row.x_end_m)
            segs.append(s["acc_ms2"].to_numpy(np.float64)[m])
            xs.append(x[m])
        f, p = mean_psd(segs, float(row.fs_hz), spec, xs, spacing)
        sel = f <= max(spec.band_max_hz, spec.peak_band_hz[1]) * 1.2
        who = "axles 1-4" if axles is None else f"axle {int(row.axle)}"
        line, = ax.semilogy(f[sel], p[sel] + 1e-30, lw=1.0,
                            label=f"run {int(row.run_id)} {who} x {row.x_start_m:.0f}-{row.x_end_m:.0f} m")
        c = line.get_color()
        if "f1_hz_mean" in row and math.isfinite(row.f1_hz_mean):
            ax.axvline(row.f1_hz_mean, color=c, ls="-", lw=0.8, alpha=0.8)
        if "fsim_hz_mean" in row and math.isfinite(row.fsim_hz_mean):
            ax.axvline(row.fsim_hz_mean, color=c, ls="--", lw=0.8, alpha=0.8)
    ax.axvspan(*spec.peak_band_hz, color="0.9", zorder=0, label="subgrade band")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("acceleration PSD [(m/s$^2$)$^2$/Hz]")
    ax.set_title("held-out windows: PSD (sleeper lines removed), f1 (solid) and f_sim (dashed)")
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    fig.savefig(path, dpi=110)


# -------------------------------------------------------------------------------- run


def run(cfg: Any) -> dict[str, Any]:
    """Train and evaluate as configured (``conf/train.yaml``); returns the metrics dict."""
    import joblib

    cfg_plain = to_plain(cfg)
    validate_config(cfg_plain)
    root = _abs(cfg_plain["dataset_dir"])
    out = _abs(cfg_plain.get("output_root", "data/models")) / cfg_plain["name"]
    split_cfg = cfg_plain.get("split") or {}
    seed = int(cfg_plain.get("seed", 0))
    t_start = time.perf_counter()

    ok, runs = ok_run_ids(root)
    log.info("dataset %s: %d runs, %d complete with status ok", root, len(runs), len(ok))
    if len(ok) < 2:
        raise ValueError(
            f"split: need >= 2 complete runs with status 'ok' in {root} to hold runs out, got {len(ok)} ({ok})"
        )
    lengths = runs.loc[runs["run_id"].isin(ok), "length_m"].astype(float)
    length_m = float(cfg_plain["window"]["length_m"])
    if lengths.notna().any() and length_m > lengths.min():
        raise ValueError(
            f"window.length_m={length_m:g} is longer than the shortest run ({lengths.min():g} m); "
            f"allowed: 0 < window.length_m <= {lengths.min():g} (less the axle spread)"
        )

    X, y, groups, meta = build_feature_table(root, cfg_plain, run_ids=ok)
    spec = FeatureSpec.from_config(cfg_plain.get("features"))
    names = spec.names()
    assert X.shape[1] == len(names)
    label_max = cfg_plain.get("label_max_hz")
    n_above = 0
    if label_max is not None:
        keep = y <= float(label_max)
        n_above = int((~keep).sum())
        log.info("label_max_hz=%g: dropped %d of %d samples with a larger %s", label_max, n_above, len(y),
                 cfg_plain["label"])
        X, y, groups, meta = X[keep], y[keep], groups[keep], meta.loc[keep].reset_index(drop=True)
    meta["label"] = y
    log.info("feature table: %d windows x %d features from %d runs (%.1f s)", *X.shape,
             len(np.unique(groups)), time.perf_counter() - t_start)

    train_ids, test_ids = split_runs(groups, split_cfg.get("test_fraction", 0.25), seed,
                                     split_cfg.get("test_run_ids"))
    log.info("split: %d training runs, %d held-out runs %s", len(train_ids), len(test_ids), test_ids)
    models = build_models(cfg_plain["model"], names)
    ev = fit_and_evaluate(X, y, groups, models, test_ids, int(split_cfg.get("cv_folds", 0) or 0))

    learned = [n for n in ev.metrics if n not in BASELINES]
    best = min(learned, key=lambda n: ev.metrics[n]["mae_hz"])
    info = D.read_info(root)
    metrics = {
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "name": cfg_plain["name"],
        "label": cfg_plain["label"],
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
            "method": "held-out runs" if split_cfg.get("test_run_ids") is None else "given held-out runs",
            "test_fraction": split_cfg.get("test_fraction"),
            "seed": seed,
            "train_run_ids": ev.train_run_ids,
            "test_run_ids": ev.test_run_ids,
        },
        "window": cfg_plain["window"],
        "features": {"spec": spec.to_dict(), "names": names},
        "feature_names": names,
        "models": ev.metrics,
        "best_model": best,
        "cv": ev.cv,
        "versions": _versions(),
        "config": cfg_plain,
    }

    with atomic_dir(out) as tmp:
        (tmp / "models").mkdir()
        bundle_common = {"feature_names": names, "label": cfg_plain["label"], "window": cfg_plain["window"],
                         "features": metrics["features"]["spec"]}
        for n, model in ev.models.items():
            joblib.dump({"name": n, "pipeline": model, **bundle_common}, tmp / "models" / f"{n}.joblib")
        joblib.dump({"name": best, "pipeline": ev.models[best], **bundle_common}, tmp / "model.joblib")
        pred = meta.loc[ev.test_mask].reset_index(drop=True)
        pred = pred.rename(columns={"label": "y_true"})
        for n, p in ev.predictions.items():
            pred[f"pred_{n}"] = p
        pred.to_parquet(tmp / "predictions.parquet", index=False)
        yt = y[ev.test_mask]
        _plot_scatter(tmp / "pred_vs_true.png", yt, ev.predictions, ev.metrics, cfg_plain["label"], error=False)
        _plot_scatter(tmp / "error_vs_true.png", yt, ev.predictions, ev.metrics, cfg_plain["label"], error=True)
        meta_test = meta.loc[ev.test_mask]
        _plot_psd(tmp / "psd_windows.png", root, meta_test, spec, int(_cfg_get(cfg_plain, "plots.n_psd_windows", 4)))
        metrics["wall_s"] = round(time.perf_counter() - t_start, 3)
        text = json.dumps(_json_safe(metrics), indent=2, allow_nan=False) + "\n"
        (tmp / "metrics.json").write_text(text, encoding="utf-8")
    log.info("best model %s: MAE %.3f Hz (dummy %.3f Hz) -> %s", best, ev.metrics[best]["mae_hz"],
             ev.metrics["dummy"]["mae_hz"], out)
    return metrics


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="train")
def main(cfg: DictConfig) -> None:
    """Hydra entry point: ``python -m pipeline.train [overrides]``."""
    import matplotlib

    matplotlib.use("Agg")
    run(cfg)


if __name__ == "__main__":
    main()
