"""Throughput routes of the drive-by generator: what each would buy, measured in CPU time.

Target: 100 km of track per core-minute end to end on ``dataset=train_small`` (500 m runs,
60-110 km/h) at the default (auto) step of 1/6 ms. Every figure is CPU time
(``time.process_time``, this process only), the median of ``--repeats`` repeats.

Sections (``--only`` picks some):

``baseline``  one train_small run (``simulate_run`` with a root, as a worker runs it) at
              ``--speed-kmh``: CPU per stage, steps, Newton iterations, Jacobians, exudyn's
              timers (an extra set of repeats with ``solver_timers=True``), us per step, the
              fixed per-run cost and km/core-min of the run.
``fixed``     the same run with timers wrapped around its set-up pieces (model construction,
              Assemble, static solve, sensors, solver initialisation, feed, the ground truth's
              track build / eigen-solves / step rule / prominence, writing): what reusing one
              exudyn system per worker could save at most.
``system``    the integration alone (a loop equal to ``solver.simulate``) on ``--short-m`` runs:
              pre-step variants (the production feed / a no-op Python pre-step / none, fixed
              track) and K = 1, 2, 4 independent coach+track models in ONE exudyn system
              (different seeds, dense and sparse linear solver): per-run-step cost against K.
``explicit``  exudyn's explicit solvers (RK44, DOPRI5, ExplicitEuler, ...) on the same model:
              us per step at 1/6 ms, the largest stable step (bisection) and the axle
              acceleration's RMS difference from the implicit default and from an implicit run at
              a 4x finer step.
``explicit_check`` RK44 and implicit self-convergence (h vs h/4) and RK44 against implicit
              with and without the per-step contact-offset input (not in the default set).
``bound``     the CPU per step a run may cost for 100 km/core-min at 60, 85 and 110 km/h.

Run::

    .venv/bin/python bench/routes/measure.py            # about 6 minutes; docs/throughput.md
    .venv/bin/python bench/routes/measure.py --only baseline fixed --repeats 3

Prints a table per section and writes ``data/bench/routes.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import exudyn as exu
import numpy as np

import pipeline.generation.run as run_module
import pipeline.simulation.drive_by as drive_by_module
import pipeline.simulation.solver as solver_module
from pipeline.generation.run import StageTimes, plan_run, simulate_run
from pipeline.simulation.model import CoachTrackModel
from pipeline.simulation.solver import _apply

# the other two modules of this folder (run as a script, its folder is on sys.path)
from explicit import explicit_check, explicit_routes
from harness import Drive, config, drives_in_one_system, integrate, km_per_core_min, median, steps_for

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "data" / "bench" / "routes.json"
TARGET_KM_PER_CORE_MIN = 100.0


def one_run(cfg, seed: int, timers: bool) -> dict:
    times = StageTimes(solver_timers=timers)
    with tempfile.TemporaryDirectory() as tmp:
        cpu = time.process_time()
        result = simulate_run(cfg, seed=seed, root=tmp, run_id=0, times=times)
        cpu = time.process_time() - cpu
    if result.status != "ok":
        raise RuntimeError(result.error)
    s = result.solver
    return {"cpu_s": cpu, "stages_s": dict(result.stage_s), "steps": s.steps, "newton": s.newton_iterations,
            "jacobians": s.jacobians, "timer_s": dict(s.timer_s), "speed_kmh": result.scalars["speed_kmh"],
            "step_s": result.scalars["step_s"], "length_m": result.scalars["length_m"]}


def baseline(cfg, seed: int, repeats: int) -> dict:
    plain = [one_run(cfg, seed, False) for _ in range(repeats)]
    timed = [one_run(cfg, seed, True) for _ in range(repeats)]
    steps = plain[0]["steps"]
    cpu = median(r["cpu_s"] for r in plain)
    stages = {k: median(r["stages_s"].get(k, 0.0) for r in plain) for k in ("track", "ground_truth", "integration",
                                                                             "writing")}
    integration = stages["integration"]
    timer_us = {k: median(r["timer_s"][k] for r in timed) / steps * 1e6 for k in timed[0]["timer_s"]}
    timed_integration_us = median(r["stages_s"]["integration"] for r in timed) / steps * 1e6
    timer_us["not_in_exudyn_timers"] = timed_integration_us - sum(timer_us.values())
    return {"seed": seed, "speed_kmh": plain[0]["speed_kmh"], "step_s": plain[0]["step_s"],
            "length_m": plain[0]["length_m"], "steps": steps, "newton_per_step": plain[0]["newton"] / steps,
            "jacobians": plain[0]["jacobians"], "cpu_s": cpu, "cpu_s_all": [r["cpu_s"] for r in plain],
            "stages_s": stages, "integration_us_per_step": integration / steps * 1e6,
            "integration_us_per_step_with_timers": timed_integration_us,
            "fixed_ms_per_run": (cpu - integration) * 1e3, "km_per_core_min": km_per_core_min(plain[0]["length_m"], cpu),
            "km_per_core_min_if_no_fixed": km_per_core_min(plain[0]["length_m"], integration),
            "km_per_core_min_if_no_integration": km_per_core_min(plain[0]["length_m"], cpu - integration),
            "timer_us_per_step": timer_us}


# -- 2. fixed per-run costs ---------------------------------------------------------------
class Clock:
    """Accumulates CPU seconds of wrapped callables by label (nested labels overlap)."""

    def __init__(self):
        self.s: dict[str, float] = {}
        self.active: list[str] = []  # the labels running now (outermost first)
        self._undo: list = []

    def wrap(self, owner, name: str, label) -> None:
        """Time ``owner.name`` as ``label`` (or ``label(active labels)``, a label by context)."""
        original = getattr(owner, name)

        def timed(*args, **kwargs):
            this = label(self.active) if callable(label) else label
            self.active.append(this)
            start = time.process_time()
            try:
                return original(*args, **kwargs)
            finally:
                self.s[this] = self.s.get(this, 0.0) + time.process_time() - start
                self.active.pop()

        setattr(owner, name, timed)
        self._undo.append((owner, name, original))

    def restore(self) -> None:
        for owner, name, original in reversed(self._undo):
            setattr(owner, name, original)
        self._undo.clear()


def timed_solver_class(clock: Clock):
    """exudyn's implicit solver with InitializeSolver / SolveSteps / FinalizeSolver timed."""
    class Timed(exu.MainSolverImplicitSecondOrder):
        pass

    for name, label in (("InitializeSolver", "solver_initialise"), ("SolveSteps", "solve_steps"),
                        ("FinalizeSolver", "solver_finalise")):
        clock.wrap(Timed, name, label)
    return Timed


def fixed_costs_once(cfg, seed: int) -> dict:
    clock = Clock()
    original_solver = exu.MainSolverImplicitSecondOrder
    pieces = [  # (owner, attribute, label)
        (run_module, "sample_profile", "gt.profile_sampling"), (run_module, "build_track", "gt.build_track (incl. eigen)"),
        (run_module, "mbs_subgrade_frequency", "gt.eigen_subgrade_mode"),
        (run_module, "subgrade_peak_prominence_db", "gt.observability_prominence"),
        (run_module, "with_observability", "gt.with_observability"), (run_module, "choose_step", "gt.step_rule"),
        (run_module, "synthesize", "gt.irregularity_synthesis"), (run_module, "defect_profile", "gt.defect_profile"),
        (drive_by_module, "TrackFeed", "feed_construction (first chunk)"),
        (drive_by_module, "SensorChain", "sensor_chain_construction"),
        (drive_by_module, "contact_springs", "contact_springs"),
        (drive_by_module, "_felt_by_the_wheel", "contact_filter"),
        (drive_by_module, "CoachTrackModel", "model_construction (incl. its Assemble)"),
        (CoachTrackModel, "modulate_sleeper_stiffness", "model_modulation_springs"),
        (exu.MainSystem, "Assemble", lambda active: "assemble (inside construction)" if any(
            a.startswith("model_construction") for a in active) else "assemble (before the static solve)"),
        (CoachTrackModel, "place_axles_on_rails", "static_solve"), (exu.MainSystem, "SolveStatic", "static_solve"),
        (solver_module, "Recorder", "sensor_setup (Recorder)"),
        (solver_module, "dynamic_settings", "solver_settings"),
    ]
    try:
        for owner, name, label in pieces:
            clock.wrap(owner, name, label)
        exu.MainSolverImplicitSecondOrder = timed_solver_class(clock)
        run = one_run(cfg, seed, False)
    finally:
        exu.MainSolverImplicitSecondOrder = original_solver
        clock.restore()
    return {"run": run, "pieces_s": clock.s}


def fixed_costs(cfg, seed: int, repeats: int) -> dict:
    runs = [fixed_costs_once(cfg, seed) for _ in range(repeats)]
    labels = sorted({k for r in runs for k in r["pieces_s"]})
    pieces_ms = {k: median(r["pieces_s"].get(k, 0.0) for r in runs) * 1e3 for k in labels}
    cpu = median(r["run"]["cpu_s"] for r in runs)
    stages_ms = {k: median(r["run"]["stages_s"].get(k, 0.0) for r in runs) * 1e3
                 for k in ("track", "ground_truth", "integration", "writing")}
    steps_ms = pieces_ms.get("solve_steps", 0.0)
    length = runs[0]["run"]["length_m"]
    # what a reused exudyn system could save: building it (its Assemble included), the second
    # Assemble and the static solve; the wider set-up adds the sensors and the solver's initialisation
    reusable = pieces_ms["model_construction (incl. its Assemble)"] + pieces_ms.get("model_modulation_springs", 0) \
        + pieces_ms["assemble (before the static solve)"] + pieces_ms["static_solve"]
    wider = reusable + pieces_ms["sensor_setup (Recorder)"] + pieces_ms.get("solver_initialise", 0) \
        + pieces_ms.get("solver_finalise", 0)
    integration_rest = stages_ms["integration"] - steps_ms
    return {"cpu_ms": cpu * 1e3, "stages_ms": stages_ms, "pieces_ms": pieces_ms,
            "integration_outside_solve_steps_ms": integration_rest,
            "fixed_ms": cpu * 1e3 - steps_ms,
            "reusable_system_ms": reusable, "reusable_system_with_sensors_and_init_ms": wider,
            "km_per_core_min": km_per_core_min(length, cpu),
            "km_per_core_min_if_system_reused": km_per_core_min(length, cpu - reusable / 1e3),
            "km_per_core_min_if_all_fixed_zero": km_per_core_min(length, steps_ms / 1e3)}


def system_routes(cfg, seed: int, repeats: int, travel_m: float, ks=(1, 2, 4)) -> dict:
    seeds = [seed + 1000 * i for i in range(max(ks))]
    rows = {}

    def measure(label, k, pre_step="feed", linear=exu.LinearSolverType.EXUdense, timers=False):
        runs = []
        for _ in range(repeats):
            drives = drives_in_one_system(cfg, seeds[:k])
            r = integrate(drives, steps_for(drives, travel_m), pre_step=pre_step, linear_solver=linear, timers=timers)
            if not r["ok"]:
                raise RuntimeError(f"{label}: {r['error']}")
            runs.append(r)
        steps = runs[0]["steps"]
        us = median(r["cpu_s"] for r in runs) / steps * 1e6
        rows[label] = {"K": k, "pre_step": pre_step, "linear_solver": str(linear).split(".")[-1], "steps": steps,
                       "us_per_step": us, "us_per_run_step": us / k,
                       "us_per_step_solve_steps_only": median(r["cpu_solve_steps_s"] for r in runs) / steps * 1e6,
                       "newton_per_step": runs[0]["newton"] / steps, "jacobians": runs[0]["jacobians"],
                       "all_us_per_step": [r["cpu_s"] / steps * 1e6 for r in runs]}
        if timers:
            rows[label]["timer_us_per_step"] = {n: median(r["timer_s"][n] for r in runs) / steps * 1e6
                                                for n in runs[0]["timer_s"]}
        print(f"  {label:34s} {us:8.2f} us/step  {us / k:8.2f} us/run-step  newton/step "
              f"{rows[label]['newton_per_step']:.2f}", flush=True)

    measure("K=1 feed (production pre-step)", 1)
    measure("K=1 feed, exudyn timers", 1, timers=True)
    measure("K=1 offsets only (no layer updates)", 1, "offsets")
    measure("K=1 no-op Python pre-step", 1, "noop")
    measure("K=1 no pre-step (fixed track)", 1, "none")
    measure("K=1 no pre-step, exudyn timers", 1, "none", timers=True)
    for k in ks[1:]:
        measure(f"K={k} feed, dense", k)
    for k in ks:
        measure(f"K={k} feed, EigenSparse", k, linear=exu.LinearSolverType.EigenSparse)
    dense = [rows["K=1 feed (production pre-step)"]] + [rows[f"K={k} feed, dense"] for k in ks[1:]]
    sparse = [rows[f"K={k} feed, EigenSparse"] for k in ks]
    fits = {}
    for name, group in (("dense", dense), ("sparse", sparse)):
        b, a = np.polyfit([r["K"] for r in group], [r["us_per_step"] for r in group], 1)
        fits[name] = {"per_system_a_us": float(a), "per_run_b_us": float(b)}
    body = pre_step_body(cfg, seed, repeats, travel_m)
    print(f"  pre-step body alone (Python loop, no exudyn step): {body['us_per_step']:.2f} us/step", flush=True)
    return {"seeds": seeds[:max(ks)], "travel_m": travel_m, "rows": rows, "fit_us_per_step": fits,
            "pre_step_body": body}


def pre_step_body(cfg, seed: int, repeats: int, travel_m: float) -> dict:
    """CPU of the production pre-step's work (feed.step, SetVector, layer updates) per step,
    called in a plain Python loop: what a precomputed (C++) feed could save, the call
    overhead of exudyn's Python hook aside (no-op pre-step minus none)."""
    values = []
    for _ in range(repeats):
        d = Drive(cfg, seed)
        n = steps_for([d], travel_m)
        model, step, apply = d.model, d.feed.step, _apply
        set_offsets = model.contact_offsets.SetVector
        start = time.process_time()
        for k in range(1, n + 1):
            offsets, events = step(k)
            set_offsets(offsets)
            if events:
                apply(model, None, events)
        values.append((time.process_time() - start) / n * 1e6)
    return {"us_per_step": median(values), "all": values}


# -- bound ---------------------------------------------------------------------------------
def bound(step_s: float, fixed_ms: float | None, run_steps_per_m: dict | None = None) -> dict:
    """us per step allowed for 100 km/core-min: pure track (1 km of travel) and for a 500 m
    run with its lead-in and coach length, after the measured fixed cost."""
    out = {}
    for kmh in (60.0, 85.0, 110.0):
        v = kmh / 3.6
        steps_per_km = 1000.0 / v / step_s
        budget_s_per_km = 60.0 / TARGET_KM_PER_CORE_MIN
        row = {"steps_per_km": steps_per_km, "us_per_step_pure": budget_s_per_km / steps_per_km * 1e6}
        if run_steps_per_m is not None:
            travel_m, length_m = run_steps_per_m["travel_m"], run_steps_per_m["length_m"]
            steps = travel_m / v / step_s
            budget = budget_s_per_km * length_m / 1000.0
            row["run_steps"] = steps
            row["us_per_step_run_no_fixed"] = budget / steps * 1e6
            if fixed_ms is not None:
                row["us_per_step_run_after_fixed"] = (budget - fixed_ms / 1e3) / steps * 1e6
        out[f"{kmh:g}"] = row
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--only", nargs="*", default=["baseline", "fixed", "system", "explicit", "explicit_check", "bound"])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--seed", type=int, default=123)
    p.add_argument("--speed-kmh", type=float, default=85.0, help="fixed speed (spread 0); 0: the preset's draw")
    p.add_argument("--short-m", type=float, default=150.0, help="travel [m] integrated in the system/explicit experiments (the first part of a 500 m run)")
    p.add_argument("--solvers", nargs="*", default=["RK44", "DOPRI5", "ExplicitEuler", "RK33", "ExplicitMidpoint",
                                                     "VelocityVerlet"], help="explicit DynamicSolverType names")
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args(argv)
    overrides = ["dataset=train_small", "dataset.n_runs=4"]
    if args.speed_kmh:
        overrides += [f"sim.speed_kmh={args.speed_kmh}", "sim.speed_spread_kmh=0"]
    cfg = config(overrides)
    results = json.loads(args.out.read_text()) if args.out.exists() else {}
    results["meta"] = {"overrides": overrides, "repeats": args.repeats, "exudyn": exu.config.Version(),
                       "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "python": sys.version.split()[0]}
    if "baseline" in args.only:
        print("== 1. baseline: one train_small run (500 m)", flush=True)
        b = results["baseline"] = baseline(cfg, args.seed, args.repeats)
        print(f"  {b['speed_kmh']:.1f} km/h, step {b['step_s'] * 1e3:.4f} ms, {b['steps']} steps, "
              f"{b['newton_per_step']:.2f} Newton/step, {b['jacobians']} Jacobians")
        print(f"  CPU {b['cpu_s']:.3f} s (all {['%.3f' % c for c in b['cpu_s_all']]}), stages "
              + ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in b["stages_s"].items()))
        print(f"  integration {b['integration_us_per_step']:.2f} us/step, fixed {b['fixed_ms_per_run']:.0f} ms/run, "
              f"{b['km_per_core_min']:.1f} km/core-min (integration only {b['km_per_core_min_if_no_fixed']:.1f}; "
              f"fixed only {b['km_per_core_min_if_no_integration']:.1f})")
        print("  exudyn timers [us/step]: " + ", ".join(f"{k} {v:.2f}" for k, v in b["timer_us_per_step"].items()
                                                       if abs(v) >= 0.01))
    if "fixed" in args.only:
        print("== 2. fixed per-run costs (reuse one system per worker)", flush=True)
        f = results["fixed"] = fixed_costs(cfg, args.seed, args.repeats)
        for k, v in sorted(f["pieces_ms"].items()):
            print(f"  {k:44s} {v:8.1f} ms")
        print("  stages: " + ", ".join(f"{k} {v:.0f} ms" for k, v in f["stages_ms"].items()))
        print(f"  fixed (all but SolveSteps) {f['fixed_ms']:.0f} ms; reusable system {f['reusable_system_ms']:.1f} ms "
              f"(with sensors+init {f['reusable_system_with_sensors_and_init_ms']:.1f} ms); km/core-min "
              f"{f['km_per_core_min']:.1f} -> reused {f['km_per_core_min_if_system_reused']:.1f}, all fixed zero "
              f"{f['km_per_core_min_if_all_fixed_zero']:.1f}")
        save(args.out, results)
    if "system" in args.only:
        print(f"== 3./5. per-system overhead and pre-step ({args.short_m:g} m runs)", flush=True)
        results["system"] = system_routes(cfg, args.seed, args.repeats, args.short_m)
        print(f"  fit us/step = a + b K: {results['system']['fit_us_per_step']}")
        save(args.out, results)
    if "explicit" in args.only:
        print(f"== 4. explicit integrators ({args.short_m:g} m run)", flush=True)
        results["explicit"] = explicit_routes(cfg, args.seed, args.repeats, args.short_m, args.solvers)
        save(args.out, results)
    if "explicit_check" in args.only:
        print("== 4b. explicit vs implicit: convergence and the per-step input", flush=True)
        results["explicit_check"] = explicit_check(cfg, args.seed)
        save(args.out, results)
    if "bound" in args.only or "baseline" in args.only:
        b = results.get("baseline", {})
        plan = plan_run(cfg, args.seed, 0)
        offsets = np.asarray(plan.vehicle.axle_offsets_m())
        travel = {"length_m": float(cfg.sim.length_m),
                  "travel_m": float(cfg.sim.lead_in_m + cfg.sim.length_m + offsets.max() - offsets.min())}
        results["bound"] = bound(b.get("step_s", 1 / 6000), results.get("fixed", {}).get("fixed_ms",
                                 b.get("fixed_ms_per_run")), travel)
        print("== bound: us per step for 100 km/core-min at 1/6 ms")
        for kmh, row in results["bound"].items():
            print(f"  {kmh:>4s} km/h: " + ", ".join(f"{k} {v:.2f}" for k, v in row.items()))
    save(args.out, results)
    print(f"wrote {args.out}")
    return 0


def save(path: Path, results: dict) -> None:
    """Write the results so far (each section saves: a later failure keeps the earlier ones)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=1, default=float))


if __name__ == "__main__":
    sys.exit(main())
