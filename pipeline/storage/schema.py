"""Dataset schema: file layout, columns (dtype, unit, description), casting, errors.

Column names carry their unit as a suffix (``x_m``, ``acc_ms2``); see ``docs/data-format.md``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc

SCHEMA_VERSION = "1.0"
PART_NAME = "part-0.parquet"
INFO_RELPATH = Path("meta") / "info.json"
RUNS_FILE = "runs.parquet"
SIGNALS_DIR = "signals"
PROFILES_DIR = "profiles"

# name -> (dtype, unit, description). ``run_id`` is the hive partition key: it is encoded in
# the directory name ``run_id=<N>`` and not stored inside the files; readers get int64.
SIGNAL_COLUMNS: dict[str, tuple[str, str, str]] = {
    "run_id": ("int64", "-", "run index (hive partition key, directory run_id=<N>)"),
    "axle": ("int16", "-", "axle number, 1-based"),
    "t_s": ("float64", "s", "time"),
    "x_m": ("float64", "m", "axle position along the track"),
    "acc_ms2": ("float32", "m/s^2", "axle vertical acceleration as measured"),
    "f1_hz": ("float32", "Hz", "ground truth: modeling-solution subgrade frequency at x_m"),
    "fsim_hz": ("float32", "Hz", "ground truth: standstill-MBS subgrade-mode frequency at x_m"),
    "h_su_m": ("float32", "m", "local subgrade height"),
    "rho_su_kgm3": ("float32", "kg/m^3", "local subgrade density"),
    "e_su_pa": ("float32", "Pa", "local subgrade Young's modulus"),
    "c_p_ms": ("float32", "m/s", "local subgrade P-wave speed"),
    "k_su_npm": ("float32", "N/m", "local subgrade stiffness"),
}

PROFILE_COLUMNS: dict[str, tuple[str, str, str]] = {
    "run_id": ("int64", "-", "run index (hive partition key, directory run_id=<N>)"),
    "x_m": ("float64", "m", "position along the track (fixed grid)"),
    "h_su_m": ("float32", "m", "subgrade height"),
    "rho_su_kgm3": ("float32", "kg/m^3", "subgrade density"),
    "e_su_pa": ("float32", "Pa", "subgrade Young's modulus"),
    "c_p_ms": ("float32", "m/s", "subgrade P-wave speed"),
    "k_su_npm": ("float32", "N/m", "subgrade spring to ground, Eq 6"),
    "k_ba_npm": ("float32", "N/m", "ballast spring (ballast -> subgrade), nuisance included"),
    "k_sl_npm": ("float32", "N/m", "sleeper-level spring (sleeper -> ballast), nuisance included"),
    "theta_m": ("float32", "m", "diameter of the ballast and subgrade cylinders (Eq 7 or calibrated)"),
    "m_su_kg": ("float32", "kg", "subgrade cylinder mass, pi/4 theta^2 h_su rho_su"),
    "m_ba_kg": ("float32", "kg", "ballast cylinder mass, pi/4 theta^2 h_ba rho_ba"),
    "f1_hz": ("float32", "Hz", "theoretical subgrade frequency c_p / (4 h_su), Eq 1"),
    "fsim_hz": ("float32", "Hz", "subgrade mode of the standstill MBS with all four sets at x_m (NaN: not identifiable)"),
    "z_irr_m": ("float32", "m", "vertical track irregularity"),
}

RUN_COLUMNS: dict[str, tuple[str, str, str]] = {
    "run_id": ("int64", "-", "run index"),
    "seed": ("int64", "-", "per-run seed (from the dataset seed and run index)"),
    "status": ("string", "-", "'ok' or 'failed'"),
    "error": ("string", "-", "error message, empty if ok"),
    "wall_s": ("float64", "s", "wall-clock time of the run"),
    "speed_ms": ("float64", "m/s", "train speed"),
    "length_m": ("float64", "m", "track length"),
}
_RUN_STATUSES = ("ok", "failed")

# unit by name suffix (docs/data-format.md: names carry their unit as a suffix), for extra columns
_SUFFIX_UNITS = {
    "_kgm3": "kg/m^3", "_ms2": "m/s^2", "_npm": "N/m", "_hz": "Hz", "_kg": "kg",
    "_pa": "Pa", "_ms": "m/s", "_m": "m", "_s": "s", "_n": "N",
}


def _suffix_unit(name: str) -> str:
    for suffix, unit in _SUFFIX_UNITS.items():
        if name.endswith(suffix):
            return unit
    return "-"


class DatasetError(ValueError):
    """Base class for dataset storage errors."""


class NotADatasetError(DatasetError, FileNotFoundError):
    """The folder holds no ``meta/info.json``."""


class SchemaVersionError(DatasetError):
    """``schema_version`` missing or of an incompatible major version."""


# --------------------------------------------------------------------------- helpers


def _root(root: str | os.PathLike) -> Path:
    return Path(root)


def run_paths(root: str | os.PathLike, run_id: int) -> dict[str, Path]:
    """Final file paths of one run: ``{"signals": ..., "profile": ...}``."""
    r = _root(root)
    rid = _check_run_id(run_id)
    return {
        "signals": r / SIGNALS_DIR / f"run_id={rid}" / PART_NAME,
        "profile": r / PROFILES_DIR / f"run_id={rid}" / PART_NAME,
    }


def _check_run_id(run_id: Any) -> int:
    if isinstance(run_id, (bool, np.bool_)) or not isinstance(run_id, (int, np.integer)):
        raise TypeError(f"run_id must be an int, got {run_id!r}")
    if run_id < 0:
        raise ValueError(f"run_id must be >= 0, got {run_id}")
    return int(run_id)


# ------------------------------------------------------------------ column validation


def _columns_of(data: pd.DataFrame | Mapping[str, Any], what: str) -> dict[str, Any]:
    if isinstance(data, pd.DataFrame):
        if not all(isinstance(c, str) for c in data.columns):
            raise ValueError(f"{what}: column names must be str, got {list(data.columns)!r}")
        return {c: data[c] for c in data.columns}
    if isinstance(data, Mapping):
        return dict(data)
    raise TypeError(f"{what} must be a pandas DataFrame or a dict of arrays, got {type(data).__name__}")


def _to_numpy(values: Any) -> np.ndarray:
    if isinstance(values, pd.Series):
        return values.to_numpy(copy=False)
    if isinstance(values, (pa.Array, pa.ChunkedArray)):
        return values.to_numpy(zero_copy_only=False)
    return np.asarray(values)


def _cast_column(name: str, values: Any, dtype: str, what: str) -> pa.Array:
    arr = _to_numpy(values)
    if arr.ndim != 1:
        raise ValueError(f"{what}: column {name!r} must be 1-D, got shape {arr.shape}")
    target = np.dtype(dtype)
    if target.kind == "i":
        if arr.dtype.kind == "f":
            if not (np.all(np.isfinite(arr)) and np.array_equal(arr, np.round(arr))):
                raise ValueError(f"{what}: column {name!r} must hold integers, got non-integral values")
        elif arr.dtype.kind not in "iub":
            raise ValueError(f"{what}: column {name!r} must be integer, got dtype {arr.dtype}")
        if arr.size:
            lo, hi = arr.min(), arr.max()
            info = np.iinfo(target)
            if lo < info.min or hi > info.max:
                raise ValueError(f"{what}: column {name!r} out of range for {dtype}: [{lo}, {hi}]")
    try:
        out = arr.astype(target, copy=False)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what}: column {name!r} cannot be cast to {dtype}: {exc}") from exc
    return pa.array(out)


def _cast_extra(name: str, values: Any, what: str) -> pa.Array:
    arr = _to_numpy(values)
    if arr.ndim != 1:
        raise ValueError(f"{what}: column {name!r} must be 1-D, got shape {arr.shape}")
    if arr.dtype.kind == "f":
        return pa.array(arr.astype(np.float32, copy=False))
    if arr.dtype.kind in "iub":
        return pa.array(arr)
    try:
        return pa.array(arr, from_pandas=True)
    except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:
        raise ValueError(f"{what}: extra column {name!r} cannot be stored: {exc}") from exc


def _to_table(
    data: pd.DataFrame | Mapping[str, Any],
    spec: Mapping[str, tuple[str, str, str]],
    run_id: int,
    what: str,
) -> pa.Table:
    """Validate and cast one run's columns to the schema; the partition key is dropped."""
    cols = _columns_of(data, what)
    if "run_id" in cols:
        rid = _to_numpy(cols.pop("run_id"))
        if rid.size and not np.all(rid == run_id):
            raise ValueError(f"{what}: column 'run_id' disagrees with run_id={run_id}")
    required = [c for c in spec if c != "run_id"]
    missing = [c for c in required if c not in cols]
    if missing:
        raise ValueError(
            f"{what}: missing required column(s) {missing}; got {sorted(cols)}"
        )
    names, arrays = [], []
    for name in required:
        names.append(name)
        arrays.append(_cast_column(name, cols[name], spec[name][0], what))
    for name, values in cols.items():
        if name in spec:
            continue
        if not isinstance(name, str) or not name:
            raise ValueError(f"{what}: invalid column name {name!r}")
        names.append(name)
        arrays.append(_cast_extra(name, values, what))
    lengths = {n: len(a) for n, a in zip(names, arrays)}
    if len(set(lengths.values())) > 1:
        raise ValueError(f"{what}: columns have different lengths: {lengths}")
    table = pa.Table.from_arrays(arrays, names=names)
    if "axle" in spec and table.num_rows:
        if pc.min(table["axle"]).as_py() < 1:
            raise ValueError(f"{what}: column 'axle' is 1-based, got values < 1")
    return table
