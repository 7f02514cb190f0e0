"""Dataset writers: one run's signals and profile, the runs table, temp-file cleanup.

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
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from pipeline.storage.atomic import AtomicFile, atomic_write
from pipeline.storage.schema import (
    PROFILE_COLUMNS,
    RUN_COLUMNS,
    RUNS_FILE,
    SIGNAL_COLUMNS,
    _RUN_STATUSES,
    _check_run_id,
    _root,
    _to_table,
    run_paths,
)

_COMPRESSION = "zstd"


def _write_parquet(path: Path, table: pa.Table) -> None:
    pq.write_table(table, path, compression=_COMPRESSION)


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


def remove_run(root: str | os.PathLike, run_id: int) -> None:
    """Delete a run's signals (first: the run is incomplete from then on) and profile."""
    for kind in ("signals", "profile"):
        run_paths(root, run_id)[kind].unlink(missing_ok=True)


def _empty_columns(spec: Mapping[str, tuple[str, str, str]]) -> dict[str, np.ndarray]:
    return {c: np.empty(0, dtype=d) for c, (d, _, _) in spec.items() if c != "run_id"}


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
