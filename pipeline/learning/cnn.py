"""A deep baseline on raw windows: ``model=cnn``, a small 1-D convolutional network (torch, the
CPU build of the ``[torch]`` extra) that reads the acceleration channels of each axle's window
as :func:`pipeline.data.windows` cuts them, the path a user's own training code takes.

* Input: ``x[C, T]``, every acceleration channel (``acc_ms2``, ``acc_bogie_ms2``, ``acc_bogie_centre_ms2``,
  ``acc_car_body_ms2`` by default), standardised with the train split's mean and std of
  ``meta/stats.json`` (``normalize=True``), and the run speed [m/s] (standardised) beside the
  pooled features: the sleeper-passing and wheel-rotation lines move with the speed.
* Network: ``len(widths)`` blocks of Conv1d (``kernel``, stride 2), BatchNorm and ReLU; each
  channel's mean over time (an energy in a learned band), ``log1p``; a 64-unit hidden layer;
  one output, the standardised label.
* Fit: Adam with weight decay on the mean squared error, mini-batches of ``batch_size``
  windows, the learning rate halved after every ``patience // 2`` epochs without a better
  validation MAE; an epoch is a random ``epoch_fraction`` of the training windows (the four axles of
  a stretch of track carry nearly the same information; a quarter per epoch is four times
  the early-stopping checks for the same work); with ``crop_fraction`` < 1 each batch is a
  random stretch of that share of its windows (the network pools over time); early stopping on the mean absolute error of the ``validation`` runs (the best
  epoch's weights are kept; ``patience`` epochs without improvement stop it), within
  ``max_train_minutes``. The seed fixes the initial weights and the batch order
  (``torch.manual_seed``; single-process data loading).
* Prediction for a row of the feature table (:mod:`pipeline.learning.feature_table`), whose
  label is the mean over the stretch ``[x0, x0 + length_m)`` of the grid (``window.length_m``,
  ``window.hop_m``): a window of ``T`` samples (fixed in time, :mod:`pipeline.learning.data`)
  covers the whole stretch only at the training data's top speed, so each axle's prediction is
  the mean of two windows, one from the stretch's first sample and one to its last; with
  ``features.axle_average`` the mean over the axles. (The label over the first ``T`` samples
  alone explains R2 0.948 of the stretch label on ``train_small``: the network would be
  scored on a stretch it had not seen.)

Saved without pickle (:func:`WindowCNN.to_state`): a dict of its configuration, the
normalisation and the network's state dict as NumPy arrays, which the model bundle
(:mod:`pipeline.learning.bundle`, ``skops``) stores with the types it already trusts.
"""

from __future__ import annotations

import importlib.util
import logging
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["ACCELERATION_CHANNELS", "STATE_KIND", "WindowCNN"]

log = logging.getLogger(__name__)

#: the acceleration channels of a dataset's signals, the network's input by default
ACCELERATION_CHANNELS = ("acc_ms2", "acc_bogie_ms2", "acc_bogie_centre_ms2", "acc_car_body_ms2")
#: ``kind`` of a saved state (the ``pipeline`` entry of a bundle)
STATE_KIND = "pipeline.learning.cnn.WindowCNN"
TORCH_HINT = ("torch, the [torch] extra: pip install -e '.[torch]' --extra-index-url "
              "https://download.pytorch.org/whl/cpu (make train-cnn installs it)")


def _torch():
    if importlib.util.find_spec("torch") is None:
        raise ModuleNotFoundError(TORCH_HINT)
    import torch

    return torch


def _check(name: str, value: Any, ok: bool, allowed: str) -> None:
    if not ok:
        raise ValueError(f"{name} = {value!r} is not allowed: {allowed}")


def _network(n_channels: int, widths: tuple[int, ...], kernel: int):
    """The torch module (module docstring): conv blocks, log1p of the time means, the head."""
    torch = _torch()
    nn = torch.nn

    class Net(nn.Module):
        def __init__(self):
            super().__init__()
            blocks, c = [], n_channels
            for w in widths:
                blocks += [nn.Conv1d(c, w, kernel, stride=2, padding=kernel // 2), nn.BatchNorm1d(w), nn.ReLU()]
                c = w
            self.conv = nn.Sequential(*blocks)
            self.head = nn.Sequential(nn.Linear(c + 1, 64), nn.ReLU(), nn.Linear(64, 1))

        def forward(self, x, speed):
            pooled = torch.log1p(self.conv(x).mean(dim=-1))
            return self.head(torch.cat([pooled, speed[:, None]], dim=1))[:, 0]

    return Net()


class WindowCNN:
    """The 1-D CNN regressor of the module docstring; the ``cnn`` entry of ``conf/model/``
    (``regressor._target_``). Sizes in windows and samples, times in minutes, rates per step."""

    def __init__(self, channels: list[str] | tuple[str, ...] = ACCELERATION_CHANNELS,
                 widths: list[int] | tuple[int, ...] = (16, 32, 32, 32, 32), kernel: int = 5, epochs: int = 200,
                 epoch_fraction: float = 0.25, crop_fraction: float = 0.75, batch_size: int = 128,
                 learning_rate: float = 2e-3, weight_decay: float = 1e-4, patience: int = 16,
                 max_train_minutes: float = 5.5, threads: int = 2, random_state: int = 0):
        channels, widths = [str(c) for c in channels], [int(w) for w in widths]
        _check("channels", channels, len(channels) >= 1 and len(set(channels)) == len(channels),
               "one or more distinct signal columns, e.g. [acc_ms2, acc_bogie_ms2, acc_car_body_ms2]")
        _check("widths", widths, 1 <= len(widths) <= 8 and min(widths) >= 1, "1-8 channel counts >= 1")
        _check("kernel", kernel, isinstance(kernel, int) and kernel >= 1 and kernel % 2 == 1,
               "an odd number of samples >= 1")
        for name, value in (("epochs", epochs), ("batch_size", batch_size), ("patience", patience),
                            ("threads", threads)):
            _check(name, value, isinstance(value, int) and not isinstance(value, bool) and value >= 1,
                   "a whole number >= 1")
        for name, value in (("learning_rate", learning_rate), ("max_train_minutes", max_train_minutes)):
            _check(name, value, isinstance(value, (int, float)) and value > 0, "a number > 0")
        _check("epoch_fraction", epoch_fraction, isinstance(epoch_fraction, (int, float)) and 0 < epoch_fraction <= 1,
               "a share of the training windows in (0, 1]")
        _check("crop_fraction", crop_fraction, isinstance(crop_fraction, (int, float)) and 0 < crop_fraction <= 1,
               "a share of the window in (0, 1] (1: no cropping)")
        _check("weight_decay", weight_decay, isinstance(weight_decay, (int, float)) and weight_decay >= 0,
               "a number >= 0")
        _torch()  # refused before any data is read when torch is missing
        self.channels, self.widths, self.kernel = channels, widths, int(kernel)
        self.epochs, self.batch_size, self.patience = int(epochs), int(batch_size), int(patience)
        self.epoch_fraction, self.crop_fraction = float(epoch_fraction), float(crop_fraction)
        self.learning_rate, self.weight_decay = float(learning_rate), float(weight_decay)
        self.max_train_minutes, self.threads, self.random_state = float(max_train_minutes), int(threads), int(random_state)
        self.net = None
        self.scales: dict[str, Any] = {}
        self.history: list[dict[str, float]] = []

    def hyperparameters(self) -> dict[str, Any]:
        return {"channels": list(self.channels), "widths": list(self.widths), "kernel": self.kernel,
                "epochs": self.epochs, "epoch_fraction": self.epoch_fraction,
                "crop_fraction": self.crop_fraction, "batch_size": self.batch_size, "learning_rate": self.learning_rate,
                "weight_decay": self.weight_decay, "patience": self.patience,
                "max_train_minutes": self.max_train_minutes, "threads": self.threads,
                "random_state": self.random_state}

    def check_dataset(self, root: str | Path, key: str = "model.cnn.regressor.channels") -> None:
        """Refuse (naming ``key``) a dataset whose signals lack an input channel."""
        from pipeline import storage
        from pipeline.config.checks import config_error

        have = [c["name"] for c in storage.read_info(Path(root))["schema"]["signals"]]
        missing = [c for c in self.channels if c not in have]
        if missing:
            raise config_error(key, list(self.channels), f"signal columns of {root}; it lacks {missing}")

    # -- windows --------------------------------------------------------------------------

    def windows(self, root: str | Path, run_ids: list[int], length_m: float, hop_m: float, label: str,
                n_samples: int | None = None):
        """:func:`pipeline.learning.data.windows` of ``run_ids`` with this model's channels,
        normalised with the training data's statistics once fitted (the dataset's own before)."""
        from pipeline.learning.data import window_length_samples, windows

        if n_samples is None:
            n_samples = window_length_samples(root, length_m)
            if self.scales:
                n_samples = min(n_samples, int(self.scales["n_samples"]))
        w = windows(root, length_m, hop_m, self.channels, label, split=sorted(run_ids), n_samples=n_samples,
                    normalize=not self.scales, nan_policy="keep")
        if self.scales:
            w.X[...] = self._standardise(w.X)
        return w

    def _standardise(self, x: np.ndarray) -> np.ndarray:
        """Signals ``x[..., C, samples]`` standardised with the training data's channel mean and std."""
        mean = np.asarray(self.scales["channel_mean"], np.float32)[:, None]
        std = np.asarray(self.scales["channel_std"], np.float32)[:, None]
        return (x - mean) / std

    def _speed(self, meta: pd.DataFrame) -> np.ndarray:
        return ((meta["speed_ms"].to_numpy(np.float64) - self.scales["speed_mean"]) /
                self.scales["speed_std"]).astype(np.float32)

    # -- fit ------------------------------------------------------------------------------

    def fit_windows(self, train, validation) -> "WindowCNN":
        """Fit on the windows ``train`` with early stopping on ``validation``
        (:class:`pipeline.learning.data.Windows`, normalised by the dataset's train statistics)."""
        torch = _torch()
        norm = train.meta.attrs.get("normalization") or {}
        speed = train.meta["speed_ms"].to_numpy(np.float64)
        y = train.y.astype(np.float64)
        keep_train, keep_val = (np.isfinite(w.y) & np.isfinite(w.X).all(axis=(1, 2)) for w in (train, validation))
        self.scales = {"channel_mean": [float(norm[c][0]) for c in self.channels],
                       "channel_std": [float(norm[c][1]) if norm[c][1] > 0 else 1.0 for c in self.channels],
                       "speed_mean": float(speed.mean()), "speed_std": float(speed.std() or 1.0),
                       "label_mean": float(np.nanmean(y)), "label_std": float(np.nanstd(y) or 1.0),
                       "n_samples": int(train.X.shape[2])}
        torch.set_num_threads(self.threads)
        torch.manual_seed(self.random_state)
        self.net = _network(len(self.channels), tuple(self.widths), self.kernel)
        opt = torch.optim.AdamW(self.net.parameters(), lr=self.learning_rate, weight_decay=self.weight_decay)
        X = torch.from_numpy(train.X[keep_train])
        s = torch.from_numpy(self._speed(train.meta.loc[keep_train]))
        t = torch.from_numpy(((train.y[keep_train] - self.scales["label_mean"]) / self.scales["label_std"])
                             .astype(np.float32))
        Xv, sv = validation.X[keep_val], self._speed(validation.meta.loc[keep_val])
        yv = validation.y[keep_val].astype(np.float64)
        best, best_state, waited, t0 = math.inf, None, 0, time.perf_counter()
        generator = torch.Generator().manual_seed(self.random_state)
        crop = max(1, round(self.crop_fraction * X.shape[2]))
        self.history = []
        for epoch in range(self.epochs):
            self.net.train()
            order = torch.randperm(len(t), generator=generator)[:max(1, round(self.epoch_fraction * len(t)))]
            total = 0.0
            for k in range(0, len(order), self.batch_size):
                idx = order[k:k + self.batch_size]
                start = int(torch.randint(0, X.shape[2] - crop + 1, (1,), generator=generator))
                opt.zero_grad()
                loss = torch.nn.functional.mse_loss(self.net(X[idx, :, start:start + crop], s[idx]), t[idx])
                loss.backward()
                opt.step()
                total += float(loss.detach()) * len(idx)
            mae = float(np.mean(np.abs(self._predict_arrays(Xv, sv) - yv))) if len(yv) else math.nan
            minutes = (time.perf_counter() - t0) / 60
            self.history.append({"epoch": epoch + 1, "train_mse": total / len(order), "validation_mae_hz": mae,
                                 "minutes": round(minutes, 3)})
            log.info("cnn epoch %d: training loss %.4f, validation MAE %.3f Hz (%.1f min)", epoch + 1,
                     total / len(order), mae, minutes)
            if mae < best or best_state is None:
                best, waited = mae, 0
                best_state = {k: v.detach().clone() for k, v in self.net.state_dict().items()}
            else:
                waited += 1
                if waited % max(1, self.patience // 2) == 0:  # a plateau: halve the step
                    for group in opt.param_groups:
                        group["lr"] *= 0.5
            if waited >= self.patience or minutes * (epoch + 2) / (epoch + 1) > self.max_train_minutes:
                log.info("cnn: stopped after epoch %d (%s); best validation MAE %.3f Hz", epoch + 1,
                         "no improvement" if waited >= self.patience else "time budget", best)
                break
        self.net.load_state_dict(best_state)
        return self

    # -- predict --------------------------------------------------------------------------

    def _predict_arrays(self, X: np.ndarray, speed: np.ndarray) -> np.ndarray:
        torch = _torch()
        torch.set_num_threads(self.threads)
        self.net.eval()
        out = []
        with torch.no_grad():
            for k in range(0, len(X), 1024):
                out.append(self.net(torch.from_numpy(np.ascontiguousarray(X[k:k + 1024])),
                                    torch.from_numpy(speed[k:k + 1024])).numpy())
        z = np.concatenate(out) if out else np.zeros(0, np.float32)
        return z.astype(np.float64) * self.scales["label_std"] + self.scales["label_mean"]

    def predict_windows(self, w) -> np.ndarray:
        """Predictions [Hz] for windows made by :meth:`windows` (normalised)."""
        return self._predict_arrays(w.X, self._speed(w.meta))

    def _stretch_windows(self, root: str | Path, rid: int, window: Any) -> tuple[pd.DataFrame, np.ndarray]:
        """The windows of run ``rid`` that cover each stretch ``[x0, x0 + length_m)`` of the grid
        ``window``, per axle: ``T`` samples from the stretch's first sample and ``T`` samples to
        its last (one window covers ``T`` samples, the stretch ``length_m / v x fs``: at most
        twice as many at half the top speed of the training data); (keys, X[2 n, C, T])."""
        from pipeline import storage
        from pipeline.learning.data import block_bounds
        from pipeline.learning.windows import make_windows

        sig = storage.load(root, run_ids=[int(rid)], columns=["x_m", *self.channels])
        win = make_windows(sig, window.length_m, window.hop_m)
        first, stop = block_bounds(sig["axle"].to_numpy())
        T = int(self.scales["n_samples"])
        a, b = win["row_start"].to_numpy(), win["row_stop"].to_numpy()
        head = np.clip(a, first[a], stop[a] - T)
        tail = np.clip(b - T, first[a], stop[a] - T)
        signals = self._standardise(np.stack([sig[c].to_numpy(np.float32) for c in self.channels]))
        idx = np.concatenate([head, tail])[:, None] + np.arange(T)[None, :]
        return win[["run_id", "axle", "window"]], np.ascontiguousarray(signals[:, idx].transpose(1, 0, 2))

    def predict_rows(self, root: str | Path, meta: pd.DataFrame, window: Any, label: str) -> np.ndarray:
        """Predictions [Hz] for the rows ``meta`` of a feature table of ``root`` (``run_id``,
        ``axle``: 0 for the mean over the axles, ``window``, ``speed_ms``) on the grid ``window``:
        per axle the mean of the two windows that cover the stretch (:meth:`_stretch_windows`),
        so that the prediction sees the stretch the row's label is averaged over."""
        if meta.empty:
            return np.zeros(0)
        parts = []
        for rid, rows in meta.groupby("run_id", sort=True):
            keys, X = self._stretch_windows(root, int(rid), window)
            speed = np.full(len(X), float(rows["speed_ms"].iloc[0]))
            p = self._predict_arrays(X, self._speed(pd.DataFrame({"speed_ms": speed})))
            parts.append(keys.assign(pred=0.5 * (p[:len(keys)] + p[len(keys):])))
        per_axle = pd.concat(parts, ignore_index=True)
        mean = per_axle.groupby(["run_id", "window"])["pred"].mean().rename("mean_pred")
        keys = meta[["run_id", "axle", "window"]].astype(np.int64)
        merged = keys.merge(per_axle, on=["run_id", "axle", "window"], how="left").merge(
            mean.reset_index(), on=["run_id", "window"], how="left")
        pred = np.where(keys["axle"].to_numpy() == 0, merged["mean_pred"], merged["pred"])
        missing = ~np.isfinite(pred)
        if missing.any():
            raise ValueError(f"cnn: {int(missing.sum())} feature-table rows of {root} have no window "
                             f"(runs {sorted(meta.loc[missing, 'run_id'].unique())})")
        return pred.astype(np.float64)

    # -- state (no pickle) ----------------------------------------------------------------

    def to_state(self) -> dict[str, Any]:
        """Everything needed to predict, as builtins and NumPy arrays (module docstring)."""
        state = {k: v.detach().cpu().numpy().copy() for k, v in self.net.state_dict().items()}
        return {"kind": STATE_KIND, "hyperparameters": self.hyperparameters(),
                "scales": {k: (np.asarray(v, np.float64) if isinstance(v, list) else v) for k, v in self.scales.items()},
                "state_dict": state, "history": [dict(h) for h in self.history]}

    @classmethod
    def from_state(cls, saved: dict[str, Any]) -> "WindowCNN":
        """The fitted model of :meth:`to_state`; a ValueError naming what is wrong otherwise."""
        torch = _torch()
        if not isinstance(saved, dict) or saved.get("kind") != STATE_KIND:
            raise ValueError(f"not a saved {STATE_KIND} (kind {saved.get('kind') if isinstance(saved, dict) else None!r})")
        model = cls(**saved["hyperparameters"])
        model.scales = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in saved["scales"].items()}
        model.history = list(saved.get("history") or [])
        model.net = _network(len(model.channels), tuple(model.widths), model.kernel)
        tensors = {k: torch.from_numpy(np.asarray(v)) for k, v in saved["state_dict"].items()}
        model.net.load_state_dict(tensors, strict=True)  # a missing or extra tensor is an error
        return model
