"""Time integration of a ``CoachTrackModel``: exudyn's solver settings and the step loop.

``simulate`` runs the static equilibrium under gravity (optional), then exudyn's
generalized-alpha integrator; a pre-step function feeds the track state of each step to
the model and samples the output into a ``Recorder``. SI units: times and steps [s],
displacements [m], track state as in ``CoachTrackModel.set_track_state``.
"""

from __future__ import annotations

import exudyn as exu
import numpy as np

from pipeline.physics.topology import N_SETS
from pipeline.simulation.model import CoachTrackModel
from pipeline.simulation.recorder import Recorder, SimulationResult


def _quiet(settings: exu.SimulationSettings) -> exu.SimulationSettings:
    """No solution file, no sensors, no statistics printout."""
    settings.solution.file.write = False
    settings.solution.sensors.active = False
    settings.show.statistics = False
    return settings


def dynamic_settings(end_time_s: float, step_s: float, spectral_radius: float = 0.9,
                     update_masses: bool = False) -> exu.SimulationSettings:
    """Generalized-alpha settings: whole steps of ``step_s`` up to about ``end_time_s``."""
    settings = _quiet(exu.SimulationSettings())
    settings.timeIntegration.numberOfSteps = int(round(end_time_s / step_s))
    settings.timeIntegration.endTime = settings.timeIntegration.numberOfSteps * step_s
    settings.timeIntegration.generalizedAlpha.spectralRadius = spectral_radius
    settings.timeIntegration.newton.useModifiedNewton = True
    # the track changes stiffness every step: a fresh Jacobian per step keeps Newton at ~1 iteration
    settings.timeIntegration.newton.modifiedNewtonJacUpdatePerStep = True
    settings.timeIntegration.reuseConstantMassMatrix = not update_masses
    settings.timeIntegration.verboseMode = 0
    settings.show.computationTime = False
    settings.linearSolver.solverType = exu.LinearSolverType.EXUdense
    return settings


def static_settings() -> exu.SimulationSettings:
    settings = _quiet(exu.SimulationSettings())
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
    name) to the start state. Output is recorded from the solver state (no exudyn
    sensors): with ``sink``, ``sink(chunk)`` receives a ``SimulationResult`` every
    ``chunk_samples`` samples (memory stays constant; return False to stop the run) and
    nothing is returned; without, the whole result is returned.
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
        mbs.SolveStatic(static_settings(), updateInitialValues=True)
    if initial_displacement_m:
        _displace(model, initial_displacement_m)

    stride = int(round(output_period_s / step_s))
    recorder = Recorder(model, chunk_samples, sink)
    stop = []

    def pre_step(mbs_, t):  # set after the static solve, which would call it too
        k = int(round(t / step_s))
        if k % stride == 0 and not recorder.record(t, offsets):
            stop.append(t)
            return False
        if update is not None:
            apply(update(k + 1))
        return True

    mbs.SetPreStepUserFunction(pre_step)
    ok = mbs.SolveDynamic(settings)
    if not ok and not stop:
        raise RuntimeError("exudyn time integration did not converge")
    if not stop and settings.timeIntegration.numberOfSteps % stride == 0:
        recorder.record(settings.timeIntegration.endTime, offsets)
    return recorder.finish()


def _displace(model: CoachTrackModel, displacement: dict[str, float]) -> None:
    """Add ``displacement`` [m or rad, by coordinate name] to the model's initial state."""
    index = model.coordinate_indices()
    data = model.mbs.systemData
    state = np.array(data.GetODE2Coordinates(configuration=exu.ConfigurationType.Initial))
    for name, value in displacement.items():
        state[index[name]] += value
    data.SetODE2Coordinates(state, configuration=exu.ConfigurationType.Initial)
