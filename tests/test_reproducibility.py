"""The same command and seed give the same data: a value fingerprint of ``dataset=tiny``.

The literal fingerprints below were taken on commit 3aa936a (before the sub-package
refactor) with ``python -m pipeline.generate dataset=tiny``. A change that is meant to
change the data (new physics, new columns) updates them in the same commit and says why.

Updated for "Signals a monitoring model can trust" (the data change on purpose): the
wheel/rail contact is Hertzian (C_H from the wheel and rail radii, lift-off simulated; the
modal ground truth f_sim uses its tangent at the static load, 2.45e9 instead of 1e9 N/m),
the paper's k_i,sl and k_i,ba are read per rail (a set holds twice them), the
infrastructure's self-weight is a spring preload (no settlement: the reference
configuration and the displacements change), samples are the state at their time (the
one-step label lag and feed lead are gone), defects are spread over the rail's
load-spreading length, and new columns: bogie and car-body accelerations,
``label_observable``, lift-off and excitation summaries in ``runs.parquet``. The previous
fingerprint was {"runs": "cbb28e73703cf191", "signals": "2958c51a3360d0e6",
"profiles": "8182bf8d89c9c92d"}.

Updated for "100 km of track per core-minute" (the solver changes on purpose, the physics
does not): the vehicle is one GenericODE2 with constant matrices, Newton keeps its Jacobian
and stops at a relative residual of 1e-4, the layer springs sit in each set's matrices, sample
times are exactly j / output_rate_hz (``solver=fast``; the signals differ from
``solver=reference`` by < 1e-3 of the largest axle acceleration, tests/test_solver.py), the
infrastructure's self-weight is left out instead of carried as a preload (it cancels
exactly), and ``runs.parquet`` gains the ``solver`` column and the vehicle columns of the
``vehicle/`` group. The profiles are unchanged. The previous fingerprint was
{"runs": "7fe5c1e83782c0f7", "signals": "f063689c10628cb3", "profiles": "b724f9c50b796551"}.
"""

from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
from hydra import compose, initialize_config_dir

from fingerprint import dataset_fingerprint
from pipeline.config.paths import CONF_DIR
from pipeline.generation.app import generate

TINY_FINGERPRINT = {"runs": "a0ef0019c0a73447", "signals": "11ec2078ad5dfdbc", "profiles": "b724f9c50b796551"}


def test_tiny_dataset_matches_the_reference_fingerprint(tmp_path: Path):
    with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3"):
        cfg = compose(config_name="generate", overrides=["dataset=tiny", f"dataset.root={tmp_path}"])
    root = generate(cfg, progress=False)
    assert dataset_fingerprint(root) == TINY_FINGERPRINT


def test_fingerprint_sees_a_one_sample_change(tmp_path: Path):
    """The fingerprint is not blind: nudging one acceleration sample changes it."""
    src = tmp_path / "src"
    with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3"):
        cfg = compose(config_name="generate", overrides=["dataset=tiny", f"dataset.root={src}", "sim.length_m=40",
                                                         "dataset.n_runs=1"])
    root = generate(cfg, progress=False)
    before = dataset_fingerprint(root)
    part = root / "signals" / "run_id=0" / "part-0.parquet"
    table = pq.read_table(part)
    acc = table.column("acc_ms2").to_numpy().copy()
    acc[len(acc) // 2] += 1e-3
    pq.write_table(table.set_column(table.schema.get_field_index("acc_ms2"), "acc_ms2", pa.array(acc)), part)
    after = dataset_fingerprint(root)
    assert after["signals"] != before["signals"] and after["runs"] == before["runs"]
