"""model=cnn: the 1-D CNN on raw windows (pipeline/learning/cnn.py) trained, saved, reloaded and
scored through pipeline.train and pipeline.evaluate, on synthetic runs whose axle signal is a
resonance at the local f1 (tests/conftest_train_helpers.py): the label comes from the
generator of the test data, not from the code under test."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from hydra import compose, initialize_config_dir

from conftest_train_helpers import write_synthetic_dataset
from pipeline import storage
from pipeline.config.checks import ConfigError
from pipeline.learning import cnn as C
from pipeline.learning import evaluation as EV
from pipeline.learning import training as T
from pipeline.learning.bundle import load_bundle, save_bundle
from pipeline.learning.data import windows

CONF = str(Path(__file__).resolve().parents[1] / "conf")
WINDOW = ["window.length_m=20", "window.hop_m=10"]
SMALL = ["model.cnn.regressor.channels=[acc_ms2]", "model.cnn.regressor.widths=[8,16,16,16,16]",
         "model.cnn.regressor.threads=1", "model.cnn.regressor.batch_size=64", "model.cnn.regressor.epochs=30",
         "model.cnn.regressor.epoch_fraction=1.0", "model.cnn.regressor.patience=3", "plots.n_psd_windows=0"]


def _with_stats(root: Path, train: list[int]) -> Path:
    """The meta/stats.json the generator writes: acc_ms2's mean and std, computed here with NumPy."""
    sig = pd.concat([pd.read_parquet(f) for f in sorted(root.rglob("*.parquet")) if "acc_ms2" in
                     pq.read_schema(f).names])
    acc = sig["acc_ms2"].to_numpy()
    on_train = sig["acc_ms2"][sig["run_id"].isin(train)].to_numpy()
    stats = {"columns": {"acc_ms2": {"mean": float(acc.mean()), "std": float(acc.std())}},
             "splits": {"train": {"columns": {"acc_ms2": {"mean": float(on_train.mean()), "std": float(on_train.std())}}}}}
    (root / "meta" / "stats.json").write_text(json.dumps(stats))
    return root


def _compose(name: str, overrides: list[str]):
    with initialize_config_dir(version_base="1.3", config_dir=CONF):
        return compose(name, overrides=overrides)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    base = tmp_path_factory.mktemp("cnn")
    data = write_synthetic_dataset(base / "train", n_runs=16, seed=3, length_m=300.0)
    splits = {"train": list(range(10)), "validation": [10, 11, 12], "test": [13, 14, 15]}
    (data / "meta" / "splits.json").write_text(json.dumps(splits))
    _with_stats(data, splits["train"])
    other = _with_stats(write_synthetic_dataset(base / "other", n_runs=3, seed=8, length_m=300.0), [0, 1, 2])
    metrics = T.run(_compose("train", [f"dataset_dir={data}", f"test_dataset_dir={other}",
                                       f"output_root={base / 'models'}", "name=m", "model=blend", "seed=1",
                                       "intervals.min_band_windows=5", *WINDOW, *SMALL]))
    return base / "models" / "m", metrics, data, other, base


def test_the_cnn_learns_the_resonance_frequency_from_raw_windows(trained):
    """Held-out runs: the label is the synthetic resonator's own frequency (15-45 Hz sections);
    the mean predictor's MAE is ~7 Hz, a network that reads the resonance is far below it."""
    _, metrics, _, _, _ = trained
    cnn, dummy = metrics["models"]["cnn"], metrics["models"]["dummy"]
    assert cnn["r2"] > 0.75, cnn  # 0.84 measured
    assert cnn["mae_hz"] < 0.5 * dummy["mae_hz"], (cnn, dummy)  # 0.40 measured
    assert metrics["test_dataset"]["models"]["cnn"]["overall"]["r2"] > 0.5  # 3 runs of another seed: 0.68


def test_the_weights_of_the_best_early_stopping_epoch_are_kept(trained):
    """The validation MAE recomputed here with the saved model equals the history's best, and
    training went on past it (patience 3), so the last epoch's weights were not kept."""
    folder, metrics, data, _, _ = trained
    model = load_bundle(folder / "models" / "cnn.skops")["pipeline"]
    best = min(model.history, key=lambda h: h["validation_mae_hz"])
    assert len(model.history) == best["epoch"] + 3 or len(model.history) == 30
    stop = model.windows(data, metrics["models"]["cnn"]["early_stopping_run_ids"], 20.0, 10.0, "f1_hz")
    mae = float(np.mean(np.abs(model.predict_windows(stop) - stop.y)))
    assert mae == pytest.approx(best["validation_mae_hz"], rel=1e-5)
    assert metrics["models"]["cnn"]["early_stopping_run_ids"] == [10, 11, 12]  # the validation split


def test_a_row_is_the_mean_over_its_axles_of_the_windows_from_its_first_and_to_its_last_sample(trained):
    """predict_rows for an axle-averaged feature row = the mean over the four axles of the
    network's predictions for two windows of T samples: the one pipeline.data.windows cuts at
    the stretch's start, and the one ending at the stretch's last sample (found here from x_m)."""
    folder, _, data, _, _ = trained
    model = load_bundle(folder / "models" / "cnn.skops")["pipeline"]
    T = model.scales["n_samples"]
    w = windows(data, 20.0, 10.0, ["acc_ms2"], "f1_hz", split=[13], n_samples=T)
    sig = storage.load(data, run_ids=[13], columns=["x_m", "acc_ms2"])
    mean, std = model.scales["channel_mean"][0], model.scales["channel_std"][0]
    speed = np.float32((w.meta["speed_ms"].iloc[0] - model.scales["speed_mean"]) / model.scales["speed_std"])
    expected = {}
    x_start = sig.groupby("axle")["x_m"].min().max()  # the grid starts where the last axle enters
    for k in range(len(w.y)):
        axle, x0 = int(w.meta["axle"].iloc[k]), x_start + 10.0 * int(w.meta["window"].iloc[k])
        acc = sig.loc[sig["axle"] == axle, "acc_ms2"].to_numpy(np.float32)
        x = sig.loc[sig["axle"] == axle, "x_m"].to_numpy()
        last = int(np.flatnonzero(x < x0 + 20.0 - 1e-9)[-1])
        both = np.stack([w.X[k, 0], acc[last + 1 - T:last + 1]])[:, None, :]
        p = model._predict_arrays((both - np.float32(mean)) / np.float32(std), np.full(2, speed))
        expected.setdefault(int(w.meta["window"].iloc[k]), []).append(p.mean())
    rows = pd.DataFrame({"run_id": 13, "axle": 0, "window": sorted(expected), "speed_ms": w.meta["speed_ms"].iloc[0]})
    got = model.predict_rows(data, rows, type("W", (), {"length_m": 20.0, "hop_m": 10.0})(), "f1_hz")
    np.testing.assert_allclose(got, [np.mean(expected[k]) for k in sorted(expected)], rtol=1e-5)
    assert all(len(v) == 4 for v in expected.values())


def test_the_saved_state_reloads_and_evaluate_scores_it_like_training_did(trained):
    """Same process: predictions from the reloaded state equal those of training on the held-out
    rows, and pipeline.evaluate reproduces the test-dataset predictions of pipeline.train."""
    folder, _, _, other, base = trained
    held = pd.read_parquet(folder / "predictions.parquet")
    with zipfile.ZipFile(folder / "models" / "cnn.skops") as z:
        assert "torch" not in z.read("schema.json").decode()  # arrays and settings only
    report = EV.run(_compose("evaluate", [f"model_path={folder}", f"dataset_dir={other}",
                                          f"output_root={base / 'eval'}", "name=e", "plots.n_psd_windows=0"]))
    assert {"cnn", "blend", "ensemble"} <= set(report["models"])
    ev = pd.read_parquet(base / "eval" / "e" / "predictions.parquet")
    tr = pd.read_parquet(folder / "test_dataset" / "predictions.parquet")
    for name in ("cnn", "blend"):
        np.testing.assert_allclose(ev[f"pred_{name}"], tr[f"pred_{name}"], rtol=1e-6)
    assert {"lower_hz", "upper_hz"} <= set(ev.columns) and held["pred_cnn"].notna().all()


def test_the_blend_is_the_mean_of_its_members_wherever_it_is_scored(trained):
    """model=blend: on the held-out runs, on the test dataset and after reloading the saved
    blend, its prediction is the mean of the ensemble's and the network's."""
    folder, metrics, _, other, _ = trained
    assert metrics["models"]["blend"]["members"] == ["ensemble", "cnn"]
    for file in (folder / "predictions.parquet", folder / "test_dataset" / "predictions.parquet"):
        p = pd.read_parquet(file)
        np.testing.assert_allclose(p["pred_blend"], 0.5 * (p["pred_ensemble"] + p["pred_cnn"]), rtol=1e-12)
    blend = load_bundle(folder / "models" / "blend.skops")["pipeline"]
    assert type(blend.models["cnn"]).__name__ == "WindowCNN"
    assert metrics["models"]["blend"]["mae_hz"] < max(metrics["models"][m]["mae_hz"] for m in ("ensemble", "cnn"))


def test_the_same_seed_gives_the_same_network_and_another_seed_another(trained):
    _, _, data, _, _ = trained
    fits = []
    for seed in (5, 5, 6):
        m = C.WindowCNN(channels=["acc_ms2"], widths=[4, 4], epochs=2, epoch_fraction=0.5, threads=1,
                        random_state=seed)
        a, b = m.windows(data, [0, 1, 2], 20.0, 10.0, "f1_hz"), m.windows(data, [10], 20.0, 10.0, "f1_hz")
        fits.append(m.fit_windows(a, b).predict_windows(b))
    np.testing.assert_array_equal(fits[0], fits[1])
    assert np.abs(fits[0] - fits[2]).max() > 1e-3


@pytest.mark.parametrize("override, key, shown", [
    ("model.cnn.regressor.kernel=4", "model.cnn.regressor", "kernel = 4 is not allowed: an odd number"),
    ("model.cnn.regressor.epoch_fraction=0", "model.cnn.regressor", "epoch_fraction = 0"),
    ("model.cnn.regressor.widths=[]", "model.cnn.regressor", "widths = []"),
    ("model.cnn.regressor.crop_fraction=1.5", "model.cnn.regressor", "crop_fraction = 1.5"),
    ("model.cnn.scaler=standard", "model.cnn.scaler", "none: a window model normalises"),
    ("model.cnn.regressor.channels=[acc_ms2,acc_bogie_ms2]", "model.cnn.regressor.channels", "lacks ['acc_bogie_ms2']"),
    ("observable_only=true", "observable_only", "false with the window model 'cnn'"),
    ("model.blend.regressor.members=[ensemble,nope]", "model.blend.regressor.members", "not ['nope']"),
    ("model.blend.regressor.members=[cnn]", "model.blend.regressor", "two or more distinct model names"),
])
def test_bad_settings_are_refused_before_any_model_is_written(trained, tmp_path, override, key, shown):
    _, _, data, _, _ = trained
    if override.startswith("observable_only"):  # needs the flag in the dataset to reach the window-model rule
        data = _with_stats(write_synthetic_dataset(tmp_path / "obs", n_runs=3, observable_max_hz=40.0), [0, 1, 2])
    cfg = _compose("train", [f"dataset_dir={data}", "test_dataset_dir=null", f"output_root={tmp_path / 'm'}",
                             "model=blend" if "blend" in override else "model=cnn", *WINDOW, *SMALL, override])
    with pytest.raises(ConfigError) as err:
        T.run(cfg)
    assert err.value.key == key and shown in str(err.value), str(err.value)
    assert not (tmp_path / "m").exists()


def test_a_state_that_does_not_match_the_network_is_refused_naming_the_file(trained, tmp_path):
    folder, _, _, _, _ = trained
    bundle = load_bundle(folder / "models" / "cnn.skops")
    state = bundle["pipeline"].to_state()
    state["state_dict"].pop("head.2.bias")
    save_bundle({**bundle, "pipeline": state}, tmp_path / "broken.skops")
    with pytest.raises(ConfigError, match=r"window model does not load \(RuntimeError: .*head\.2\.bias"):
        load_bundle(tmp_path / "broken.skops")


def test_without_torch_the_error_names_the_extra(monkeypatch):
    real = C.importlib.util.find_spec
    monkeypatch.setattr(C.importlib.util, "find_spec", lambda name, *a: None if name == "torch" else real(name, *a))
    with pytest.raises(ModuleNotFoundError, match=r"\[torch\] extra.*download\.pytorch\.org/whl/cpu"):
        C.WindowCNN()


def test_early_stopping_runs_are_the_validation_split_or_a_seeded_share_of_the_training_runs():
    from pipeline.learning.window_training import early_stopping_runs

    assert early_stopping_runs([1, 2, 3, 4], [9, 8], seed=0) == ([1, 2, 3, 4], [8, 9])
    runs = list(range(40))
    fit, stop = early_stopping_runs(runs, [], seed=3)
    assert len(stop) == 6 and not set(fit) & set(stop) and sorted(fit + stop) == runs  # round(0.15 x 40)
    assert early_stopping_runs(runs, [], seed=3) == (fit, stop) != early_stopping_runs(runs, [], seed=4)
    with pytest.raises(ValueError, match="needs >= 2 training runs"):
        early_stopping_runs([5], [], seed=0)
