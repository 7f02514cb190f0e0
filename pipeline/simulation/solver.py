"""Time integration of a ``CoachTrackModel``: exudyn's solver settings and the step loop.

``simulate`` runs the static equilibrium under gravity (optional), then exudyn's
generalized-alpha integrator. Timing (exudyn calls the pre-step function with the END time
t of the step about to be solved, while the state is still that of the step's start):

- the pre-step function applies the track state of the step that ends at t,
  ``update(round(t / h))``;
- the post-step function (called once the step is solved, the state then is the state at
  t) records a sample when t lies on the output grid; the state at t = 0 (the static start,
  with the initial accelerations the solver computed) is recorded in the first pre-step
  call. Off-grid sub-steps of a step that exudyn had to reduce are not recorded, nor is any
  time twice.

SI units: times and steps [s], displacements [m], track state as in
``CoachTrackModel.set_track_state``.
"""

from __future__ import annotations

import exudyn as exu
import numpy as np

from pipeline.physics.topology import N_SETS
from pipeline.simulation.model import CoachTrackModel, numerical_differentiation
from pipeline.simulation.recorder import Recorder, SimulationResult

#: Newton's absolute residual tolerance. exudyn's default (1e-10) lies below the round-off
#: floor of this model's residual (1e-10 to 2e-9 with static forces of ~1e5 N): a run at rest
#: then "fails" to converge and exudyn halves the step, again and again. A moving run starts
#: each step at a residual of ~1e4 and stops at the relative tolerance (1e-8 of that, ~1e-4),
#: so 1e-6 only ends the iterations of steps that are already at rest.
NEWTON_ABSOLUTE_TOLERANCE = 1e-6
#: a sample is on the output grid when t / h lies this close to a whole number
GRID_TOLERANCE = 1e-6


class SolverDivergedError(RuntimeError):
    """exudyn's Newton iteration did not converge, even at its smallest step."""


def _quiet(settings: exu.SimulationSettings) -> exu.SimulationSettings:
    """No solution file, no sensors, no statistics printout."""
    settings.solution.file.write = False
    settings.solution.sensors.active = False
    settings.show.statistics = False
    return settings


def dynamic_settings(end_time_s: float, step_s: float, spectral_radius: float = 0.9,
                     update_masses: bool = False) -> exu.SimulationSettings:
    """Generalized-alpha settings: whole steps of ``step_s`` up to about ``end_time_s``."""
    settings = numerical_differentiation(_quiet(exu.SimulationSettings()))
    settings.timeIntegration.numberOfSteps = int(round(end_time_s / step_s))
    settings.timeIntegration.endTime = settings.timeIntegration.numberOfSteps * step_s
    settings.timeIntegration.generalizedAlpha.spectralRadius = spectral_radius
    settings.timeIntegration.newton.useModifiedNewton = True
    # the track changes stiffness every step: a fresh Jacobian per step (Newton then takes 3-4
    # iterations with the Hertz contact)
    settings.timeIntegration.newton.modifiedNewtonJacUpdatePerStep = True
    settings.timeIntegration.newton.absoluteTolerance = NEWTON_ABSOLUTE_TOLERANCE
    settings.timeIntegration.reuseConstantMassMatrix = not update_masses
    settings.timeIntegration.verboseMode = 0
    settings.show.computationTime = False
    settings.linearSolver.solverType = exu.LinearSolverType.EXUdense
    return settings


def static_settings() -> exu.SimulationSettings:
    settings = numerical_differentiation(_quiet(exu.SimulationSettings()))
    settings.staticSolver.verboseMode = 0
    return settings


def simulate(
    model: CoachTrackModel,
    end_time_s: float,
    step_s: float,
    output_period_s: float,
    update=None,
    initial_displacement_m: dict[str, float] | None = None,
    start_from_static: bool = True,
    spectral_radius: float = 0.9,
    update_masses: bool = False,
    sink=None,
    chunk_samples: int = 8192,
) -> SimulationResult | None:
    """Integrate ``model`` with exudyn's generalized-alpha solver; output every ``output_period_s``.

    ``update(step_index) -> dict`` (optional) gives the track state for the step that
    ends at ``step_index * step_s``: keys ``contact_offset_m``, ``<layer>_stiffness_npm``
    and, with ``update_masses``, ``<layer>_mass_kg`` (layer: sleeper, ballast, subgrade),
    each an array (4,). ``initial_displacement_m`` adds displacements (by coordinate
    name) to the start state. Samples are the states at t = 0, p, 2p, ... (p =
    ``output_period_s``, a whole number of steps), read from the solver state (no exudyn
    sensors) after each step: with ``sink``, ``sink(chunk)`` receives a
    ``SimulationResult`` every ``chunk_samples`` samples (memory stays constant; return
    False to stop the run) and nothing is returned; without, the whole result is returned.
    Raises :class:`SolverDivergedError` if exudyn's Newton iteration fails.
    """
    mbs = model.mbs
    settings = dynamic_settings(end_time_s, step_s, spectral_radius, update_masses)
    offsets = np.zeros(N_SETS)  # contact offsets in force, for the recorder

    def apply(state: dict) -> None:
        nonlocal offsets
        offsets = state.get("contact_offset_m", offsets)
        model.set_track_state(state)

    if update is not None:
        apply(update(0))
    mbs.Assemble()  # after all items are added: Assemble resets the initial state
    if start_from_static and model.gravity:
        model.place_axles_on_rails()  # Newton's start: every contact at its static approach
        mbs.SolveStatic(static_settings(), updateInitialValues=True)
    if initial_displacement_m:
        _displace(model, initial_displacement_m)

    stride = int(round(output_period_s / step_s))
    recorder = Recorder(model, chunk_samples, sink)
    next_step = [0]  # the step index of the next sample to record
    problem: list[str] = []
    stopped = []

    def record(k: int) -> bool:
        next_step[0] = k + stride
        if not recorder.record(k * step_s, offsets):
            stopped.append(k)
            return False
        return True

    def pre_step(mbs_, t):  # set after the static solve, which would call it too
        if next_step[0] == 0 and not record(0):  # the state at t = 0, before the first step
            return False
        if update is not None:
            apply(update(int(round(t / step_s))))
        return True

    def post_step(mbs_, t):
        k = t / step_s
        kr = int(round(k))
        if abs(k - kr) > GRID_TOLERANCE or kr < next_step[0]:
            return True  # an off-grid sub-step of a reduced step, or between samples
        if kr > next_step[0]:
            problem.append(f"exudyn's step reduction left the output grid: no sample at t = {next_step[0] * step_s:.6f} s")
            return False
        return record(kr)

    mbs.SetPreStepUserFunction(pre_step)
    mbs.SetPostStepUserFunction(post_step)
    try:
        ok = mbs.SolveDynamic(settings)
    except exu.SolverError:  # exudyn raises when it stops without success (its message is printed)
        ok = False
    if problem:
        raise SolverDivergedError(problem[0])
    if not ok and not stopped:
        t_fail = mbs.systemData.GetTime()
        raise SolverDivergedError(f"exudyn time integration did not converge (Newton failed at t = {t_fail:.4f} s, "
                                  f"even at the smallest step)")
    return recorder.finish()


def _displace(model: CoachTrackModel, displacement: dict[str, float]) -> None:
    """Add ``displacement`` [m or rad, by coordinate name] to the model's initial state."""
    index = model.coordinate_indices()
    data = model.mbs.systemData
    state = np.array(data.GetODE2Coordinates(configuration=exu.ConfigurationType.Initial))
    for name, value in displacement.items():
        state[index[name]] += value
    data.SetODE2Coordinates(state, configuration=exu.ConfigurationType.Initial)
