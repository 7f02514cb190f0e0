"""Dataset storage layer (DESIGN.md section 5): Parquet files under ``data/datasets/<name>/``.

Layout::

    <root>/
      meta/info.json                        schema version, versions, config, counts, schema
      runs.parquet                          one row per run (run_id, seed, status, error, ...)
      profiles/run_id=<N>/part-0.parquet    track profile of run N on a fixed x grid
      signals/run_id=<N>/part-0.parquet     tidy rows, one per run x axle x sample

Both ``signals/`` and ``profiles/`` are hive-partitioned by ``run_id``; the ``run_id``
column lives only in the directory name (the hive convention), so any reader with hive
partitioning (``pandas.read_parquet(root / "signals")``, ``pyarrow.dataset.dataset(...,
partitioning="hive")``) recovers it.

Completeness and atomicity
--------------------------
* Every file is written to a temporary file in the *same* directory, named with a leading
  dot (``.part-0.parquet.<pid>.<uuid>.tmp``), fsync'ed, then moved onto its final name with
  ``os.replace`` (atomic on POSIX and Windows). A crash or kill at any point leaves either
  no final file or a complete one; stray temp files start with ``.`` so pyarrow/pandas
  dataset discovery ignores them (``ignore_prefixes`` defaults to ``['.', '_']``), and
  :func:`clean_temp_files` removes old ones.
* Per run, :func:`write_run` (1) removes an existing final signals file of that run (a
  rewrite first marks the run incomplete), (2) writes the profile, (3) writes the signals
  **last**. A run is *complete* iff both ``profiles/run_id=N/part-0.parquet`` and
  ``signals/run_id=N/part-0.parquet`` exist; :func:`completed_run_ids` reports exactly those,
  and :func:`load` / :func:`load_profiles` only ever read complete runs.
* A run's signals are one file; chunked writing (:func:`write_run_chunks`) appends row
  groups to the *temporary* file, so a reader never sees part of a run.

dtypes: signals float32, positions and times float64 (``t_s``, ``x_m``), ``axle`` int16
(1-based), ``run_id`` int64 on read. Extra (non-schema) channels are allowed: floating
extras are stored as float32, integer/bool/string extras keep their type.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import platform
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.dataset as ds
import pyarrow.parquet as pq

from pipeline.storage.atomic import AtomicFile, atomic_write

__all__ = [
    "SCHEMA_VERSION",
    "SIGNAL_COLUMNS",
    "PROFILE_COLUMNS",
    "RUN_COLUMNS",
    "PART_NAME",
    "DatasetError",
    "NotADatasetError",
    "SchemaVersionError",
    "run_paths",
    "write_run",
    "write_run_chunks",
    "completed_run_ids",
    "clean_temp_files",
    "write_runs_table",
    "write_info",
    "read_info",
    "compute_counts",
    "load",
    "load_profiles",
    "load_runs",
]

SCHEMA_VERSION = "1.0"
PART_NAME = "part-0.parquet"
INFO_RELPATH = Path("meta") / "info.json"
RUNS_FILE = "runs.parquet"
SIGNALS_DIR = "signals"
PROFILES_DIR = "profiles"
_COMPRESSION = "zstd"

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

# unit by name suffix (DESIGN.md: names carry their unit as a suffix), for extra columns
_SUFFIX_UNITS = {
    "_kgm3": "kg/m^3", "_ms2": "m/s^2", "_npm": "N/m", "_hz": "Hz", "_kg": "kg",
    "_pa": "Pa", "_ms": "m/s", "_m": "m", "_s": "s", "_n": "N",
}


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


def _write_parquet(path: Path, table: pa.Table) -> None:
    pq.write_table(table, path, compression=_COMPRESSION)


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


# ------------------------------------------------------------------------------ write


def _write_profile(root: Path, run_id: int, profile) -> None:
    table = _to_table(profile, PROFILE_COLUMNS, run_id, "profile")
    atomic_write(run_paths(root, run_id)["profile"], lambda p: _write_parquet(p, table))


def _invalidate(root: Path, run_id: int) -> None:
    """Mark a run incomplete before rewriting it (remove its final signals file)."""
    try:
        run_paths(root, run_id)["signals"].unlink()
    except FileNotFoundError:
        pass


def write_run(
    root: str | os.PathLike,
    run_id: int,
    signals: pd.DataFrame | Mapping[str, np.ndarray],
    profile: pd.DataFrame | Mapping[str, np.ndarray],
) -> None:
    """Write one run's profile then signals, each atomically (see module docstring).

    Columns are validated and cast to :data:`SIGNAL_COLUMNS` / :data:`PROFILE_COLUMNS`
    dtypes; a missing column raises ``ValueError`` naming it. Both inputs are validated
    before anything is written; an existing complete run is replaced.
    """
    r = _root(root)
    rid = _check_run_id(run_id)
    sig_table = _to_table(signals, SIGNAL_COLUMNS, rid, "signals")
    prof_table = _to_table(profile, PROFILE_COLUMNS, rid, "profile")
    _invalidate(r, rid)
    paths = run_paths(r, rid)
    atomic_write(paths["profile"], lambda p: _write_parquet(p, prof_table))
    atomic_write(paths["signals"], lambda p: _write_parquet(p, sig_table))


class SignalWriter:
    """Push-style writer of one run's signals in chunks (one row group each).

    ``with SignalWriter(root, run_id, profile) as w: w.write(chunk)`` writes the profile
    first, then every chunk into one temporary file that is renamed into place when the
    ``with`` block ends without error, so the run appears complete or not at all; only one
    chunk is held in memory at a time. Every chunk must have the same columns.
    """

    def __init__(self, root: str | os.PathLike, run_id: int, profile: pd.DataFrame | Mapping[str, np.ndarray]):
        self.root, self.run_id = _root(root), _check_run_id(run_id)
        self._profile = _to_table(profile, PROFILE_COLUMNS, self.run_id, "profile")
        self._writer: pq.ParquetWriter | None = None
        self.n_rows = 0

    def __enter__(self) -> "SignalWriter":
        _invalidate(self.root, self.run_id)
        paths = run_paths(self.root, self.run_id)
        atomic_write(paths["profile"], lambda p: _write_parquet(p, self._profile))
        self._file = AtomicFile(paths["signals"])
        self._path = self._file.__enter__()
        return self

    def write(self, chunk: pd.DataFrame | Mapping[str, np.ndarray]) -> None:
        table = _to_table(chunk, SIGNAL_COLUMNS, self.run_id, f"signals chunk at row {self.n_rows}")
        if self._writer is None:
            self._writer = pq.ParquetWriter(self._path, table.schema, compression=_COMPRESSION)
        elif not table.schema.equals(self._writer.schema):
            raise ValueError(f"signals chunk at row {self.n_rows}: columns/dtypes {table.schema.names} differ "
                             f"from the first chunk's {self._writer.schema.names}")
        self._writer.write_table(table)
        self.n_rows += table.num_rows

    def __exit__(self, exc_type, exc, tb) -> bool:
        try:
            if self._writer is not None:
                self._writer.close()
            elif exc_type is None:  # no chunks: an empty run with the canonical schema
                _write_parquet(self._path, _to_table(_empty_columns(SIGNAL_COLUMNS), SIGNAL_COLUMNS,
                                                     self.run_id, "signals"))
        finally:
            self._file.__exit__(exc_type, exc, tb)
        return False


def write_run_chunks(
    root: str | os.PathLike,
    run_id: int,
    signal_chunks: Iterable[pd.DataFrame | Mapping[str, np.ndarray]],
    profile: pd.DataFrame | Mapping[str, np.ndarray],
) -> int:
    """Like :func:`write_run`, but signals come as an iterable of chunks (see ``SignalWriter``).

    Returns the number of signal rows written.
    """
    with SignalWriter(root, run_id, profile) as writer:
        for chunk in signal_chunks:
            writer.write(chunk)
    return writer.n_rows


def _empty_columns(spec: Mapping[str, tuple[str, str, str]]) -> dict[str, np.ndarray]:
    return {c: np.empty(0, dtype=d) for c, (d, _, _) in spec.items() if c != "run_id"}


def _partition_ids(base: Path) -> set[int]:
    ids: set[int] = set()
    if not base.is_dir():
        return ids
    for entry in os.scandir(base):
        name = entry.name
        if not (entry.is_dir() and name.startswith("run_id=")):
            continue
        try:
            rid = int(name[len("run_id="):])
        except ValueError:
            continue
        if os.path.isfile(os.path.join(entry.path, PART_NAME)):
            ids.add(rid)
    return ids


def completed_run_ids(root: str | os.PathLike) -> set[int]:
    """Run ids whose profile and signals files both exist (for resume). Needs no info.json."""
    r = _root(root)
    return _partition_ids(r / SIGNALS_DIR) & _partition_ids(r / PROFILES_DIR)


def clean_temp_files(root: str | os.PathLike, min_age_s: float = 3600.0) -> list[Path]:
    """Delete leftover temp files (from killed writers) older than ``min_age_s``; return them.

    The age threshold keeps it safe to call while other workers are still writing.
    """
    r = _root(root)
    now = time.time()
    removed = []
    if not r.is_dir():
        return removed
    for dirpath, _, filenames in os.walk(r):
        for fn in filenames:
            if fn.startswith(".") and fn.endswith(".tmp"):
                p = Path(dirpath) / fn
                try:
                    if now - p.stat().st_mtime >= min_age_s:
                        p.unlink()
                        removed.append(p)
                except FileNotFoundError:
                    pass
    return removed


# ------------------------------------------------------------------------- runs table


def _scalar(v: Any) -> Any:
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and math.isnan(v):
        return None
    return v


def write_runs_table(root: str | os.PathLike, records: list[Mapping[str, Any]]) -> None:
    """Atomically write ``runs.parquet``: one row per run, sorted by run_id.

    Each record needs ``run_id``, ``seed`` and ``status`` ('ok'/'failed'); ``error`` defaults
    to '' and ``wall_s``/``speed_ms``/``length_m`` to NaN. Any other keys become extra
    columns; a run lacking one gets a null (NaN on read).
    """
    r = _root(root)
    recs = [dict(rec) for rec in records]
    seen: set[int] = set()
    for i, rec in enumerate(recs):
        for key in ("run_id", "seed", "status"):
            if key not in rec:
                raise ValueError(f"runs record {i}: missing required key {key!r}")
        rid = _check_run_id(rec["run_id"])
        if rid in seen:
            raise ValueError(f"runs records: duplicate run_id {rid}")
        seen.add(rid)
        if rec["status"] not in _RUN_STATUSES:
            raise ValueError(f"runs record {i}: status must be one of {_RUN_STATUSES}, got {rec['status']!r}")
        err = rec.get("error")
        rec["error"] = "" if err is None or (isinstance(err, float) and math.isnan(err)) else str(err)
    recs.sort(key=lambda rec: int(rec["run_id"]))

    names = list(RUN_COLUMNS)
    for rec in recs:
        for k in rec:
            if k not in names:
                if not isinstance(k, str) or not k:
                    raise ValueError(f"runs records: invalid column name {k!r}")
                names.append(k)
    fixed_types = {
        "run_id": pa.int64(), "seed": pa.int64(), "status": pa.string(), "error": pa.string(),
        "wall_s": pa.float64(), "speed_ms": pa.float64(), "length_m": pa.float64(),
    }
    arrays = []
    for name in names:
        values = [_scalar(rec.get(name)) for rec in recs]
        typ = fixed_types.get(name)
        try:
            if name == "seed" and typ is not None:
                try:
                    arr = pa.array(values, type=pa.int64())
                except (OverflowError, pa.ArrowInvalid):
                    arr = pa.array(values, type=pa.uint64())
            else:
                arr = pa.array(values, type=typ)
        except (pa.ArrowInvalid, pa.ArrowTypeError, OverflowError, TypeError) as exc:
            raise ValueError(f"runs records: column {name!r} cannot be stored: {exc}") from exc
        if pa.types.is_null(arr.type):  # all missing: store as float64 NaN
            arr = pa.array(values, type=pa.float64())
        arrays.append(arr)
    table = pa.Table.from_arrays(arrays, names=names)
    atomic_write(r / RUNS_FILE, lambda p: _write_parquet(p, table))


def load_runs(root: str | os.PathLike) -> pd.DataFrame:
    """Read ``runs.parquet`` (schema version checked), sorted by run_id."""
    r = _root(root)
    read_info(r)
    path = r / RUNS_FILE
    if not path.is_file():
        raise FileNotFoundError(f"dataset {r} has no {RUNS_FILE}")
    return pq.read_table(path).to_pandas().sort_values("run_id", ignore_index=True)


# ------------------------------------------------------------------------------- info


def _versions() -> dict[str, str | None]:
    import pipeline

    try:
        import exudyn  # noqa: PLC0415

        exu = getattr(exudyn, "__version__", None)
    except Exception:  # exudyn missing or broken: record null
        exu = None
    return {
        "pipeline": getattr(pipeline, "__version__", None),
        "exudyn": exu,
        "numpy": np.__version__,
        "pandas": pd.__version__,
        "pyarrow": pa.__version__,
        "python": platform.python_version(),
    }


def _suffix_unit(name: str) -> str:
    for suffix, unit in _SUFFIX_UNITS.items():
        if name.endswith(suffix):
            return unit
    return "-"


def _arrow_dtype_name(t: pa.DataType) -> str:
    if pa.types.is_string(t) or pa.types.is_large_string(t):
        return "string"
    return str(t)


def _schema_doc(
    spec: Mapping[str, tuple[str, str, str]], found: pa.Schema | None
) -> list[dict[str, str]]:
    cols = [{"name": n, "dtype": d, "unit": u, "description": desc} for n, (d, u, desc) in spec.items()]
    if found is not None:
        for f in found:
            if f.name not in spec:
                cols.append({"name": f.name, "dtype": _arrow_dtype_name(f.type),
                             "unit": _suffix_unit(f.name), "description": "extra column"})
    return cols


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, os.PathLike):
        return os.fspath(o)
    if isinstance(o, (set, frozenset, tuple)):
        return list(o)
    if isinstance(o, (_dt.datetime, _dt.date)):
        return o.isoformat()
    raise TypeError(f"info.json: object of type {type(o).__name__} is not JSON serializable")


def compute_counts(root: str | os.PathLike) -> dict[str, int]:
    """Counts from the files: n_runs/n_ok/n_failed from runs.parquet (if any), n_complete,
    and n_signal_rows from the Parquet footers of complete runs (no data read)."""
    r = _root(root)
    done = sorted(completed_run_ids(r))
    n_rows = sum(pq.read_metadata(run_paths(r, i)["signals"]).num_rows for i in done)
    counts = {"n_runs": 0, "n_ok": 0, "n_failed": 0, "n_complete": len(done), "n_signal_rows": n_rows}
    if (r / RUNS_FILE).is_file():
        status = pq.read_table(r / RUNS_FILE, columns=["status"])["status"].to_pylist()
        counts.update(n_runs=len(status), n_ok=status.count("ok"), n_failed=status.count("failed"))
    return counts


def write_info(
    root: str | os.PathLike,
    config: Mapping[str, Any],
    counts: Mapping[str, int] | None,
    extra: Mapping[str, Any] | None = None,
) -> None:
    """Atomically write ``meta/info.json``: schema version, versions, config, counts, schema.

    ``counts`` must hold n_runs, n_ok, n_failed, n_signal_rows (None: :func:`compute_counts`).
    The column schema lists the fixed columns plus any extra columns found in the files.
    ``extra`` keys are added at top level (they may not shadow the standard keys).
    """
    r = _root(root)
    if not isinstance(config, Mapping):
        raise TypeError(f"config must be a plain dict (resolve OmegaConf first), got {type(config).__name__}")
    if counts is None:
        counts = compute_counts(r)
    missing = [k for k in ("n_runs", "n_ok", "n_failed", "n_signal_rows") if k not in counts]
    if missing:
        raise ValueError(f"counts: missing key(s) {missing}")
    info: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "versions": _versions(),
        "config": dict(config),
        "counts": {k: int(v) for k, v in counts.items()},
        "layout": {
            "runs": RUNS_FILE,
            "signals": f"{SIGNALS_DIR}/run_id=<N>/{PART_NAME}",
            "profiles": f"{PROFILES_DIR}/run_id=<N>/{PART_NAME}",
            "partitioning": "hive",
        },
        "schema": {
            "signals": _schema_doc(SIGNAL_COLUMNS, _unified_schema(_part_files(r, SIGNALS_DIR, None))),
            "profiles": _schema_doc(PROFILE_COLUMNS, _unified_schema(_part_files(r, PROFILES_DIR, None))),
            "runs": _schema_doc(
                RUN_COLUMNS, pq.read_schema(r / RUNS_FILE) if (r / RUNS_FILE).is_file() else None
            ),
        },
    }
    if extra:
        clash = sorted(set(extra) & set(info))
        if clash:
            raise ValueError(f"extra: keys {clash} clash with standard info.json keys")
        info.update(extra)
    text = json.dumps(info, indent=2, default=_json_default, allow_nan=False) + "\n"

    def write(p: Path) -> None:
        p.write_text(text, encoding="utf-8")

    atomic_write(r / INFO_RELPATH, write)


def read_info(root: str | os.PathLike) -> dict:
    """Read ``meta/info.json``; raise if absent or if the schema major version differs."""
    r = _root(root)
    path = r / INFO_RELPATH
    if not path.is_file():
        raise NotADatasetError(f"not a dataset: {r} (no {INFO_RELPATH.as_posix()})")
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise DatasetError(f"corrupt {path}: {exc}") from exc
    version = info.get("schema_version") if isinstance(info, dict) else None
    if not isinstance(version, str) or not version:
        raise SchemaVersionError(f"{path} has no schema_version (expected {SCHEMA_VERSION})")
    major = version.split(".")[0]
    if major != SCHEMA_VERSION.split(".")[0]:
        raise SchemaVersionError(
            f"{path}: dataset schema_version {version} is incompatible with this code's "
            f"{SCHEMA_VERSION} (major versions differ)"
        )
    return info


# ------------------------------------------------------------------------------- read


_PARTITIONING = ds.partitioning(pa.schema([("run_id", pa.int64())]), flavor="hive")


def _part_files(root: Path, kind: str, run_ids: Iterable[int] | None) -> list[str]:
    """Final part files of complete runs (optionally restricted), sorted by run_id."""
    done = completed_run_ids(root)
    ids = sorted(done if run_ids is None else done & set(run_ids))
    return [str(root / kind / f"run_id={i}" / PART_NAME) for i in ids]


def _unified_schema(files: list[str]) -> pa.Schema | None:
    if not files:
        return None
    return pa.unify_schemas([pq.read_schema(f) for f in files], promote_options="permissive")


def _empty_table(spec: Mapping[str, tuple[str, str, str]]) -> pa.Table:
    return pa.Table.from_pydict(
        {c: pa.array(np.empty(0, dtype=d)) for c, (d, _, _) in spec.items()}
    )


def _normalize_ids(values: Any, what: str) -> list[int]:
    if isinstance(values, (int, np.integer)):
        values = [values]
    out = []
    for v in values:
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
            raise TypeError(f"{what} must be ints, got {v!r}")
        out.append(int(v))
    return out


def _load(
    root: str | os.PathLike,
    kind: str,
    spec: Mapping[str, tuple[str, str, str]],
    sort_keys: list[str],
    run_ids: Any,
    columns: Iterable[str] | None,
    filter_expr: ds.Expression | None,
) -> pd.DataFrame:
    r = _root(root)
    read_info(r)
    ids = None if run_ids is None else _normalize_ids(run_ids, "run_ids")
    if ids is not None:
        absent = sorted(set(ids) - completed_run_ids(r))
        if absent:
            raise ValueError(f"run_ids not in dataset {r} (missing or incomplete): {absent}")
    files = _part_files(r, kind, ids)
    file_schema = _unified_schema(files)
    if file_schema is None:  # nothing to read: empty frame with the canonical schema
        schema = _empty_table(spec).schema
    else:
        schema = file_schema.append(pa.field("run_id", pa.int64()))
    available = schema.names
    if columns is None:
        wanted = ["run_id"] + [c for c in available if c != "run_id"]
    else:
        if isinstance(columns, str):
            columns = [columns]
        columns = list(columns)
        unknown = [c for c in columns if c not in available]
        if unknown:
            raise ValueError(
                f"column(s) {unknown} not in {kind} of {r}; available: {sorted(available)}"
            )
        wanted = ["run_id"] + [c for c in dict.fromkeys(columns) if c != "run_id"]
    read_cols = wanted + [k for k in sort_keys if k not in wanted and k in available]

    if file_schema is None:
        table = _empty_table(spec).select(read_cols)
    else:
        dataset = ds.dataset(
            files, format="parquet", partitioning=_PARTITIONING,
            partition_base_dir=str(r / kind), schema=schema,
        )
        expr = None if ids is None else ds.field("run_id").isin(ids)
        if filter_expr is not None:
            expr = filter_expr if expr is None else expr & filter_expr
        table = dataset.to_table(columns=read_cols, filter=expr)
    keys = [k for k in sort_keys if k in read_cols]
    if table.num_rows:
        table = table.sort_by([(k, "ascending") for k in keys])
    return table.select(wanted).to_pandas()


def load(
    root: str | os.PathLike,
    run_ids: Iterable[int] | int | None = None,
    axles: Iterable[int] | int | None = None,
    columns: Iterable[str] | None = None,
) -> pd.DataFrame:
    """Signals of complete runs as one tidy DataFrame, sorted by run_id, axle, t_s.

    ``run_ids`` selects partitions (only those files are opened; unknown/incomplete ids
    raise), ``axles`` is pushed down as a row filter, ``columns`` is a projection (``run_id``
    is always included, first, as int64). The schema version is checked via :func:`read_info`.
    """
    expr = None
    if axles is not None:
        expr = ds.field("axle").isin(_normalize_ids(axles, "axles"))
    return _load(root, SIGNALS_DIR, SIGNAL_COLUMNS, ["run_id", "axle", "t_s"], run_ids, columns, expr)


def load_profiles(
    root: str | os.PathLike,
    run_ids: Iterable[int] | int | None = None,
    columns: Iterable[str] | None = None,
) -> pd.DataFrame:
    """Profiles of complete runs, sorted by run_id, x_m (same selection rules as :func:`load`)."""
    return _load(root, PROFILES_DIR, PROFILE_COLUMNS, ["run_id", "x_m"], run_ids, columns, None)
