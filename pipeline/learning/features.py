"""Drive-by features: spectral features of the axle acceleration in windows along the track.

Only the measured quantities are used as inputs: the axle vertical acceleration
``acc_ms2`` (its time base ``t_s`` and position ``x_m``), the run's train speed
``speed_ms`` from ``runs.parquet`` and the sleeper spacing ``L_sl`` of the dataset config
(``infrastructure.sleeper_spacing_m`` in ``meta/info.json``). Track parameters
(``h_su_m``, ``e_su_pa``, ...) never enter the features; the ground truth (``f1_hz`` or
``fsim_hz``) only gives the label (the columns: docs/data-format.md; how f1 and f_sim
are computed along the track: docs/model.md, section 5).

Samples
-------
The windows along the track come from :func:`pipeline.learning.windows.make_windows`
(the same stretches of track for every axle). With ``axle_average`` (default) a sample is
one (run, window): the PSD is averaged over the four axles that passed that stretch (4x
the averaging) and ``axle`` is 0 in the meta table; otherwise a sample is one (run, axle,
window). The label is the mean of the label column over the sample's rows.

Spectrum
--------
1. Sleeper lines: the sleeper-passing excitation is periodic in *position* (period L_sl),
   so per axle window its first ``sleeper_harmonics`` harmonics of ``2 pi x_m / L_sl`` (and
   the mean) are fitted by least squares and subtracted (0: off).
2. PSD: Welch (Hann, ``nperseg`` samples, 50 % overlap, constant detrend, one-sided density
   in (m/s^2)^2/Hz) of each axle window, averaged over the axles.
3. Peak / notch search: the log-PSD smoothed over ``smooth_bins`` bins, bins within
   ``sleeper_mask_hz`` of a sleeper line ``n v / L_sl`` (n = 1..6) excluded.

Feature vector (in this order, see :meth:`FeatureSpec.names`)
--------------------------------------------------------------
* ``logpsd_<lo>_<hi>hz`` (``band_min_hz`` .. ``band_max_hz`` in steps of
  ``band_width_hz``; default one band, 0-100 Hz: the excitation level; 20 bands of 5 Hz
  scored a little lower on ``test_small``, the shape bands carry the spectrum): ``log10``
  of the band power (PSD integrated over the bins with ``lo <= f < hi``) in (m/s^2)^2;
* ``shape_<lo>_<hi>hz`` (``shape_band_hz`` in steps of ``shape_width_hz``; default 24
  bands of 4 Hz over 4-100 Hz: the bogie modes, the subgrade peak and notch, and the
  55-70 Hz axle/ballast mode that moves up with the support stiffness): ``log10`` of the
  band power divided by the power of the whole shape band (spectral shape, independent of
  the excitation level). With the default ``nperseg`` 256 at 1 kHz (3.9 Hz bins) each band
  holds one PSD bin, averaged over twice as many Welch segments as with 512 samples: half
  the variance per feature, which scored better on ``test_small`` (docs/training.md);
* ``f_peak_hz``: the subgrade peak: in ``peak_band_hz`` (default 12-45 Hz) the bin ``i``
  maximising the drop of the smoothed log-PSD to its deepest bin ``j`` (the anti-resonance)
  with ``notch_ratio[0] < f_j / f_i <= notch_ratio[1]`` (physics baseline's input);
* ``f_notch_hz``: that anti-resonance ``f_j``;
* ``peak_notch_db``: the drop in dB (``10 log10 PSD_i / PSD_j``);
* ``f_centroid_hz``: power-weighted mean frequency of the PSD over ``peak_band_hz``;
* ``log10_rms_ms2``: ``log10`` of the window's RMS acceleration (mean removed; before the
  sleeper lines are removed; RMS over the axles);
* ``speed_ms``: the run's speed (only if ``use_speed``);
* ``ctx_<name>`` for each of the above (only if ``context_windows`` > 0): the mean of that
  feature over the neighbouring windows of the same run and axle, up to ``context_windows``
  on each side (the window itself where it has none). The support changes over tens of
  metres, so a pass's neighbouring stretches are a second, independent look at the
  excitation of nearly the same track (measured on ``test_small``: R2 of f_sim 0.93 -> 0.94);
* ``vehicle_axle_mass_kg``, ``vehicle_static_axle_load_n`` (only if ``use_vehicle``): the
  measuring vehicle as its operator knows it, from ``runs.parquet``. The unsprung mass and
  the axle load move the coupled wheel/track modes, so a model trained on a vehicle mix
  needs them (docs/training.md, "Other vehicles and tracks").

The whole-dataset table (every window of every run) is :mod:`pipeline.learning.feature_table`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, List

import numpy as np
from scipy import signal as sps
from scipy.ndimage import uniform_filter1d

from pipeline.config.checks import config_error, flag, integer, number, pair

__all__ = [
    "LABELS",
    "OBSERVABLE",
    "FeatureSpec",
    "remove_sleeper_lines",
    "window_psd",
    "mean_psd",
    "peak_and_notch",
    "window_features",
    "VEHICLE_FEATURES",
]

log = logging.getLogger(__name__)

LABELS = ("f1_hz", "fsim_hz")
#: signal flag averaged per sample into the meta table (``label_observable_mean``: the share of
#: the sample's rows whose f1 label the MBS can show; docs/data-format.md)
OBSERVABLE = "label_observable"
_TINY = 1e-30
#: ``runs.parquet`` columns appended with ``use_vehicle``: what an operator knows of the measuring
#: vehicle (its unsprung mass and its static axle load, payload included)
VEHICLE_FEATURES = ("vehicle_axle_mass_kg", "vehicle_static_axle_load_n")
_N_SLEEPER_LINES = 6  # sleeper lines n v / L_sl masked in the peak / notch search, n = 1..6


# --------------------------------------------------------------------------- config


def _edges(lo: float, hi: float, width: float) -> np.ndarray:
    return lo + width * np.arange(int(round((hi - lo) / width)) + 1)


@dataclass(kw_only=True)
class FeatureSpec:
    """Feature settings (``features``), see the module docstring."""

    nperseg: int = integer(256, ge=16, doc="Welch segment length [samples]; fs/nperseg is the resolution")
    band_min_hz: float = number(0.0, ge=0, doc="absolute log band powers from ...")
    band_max_hz: float = number(100.0, gt=0, doc="... to this frequency [Hz]")
    band_width_hz: float = number(100.0, gt=0, doc="... in bands of this width [Hz]")
    shape_band_hz: List[float] = pair([4.0, 100.0], ge=0, doc="spectral shape band [lo, hi] [Hz]")
    shape_width_hz: float = number(4.0, gt=0, doc="shape bands of this width [Hz]")
    peak_band_hz: List[float] = pair([12.0, 45.0], ge=0, doc="subgrade peak search band [lo, hi] [Hz]")
    notch_ratio: List[float] = pair([1.03, 1.4], ge=1, doc="anti-resonance in (lo, hi] x the peak frequency")
    smooth_bins: int = integer(3, ge=1, doc="moving average of the log-PSD [bins] for the peak/notch search")
    sleeper_harmonics: int = integer(6, ge=0, doc="harmonics of 2 pi x / L_sl removed per axle window (0: off)")
    sleeper_mask_hz: float = number(5.0, ge=0, doc="peak/notch search skips bins within this of n v / L_sl [Hz]")
    axle_average: Any = flag(True, doc="one sample per (run, window), PSD averaged over the axles")
    use_speed: Any = flag(True, doc="add speed_ms from runs.parquet")
    use_vehicle: Any = flag(False, doc="add the vehicle's axle mass and static axle load from runs.parquet "
                            "(VEHICLE_FEATURES)")
    context_windows: int = integer(1, ge=0, le=20, doc="neighbour windows on each side whose mean features are "
                                                       "appended (ctx_<name>); 0: off")

    def rules(self):
        if self.band_min_hz >= self.band_max_hz:
            yield "band_max_hz", self.band_max_hz, f"a number > features.band_min_hz ({self.band_min_hz:g})"
            return
        for key, (lo, hi) in (("band_width_hz", (self.band_min_hz, self.band_max_hz)),
                              ("shape_width_hz", self.shape_band_hz)):
            n = (hi - lo) / getattr(self, key)
            if abs(n - round(n)) > 1e-6 or round(n) < 1:
                yield key, getattr(self, key), f"a width that divides the band {lo:g}-{hi:g} Hz into whole bands"

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @property
    def band_edges_hz(self) -> np.ndarray:
        return _edges(self.band_min_hz, self.band_max_hz, self.band_width_hz)

    @property
    def shape_edges_hz(self) -> np.ndarray:
        return _edges(*self.shape_band_hz, self.shape_width_hz)

    def names(self) -> list[str]:
        """Names of the feature vector of a sample (:meth:`window_names`, then their ``ctx_`` means)."""
        own = self.window_names()
        return (own + ([f"ctx_{n}" for n in own] if self.context_windows else [])
                + (list(VEHICLE_FEATURES) if self.use_vehicle else []))

    def window_names(self) -> list[str]:
        """Names of :func:`window_features`' vector: the features of one window on its own."""
        out = []
        for prefix, e in (("logpsd", self.band_edges_hz), ("shape", self.shape_edges_hz)):
            out += [f"{prefix}_{lo:g}_{hi:g}hz" for lo, hi in zip(e[:-1], e[1:])]
        out += ["f_peak_hz", "f_notch_hz", "peak_notch_db", "f_centroid_hz", "log10_rms_ms2"]
        if self.use_speed:
            out.append("speed_ms")
        return out

    def check_sampling(self, fs_hz: float, where: str = "") -> None:
        """:class:`~pipeline.config.checks.ConfigError` for bands a sampling rate cannot resolve."""
        nyq = fs_hz / 2.0
        reach = {"band_max_hz": self.band_max_hz, "shape_band_hz": self.shape_band_hz[1],
                 "peak_band_hz": self.peak_band_hz[1] * self.notch_ratio[1]}
        key = max(reach, key=reach.get)
        if reach[key] > nyq:
            what = " (peak_band_hz[1] x notch_ratio[1])" if key == "peak_band_hz" else ""
            raise config_error(f"features.{key}", getattr(self, key),
                               f"bands up to the Nyquist frequency {nyq:g} Hz{where}; it reaches "
                               f"{reach[key]:g} Hz{what}")
        df = fs_hz / self.nperseg
        for key in ("band_width_hz", "shape_width_hz"):
            if getattr(self, key) < df:
                raise config_error(f"features.{key}", getattr(self, key),
                                   f"a width >= the PSD resolution fs/nperseg = {df:.3g} Hz{where}: raise "
                                   "features.nperseg or widen the bands")


# -------------------------------------------------------------------------- features


def remove_sleeper_lines(acc: np.ndarray, x_m: np.ndarray, spacing_m: float, n_harmonics: int) -> np.ndarray:
    """``acc`` minus its least-squares fit by the mean and ``n_harmonics`` harmonics of
    ``2 pi x_m / spacing_m`` (the sleeper-passing excitation is periodic in position)."""
    acc = np.asarray(acc, dtype=np.float64)
    if n_harmonics <= 0:
        return acc
    phase = 2.0 * np.pi * np.asarray(x_m, dtype=np.float64) / float(spacing_m)
    n = np.arange(1, n_harmonics + 1)
    basis = np.column_stack([np.ones_like(phase), np.cos(np.outer(phase, n)), np.sin(np.outer(phase, n))])
    coef, *_ = np.linalg.lstsq(basis, acc, rcond=None)
    return acc - basis @ coef


def window_psd(acc: np.ndarray, fs_hz: float, nperseg: int = 512) -> tuple[np.ndarray, np.ndarray]:
    """Welch PSD (Hann, 50 % overlap, constant detrend, one-sided density) of one window."""
    acc = np.asarray(acc, dtype=np.float64)
    if acc.ndim != 1:
        raise ValueError(f"window_psd: acc must be 1-D, got shape {acc.shape}")
    if acc.size < nperseg:
        raise config_error("features.nperseg", nperseg, f"a segment length <= the {acc.size} samples of the window")
    return sps.welch(acc, fs=fs_hz, window="hann", nperseg=nperseg, noverlap=nperseg // 2,
                     detrend="constant", scaling="density")


def _as_list(a: Any) -> list[np.ndarray]:
    if isinstance(a, np.ndarray) and a.ndim == 1:
        return [a]
    return [np.asarray(s, dtype=np.float64) for s in a]


def mean_psd(accs: np.ndarray | Sequence[np.ndarray], fs_hz: float, spec: FeatureSpec,
             x_m: np.ndarray | Sequence[np.ndarray] | None = None,
             sleeper_spacing_m: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """PSD of one window averaged over its axle segments ``accs`` (one 1-D array or a list),
    each with its sleeper lines removed first when ``x_m`` and ``sleeper_spacing_m`` are given."""
    segs = _as_list(accs)
    xs = _as_list(x_m) if x_m is not None else [None] * len(segs)
    psds = []
    for acc, x in zip(segs, xs):
        if x is not None and sleeper_spacing_m:
            acc = remove_sleeper_lines(acc, x, sleeper_spacing_m, spec.sleeper_harmonics)
        f, p = window_psd(acc, fs_hz, spec.nperseg)
        psds.append(p)
    return f, np.mean(psds, axis=0)


def _sleeper_mask(f: np.ndarray, spec: FeatureSpec, speed_ms: float | None, spacing_m: float | None) -> np.ndarray:
    keep = np.ones(f.size, dtype=bool)
    if speed_ms and spacing_m and spec.sleeper_mask_hz > 0 and math.isfinite(speed_ms):
        for n in range(1, _N_SLEEPER_LINES + 1):
            keep &= np.abs(f - n * speed_ms / spacing_m) > spec.sleeper_mask_hz
    return keep


def peak_and_notch(f: np.ndarray, p: np.ndarray, spec: FeatureSpec, speed_ms: float | None = None,
                   sleeper_spacing_m: float | None = None) -> tuple[float, float, float]:
    """(f_peak_hz, f_notch_hz, peak_notch_db): the subgrade peak and the anti-resonance above it.

    Over the smoothed log-PSD (sleeper lines masked), the peak bin ``i`` in
    ``spec.peak_band_hz`` and notch bin ``j`` with ``notch_ratio[0] < f_j/f_i <= notch_ratio[1]``
    that maximise ``log PSD_i - log PSD_j``. Without any admissible pair: the band's maximum,
    the notch at ``notch_ratio[1]`` times it and 0 dB.
    """
    logp = np.log10(np.asarray(p, dtype=np.float64) + _TINY)
    if spec.smooth_bins > 1:
        logp = uniform_filter1d(logp, spec.smooth_bins, mode="nearest")
    keep = _sleeper_mask(f, spec, speed_ms, sleeper_spacing_m)
    lo, hi = spec.peak_band_hz
    cand = np.flatnonzero((f >= lo) & (f <= hi) & keep)
    if cand.size == 0:
        cand = np.flatnonzero((f >= lo) & (f <= hi))
    if cand.size == 0:
        raise config_error("features.peak_band_hz", spec.peak_band_hz, "a band holding at least one PSD bin")
    r0, r1 = spec.notch_ratio
    masked = np.where(keep, logp, np.inf)
    best = (-np.inf, 0, 0)
    for i in cand:
        js = np.flatnonzero((f > r0 * f[i]) & (f <= r1 * f[i]))
        if js.size == 0:
            continue
        j = int(js[np.argmin(masked[js])])
        drop = logp[i] - masked[j]
        if drop > best[0]:
            best = (drop, int(i), j)
    if not math.isfinite(best[0]):
        i = int(cand[np.argmax(logp[cand])])
        return float(f[i]), float(r1 * f[i]), 0.0
    return float(f[best[1]]), float(f[best[2]]), float(10.0 * best[0])


def _band_powers(f: np.ndarray, p: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """PSD integrated over the bins with ``lo <= f < hi`` of each band."""
    idx = np.searchsorted(edges, f, side="right") - 1
    valid = (idx >= 0) & (idx < edges.size - 1)
    return np.bincount(idx[valid], weights=p[valid], minlength=edges.size - 1) * float(f[1] - f[0])


def window_features(acc: np.ndarray | Sequence[np.ndarray], fs_hz: float, spec: FeatureSpec | None = None,
                    speed_ms: float | None = None, x_m: np.ndarray | Sequence[np.ndarray] | None = None,
                    sleeper_spacing_m: float | None = None) -> np.ndarray:
    """Feature vector of one window (see the module docstring for the names).

    ``acc``: the window's acceleration, one 1-D array or one per axle (the PSD is averaged
    over them); ``x_m`` the matching positions (needed to remove the sleeper lines, with
    ``sleeper_spacing_m``). Returns a float64 array of length ``len(spec.window_names())``;
    ``speed_ms`` is required when ``spec.use_speed``.
    """
    spec = spec or FeatureSpec()
    segs = _as_list(acc)
    f, p = mean_psd(segs, fs_hz, spec, x_m, sleeper_spacing_m)
    logbands = np.log10(_band_powers(f, p, spec.band_edges_hz) + _TINY)
    shape = _band_powers(f, p, spec.shape_edges_hz)
    shape = np.log10((shape + _TINY) / (shape.sum() + _TINY))
    f_peak, f_notch, drop_db = peak_and_notch(f, p, spec, speed_ms, sleeper_spacing_m)
    lo, hi = spec.peak_band_hz
    sel = (f >= lo) & (f <= hi)
    ps = p[sel]
    centroid = float(np.sum(f[sel] * ps) / np.sum(ps)) if np.sum(ps) > 0 else 0.5 * (lo + hi)
    rms = math.sqrt(np.mean([np.var(s) for s in segs]))
    feats = [*logbands, *shape, f_peak, f_notch, drop_db, centroid, math.log10(rms + _TINY)]
    if spec.use_speed:
        if speed_ms is None or not math.isfinite(speed_ms):
            raise ValueError("window_features: speed_ms is required with features.use_speed=true")
        feats.append(float(speed_ms))
    return np.asarray(feats, dtype=np.float64)
