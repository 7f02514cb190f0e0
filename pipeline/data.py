"""Training API: the dataset as arrays and as a PyTorch-ready map-style dataset.

A facade at the level of the ``learning`` layer (it re-exports :mod:`pipeline.learning.data`
and the storage readers)::

    from pipeline.data import windows, WindowDataset
    X, y, groups, meta = windows("data/datasets/small", length_m=20.0, hop_m=10.0, split="train")

See :mod:`pipeline.learning.data` for the window definition (fixed in time), the NaN policy
and normalisation, and docs/data-format.md for the files.
"""

from pipeline.learning.data import (
    NAN_POLICIES,
    SPLIT_NAMES,
    WindowDataset,
    Windows,
    split_run_ids,
    window_length_samples,
    windows,
)
from pipeline.storage import load, load_profiles, load_runs, read_info, read_splits, read_stats

__all__ = [
    "windows",
    "Windows",
    "WindowDataset",
    "split_run_ids",
    "window_length_samples",
    "SPLIT_NAMES",
    "NAN_POLICIES",
    "load",
    "load_profiles",
    "load_runs",
    "read_info",
    "read_splits",
    "read_stats",
]
