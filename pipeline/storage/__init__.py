"""The dataset on disk: Parquet schema with units, writers, readers, meta/info.json, atomic writes.

Parquet files under ``data/datasets/<name>/`` (format: ``docs/data-format.md``).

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

dtypes: signals float32, positions and times float64 (``t_s``, ``x_m``), ``axle`` int16
(1-based), ``run_id`` int64 on read. Extra (non-schema) channels are allowed: floating
extras are stored as float32, integer/bool/string extras keep their type.

Modules: :mod:`~pipeline.storage.schema` (layout, columns, casting, errors),
:mod:`~pipeline.storage.writer` (atomic run and runs-table writes; completeness rules),
:mod:`~pipeline.storage.info` (``meta/info.json``), :mod:`~pipeline.storage.reader`
(loading complete runs), :mod:`~pipeline.storage.atomic` (temp file + ``os.replace``).
"""

from pipeline.storage.info import compute_counts, read_info, write_info
from pipeline.storage.lock import DatasetLocked, dataset_lock, is_locked
from pipeline.storage.reader import check_complete, check_part_file, completed_run_ids, load, load_profiles, load_runs
from pipeline.storage.schema import (
    PART_NAME,
    PROFILE_COLUMNS,
    RUN_COLUMNS,
    SCHEMA_VERSION,
    SIGNAL_COLUMNS,
    DatasetError,
    NotADatasetError,
    SchemaVersionError,
    run_paths,
)
from pipeline.storage.writer import (
    SignalWriter,
    clean_temp_files,
    remove_run,
    write_run,
    write_run_chunks,
    write_runs_table,
)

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
    "SignalWriter",
    "completed_run_ids",
    "clean_temp_files",
    "write_runs_table",
    "write_info",
    "read_info",
    "compute_counts",
    "load",
    "load_profiles",
    "load_runs",
    "check_part_file",
    "check_complete",
    "remove_run",
    "dataset_lock",
    "is_locked",
    "DatasetLocked",
]
