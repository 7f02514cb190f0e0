"""Figures of a training run: predicted (or error) vs true on held-out runs, and the PSD
of a few held-out windows. Matplotlib's object API (no pyplot state), PNG files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline import storage as D
from pipeline.learning.features import FeatureSpec, mean_psd, sleeper_spacing_m

__all__ = ["plot_scatter", "plot_psd_windows"]


def plot_scatter(path: Path, y: np.ndarray, preds: dict[str, np.ndarray], metrics: dict, label: str,
                 error: bool) -> None:
    """One panel per model: prediction (``error``: prediction - truth) against the true label."""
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


def plot_psd_windows(path: Path, root: Path, meta_test: pd.DataFrame, spec: FeatureSpec, n: int) -> None:
    """PSD (sleeper lines removed) of ``n`` held-out windows spread over the label range,
    with their f1 (solid) and f_sim (dashed); nothing is written for ``n = 0``."""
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
