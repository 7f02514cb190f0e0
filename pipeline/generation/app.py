"""The dataset generator: ``python -m pipeline.generate`` (``make dataset``).

1. Check the whole configuration (every error names its key) before any simulation.
2. Run the drive-by simulations in a joblib pool (``pool.backend``, ``pool.n_jobs``);
   each worker builds its own exudyn system and writes its own run files
   (``pipeline.run.execute_run``). Results stream back as runs finish, with a progress bar.
3. Write ``runs.parquet`` and ``meta/info.json`` (resolved config, versions, counts).

Re-running the same command resumes: runs that already have a record are skipped.
Per-run seeds come from ``dataset.seed`` and the run index, so the data do not depend on
``n_jobs`` or the backend. In a Hydra multirun each job writes its own dataset folder
``<root>/<name>/<overrides>``.
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import logging
import math
import os
import re
import shutil
from pathlib import Path

import hydra
import joblib
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from pipeline.storage import dataset
from pipeline.storage.atomic import atomic_write
from pipeline.physics.elements import check_method
from pipeline.track.irregularity import IrregularitySpec, max_excitation_frequency_hz
from pipeline.generation.overview import plot_run
from pipeline.physics.parameters import Infrastructure, Vehicle, config_error
from pipeline.track.profiles import validate_profile_config
from pipeline.generation.run import execute_run, read_records, run_seed
from pipeline.config.paths import CONF_DIR

log = logging.getLogger(__name__)

SIM_KEYS = {"speed_kmh", "speed_spread_kmh", "payload_kg", "length_m", "lead_in_m", "step_s", "output_rate_hz",
            "sleeper_stiffness_modulation", "accelerometer_noise_ms2", "profile_dx_m"}
BACKENDS = ("loky", "threading", "sequential", "dask", "ray")
CONFIG_FILE = Path("meta") / "config.json"


_fail = config_error


def _number(cfg: dict, section: str, key: str, lo: float = 0.0, strict: bool = True, hi: float = math.inf) -> float:
    value = cfg[section][key]
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or (value <= lo if strict else value < lo) or value > hi:
        bound = f"{'>' if strict else '>='} {lo:g}" + (f" and <= {hi:g}" if hi < math.inf else "")
        raise _fail(f"{section}.{key}", value, f"a number {bound}")
    return float(value)


def check_config(cfg: dict) -> None:
    """Every configuration error, before any work: which key, which value, what is allowed."""
    for section in ("sim", "dataset", "pool", "vehicle", "infrastructure", "modeling", "profile", "irregularity"):
        if section not in cfg:
            raise ValueError(f"config section {section!r} is missing")
    Vehicle.from_config(cfg["vehicle"])
    infra = Infrastructure.from_config(cfg["infrastructure"])
    check_method(cfg["modeling"]["diameter_method"])
    sim = cfg["sim"]
    unknown = sorted(set(sim) - SIM_KEYS)
    if unknown:
        raise ValueError(f"sim: unknown key(s) {unknown}; allowed keys are {sorted(SIM_KEYS)}")
    missing = sorted(SIM_KEYS - set(sim))
    if missing:
        raise ValueError(f"sim: missing key(s) {missing}")
    speed = _number(cfg, "sim", "speed_kmh", hi=400.0)
    spread = _number(cfg, "sim", "speed_spread_kmh", strict=False)
    if spread >= speed:
        raise _fail("sim.speed_spread_kmh", spread, f"smaller than sim.speed_kmh ({speed:g})")
    payload = sim["payload_kg"]
    if not (isinstance(payload, (list, tuple)) and len(payload) == 2 and 0 <= payload[0] <= payload[1]):
        raise _fail("sim.payload_kg", payload, "[min, max] with 0 <= min <= max")
    length = _number(cfg, "sim", "length_m")
    _number(cfg, "sim", "lead_in_m", strict=False)
    rate = _number(cfg, "sim", "output_rate_hz")
    if sim["step_s"] != "auto":
        if isinstance(sim["step_s"], str):
            raise _fail("sim.step_s", sim["step_s"], "'auto' or a number > 0 and <= 0.002 s")
        step = _number(cfg, "sim", "step_s", hi=2e-3)
        ratio = 1.0 / (rate * step)
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise _fail("sim.output_rate_hz", rate, f"1/output_rate_hz must be a whole multiple of sim.step_s ({step:g} s)")
    _number(cfg, "sim", "sleeper_stiffness_modulation", strict=False, hi=0.9)
    _number(cfg, "sim", "accelerometer_noise_ms2", strict=False)
    dx = _number(cfg, "sim", "profile_dx_m", hi=length / 4)
    validate_profile_config(cfg["profile"], length_m=length, dx_m=dx, poisson_ratio=infra.poisson_ratio)

    spec = IrregularitySpec.from_config(cfg["irregularity"])
    limits = cfg["profile"].get("f1_limits_hz") or {}
    slowest_ms = (speed - spread) / 3.6
    if spec.active and limits.get("max") and max_excitation_frequency_hz(spec, slowest_ms) <= limits["max"]:
        raise _fail("irregularity.wavelength_min_m", spec.wavelength_min_m,
                    f"the slowest run ({slowest_ms * 3.6:.0f} km/h) excites up to "
                    f"{max_excitation_frequency_hz(spec, slowest_ms):.0f} Hz, below the highest subgrade frequency "
                    f"{limits['max']:g} Hz (profile.f1_limits_hz.max): shorten wavelength_min_m or raise the speed")
    ds = cfg["dataset"]
    name = ds.get("name")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9._=,+-]+", name or ""):
        raise _fail("dataset.name", name, "a non-empty folder name of letters, digits and ._=,+-")
    n_runs = ds.get("n_runs")
    if not isinstance(n_runs, int) or isinstance(n_runs, bool) or n_runs < 1:
        raise _fail("dataset.n_runs", n_runs, "a whole number >= 1")
    if not isinstance(ds.get("seed"), int) or ds["seed"] < 0:
        raise _fail("dataset.seed", ds.get("seed"), "a whole number >= 0")
    pool = cfg["pool"]
    if pool.get("backend") not in BACKENDS:
        raise _fail("pool.backend", pool.get("backend"), f"one of {list(BACKENDS)}")
    needs = {"dask": "distributed", "ray": "ray"}.get(pool["backend"])
    if needs and importlib.util.find_spec(needs) is None:
        raise _fail("pool.backend", pool["backend"], f"needs the {needs!r} package: pip install -e '.[cluster]'")
    n_jobs = pool.get("n_jobs")
    if not isinstance(n_jobs, int) or isinstance(n_jobs, bool) or n_jobs == 0:
        raise _fail("pool.n_jobs", n_jobs, "a whole number >= 1, or negative for all cores but n_jobs + 1")


def dataset_dir(cfg: DictConfig) -> Path:
    """``<root>/<name>``, and in a Hydra multirun ``<root>/<name>/<job overrides>``.

    The job folder names the overrides that decide the data (not where it goes, nor the
    pool), e.g. ``data/datasets/small/sim.speed_kmh=60``.
    """
    ds = cfg.dataset
    base = Path(hydra.utils.to_absolute_path(ds.root)) if HydraConfig.initialized() else Path(ds.root)
    folder = base / ds.name
    if HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN:
        where = ("dataset=", "dataset.root=", "dataset.name=", "dataset.overwrite=", "pool", "hydra")
        overrides = [o.lstrip("+~") for o in HydraConfig.get().overrides.task if not o.lstrip("+~").startswith(where)]
        folder = folder / (",".join(sorted(overrides)).replace("/", "_") or f"job{HydraConfig.get().job.num}")
    return folder


def _simulation_config(cfg: dict) -> dict:
    """The part of the config that decides the data (not where it goes or how fast)."""
    return {k: v for k, v in cfg.items() if k not in ("pool",)} | {
        "dataset": {k: v for k, v in cfg["dataset"].items() if k not in ("root", "overwrite")}}


def prepare_folder(root: Path, cfg: dict) -> dict[int, dict]:
    """Create or resume the dataset folder; returns the records of runs already done."""
    wanted = _simulation_config(cfg)
    stored = root / CONFIG_FILE
    if cfg["dataset"].get("overwrite") and root.exists():
        shutil.rmtree(root)
    if stored.exists():
        previous = json.loads(stored.read_text())
        previous["dataset"].pop("n_runs", None)
        now = json.loads(json.dumps(wanted))
        now["dataset"].pop("n_runs", None)
        if previous != now:
            raise ValueError(f"dataset folder {root} holds a dataset made with another configuration; "
                             "choose another dataset.name or set dataset.overwrite=true")
    elif root.exists() and any(root.iterdir()):
        raise ValueError(f"{root} exists and is not a dataset of this generator; choose another dataset.name "
                         "or set dataset.overwrite=true")
    atomic_write(stored, lambda p: p.write_text(json.dumps(wanted, indent=1)))
    done = dataset.completed_run_ids(root)
    return {rid: r for rid, r in read_records(root).items() if r["status"] == "failed" or rid in done}


def _workers(n_jobs: int) -> int:
    """joblib's n_jobs convention: -1 is all cores, -2 all but one, ..."""
    return n_jobs if n_jobs > 0 else max((os.cpu_count() or 1) + 1 + n_jobs, 1)


@contextlib.contextmanager
def pool_backend(pool: dict):
    """joblib's backend for ``pool``: loky on this machine, or a dask / Ray cluster
    (local, or the one at ``pool.address``). One level of parallelism: runs only."""
    backend, address, n_jobs = pool["backend"], pool.get("address"), pool["n_jobs"]
    with contextlib.ExitStack() as stack:
        if backend == "dask":
            from distributed import Client, LocalCluster

            if not address:
                address = stack.enter_context(LocalCluster(
                    n_workers=_workers(n_jobs), threads_per_worker=1, processes=True, dashboard_address=None,
                    silence_logs=logging.WARNING))
            stack.enter_context(Client(address))
        elif backend == "ray":
            import ray
            from ray.util.joblib import register_ray

            register_ray()
            if not ray.is_initialized():
                ray.init(address=address, num_cpus=None if address else _workers(n_jobs), include_dashboard=False,
                         log_to_driver=False, configure_logging=False)
                stack.callback(ray.shutdown)
        stack.enter_context(joblib.parallel_config(backend=backend))
        yield


def stream_results(jobs: list, pool: dict):
    """Run ``jobs`` in the current joblib backend, yielding each record as its run ends.

    Ray's joblib backend only returns whole lists: there the jobs go in batches of
    2 x n_jobs, so progress still shows and memory holds one batch of records.
    """
    parallel = joblib.Parallel(n_jobs=pool["n_jobs"],
                               return_as="list" if pool["backend"] == "ray" else "generator_unordered")
    if pool["backend"] != "ray":
        yield from parallel(jobs)
        return
    batch = 2 * _workers(pool["n_jobs"])
    for start in range(0, len(jobs), batch):
        yield from parallel(jobs[start:start + batch])


def generate(cfg: DictConfig, progress: bool = True) -> Path:
    """Check, simulate (resuming), and write the dataset; returns its folder."""
    plain = OmegaConf.to_container(cfg, resolve=True)
    check_config(plain)
    root = dataset_dir(cfg)
    records = prepare_folder(root, plain)
    n_runs = plain["dataset"]["n_runs"]
    todo = [rid for rid in range(n_runs) if rid not in records]
    log.info("dataset %s: %d runs, %d already done, %d to simulate", root, n_runs, len(records), len(todo))
    dataset.write_info(root, plain, _counts(records, root), extra={"status": "incomplete"})
    seed = plain["dataset"]["seed"]
    sim_cfg = _simulation_config(plain)
    jobs = [joblib.delayed(execute_run)(sim_cfg, rid, run_seed(seed, rid), str(root)) for rid in todo]
    if todo:
        with tqdm(total=len(todo), desc=f"drive-by runs ({root.name})", unit="run", disable=not progress) as bar:
            with pool_backend(plain["pool"]):
                for record in stream_results(jobs, plain["pool"]):
                    records[record["run_id"]] = record
                    bar.set_postfix(failed=sum(r["status"] == "failed" for r in records.values()))
                    bar.update()
    runs = [records[rid] for rid in sorted(records) if rid < n_runs]
    dataset.write_runs_table(root, runs)
    counts = _counts({r["run_id"]: r for r in runs}, root)
    dataset.write_info(root, plain, counts, extra={"status": "complete"})
    ok = [r["run_id"] for r in runs if r["status"] == "ok"]
    if ok:
        log.info("quick look at run %d: %s", ok[0], plot_run(root, ok[0], root / "meta" / "overview.png"))
    failed = [r for r in runs if r["status"] == "failed"]
    for r in failed:
        log.warning("run %d failed: %s", r["run_id"], r["error"])
    log.info("wrote %s: %d ok, %d failed, %d signal rows", root, counts["n_ok"], counts["n_failed"], counts["n_signal_rows"])
    return root


def _counts(records: dict[int, dict], root: Path) -> dict[str, int]:
    n_ok = sum(r["status"] == "ok" for r in records.values())
    return {"n_runs": len(records), "n_ok": n_ok, "n_failed": len(records) - n_ok,
            "n_signal_rows": sum(int(r.get("n_samples", 0)) for r in records.values() if r["status"] == "ok")}


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="generate")
def main(cfg: DictConfig) -> None:
    generate(cfg)


if __name__ == "__main__":
    main()
