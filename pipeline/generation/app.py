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
import json
import logging
import os
import shutil
from pathlib import Path

import joblib
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from pipeline import storage as dataset
from pipeline.config.app import run_app
from pipeline.config.typed import build
from pipeline.generation.overview import plot_run
from pipeline.generation.run import execute_run, read_records, run_seed
from pipeline.generation.schema import GenerateConfig
from pipeline.storage.atomic import atomic_write

log = logging.getLogger(__name__)

CONFIG_FILE = Path("meta") / "config.json"


def load_config(cfg: DictConfig | dict) -> GenerateConfig:
    """The validated, typed configuration (every error names its key), before any work."""
    return build(GenerateConfig, cfg)


def dataset_dir(cfg: DictConfig) -> Path:
    """``<root>/<name>``, and in a Hydra multirun ``<root>/<name>/<job overrides>``.

    The job folder names the overrides that decide the data (not where it goes, nor the
    pool), e.g. ``data/datasets/small/sim.speed_kmh=60``.
    """
    ds = cfg.dataset
    folder = Path(ds.root) / ds.name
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
    config = load_config(cfg)
    plain = OmegaConf.to_container(cfg, resolve=True)
    plain.pop("paths", None)
    root = dataset_dir(cfg)
    records = prepare_folder(root, plain)
    n_runs = plain["dataset"]["n_runs"]
    todo = [rid for rid in range(n_runs) if rid not in records]
    log.info("dataset %s: %d runs, %d already done, %d to simulate", root, n_runs, len(records), len(todo))
    dataset.write_info(root, plain, _counts(records, root), extra={"status": "incomplete"})
    seed = plain["dataset"]["seed"]
    jobs = [joblib.delayed(execute_run)(config, rid, run_seed(seed, rid), str(root)) for rid in todo]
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


def main() -> None:
    """``python -m pipeline.generate [overrides]``: configuration errors are one line, exit code 2."""
    run_app("generate", generate, GenerateConfig)


if __name__ == "__main__":
    main()
