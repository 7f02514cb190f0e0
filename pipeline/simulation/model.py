"""The coach-and-track multibody model in exudyn: the only module that calls exudyn.

Vertical plane, x forward, y up. Car body and bogies are ``RigidBody2D`` bodies whose
unused horizontal coordinate is fixed to ground (``CoordinateConstraint``; in the modal
analysis the same coordinates are removed), so they move in bounce and pitch only. Axles,
sleepers, ballast and subgrade cylinders are ``Mass1D`` bodies moving vertically.
Suspensions are ``CartesianSpringDamper`` elements acting vertically between body points;
the wheel/rail contact and the layer springs are ``CoordinateSpringDamper`` elements:
axle -(k_H)- sleeper -(k_sl)- ballast -(k_ba)- subgrade -(k_su)- ground. The track
vertical irregularity is the contact spring's offset.

Every worker builds its own ``CoachTrackModel`` (a fresh ``SystemContainer``).
"""

from __future__ import annotations

from dataclasses import dataclass

import exudyn as exu
import exudyn.itemInterface as ei
import numpy as np
from exudyn.advancedUtilities import CreateSymbolicUserFunction

from pipeline.physics.linear_model import DOF_NAMES, N_SETS, SET_LAYERS
from pipeline.physics.parameters import TrackSet, Vehicle

GRAVITY_MS2 = 9.81
_VERTICAL = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # Mass1D local x -> global y


@dataclass
class SimulationResult:
    """Output sampled every ``output_period_s``; arrays (n_samples,) or (n_samples, 4 axles/sets)."""

    t_s: np.ndarray
    axle_acceleration_ms2: np.ndarray
    axle_displacement_m: np.ndarray
    contact_force_n: np.ndarray  # compressive positive
    subgrade_displacement_m: np.ndarray


class CoachTrackModel:
    """Coach with four infrastructure sets, one under each axle (DESIGN.md section 3)."""

    def __init__(self, vehicle: Vehicle, sets: TrackSet | list[TrackSet], gravity: bool = True):
        sets = [sets] * N_SETS if isinstance(sets, TrackSet) else list(sets)
        if len(sets) != N_SETS:
            raise ValueError(f"CoachTrackModel needs {N_SETS} track sets ({len(sets)} given)")
        self.vehicle, self.sets, self.gravity = vehicle, sets, gravity
        self.system_container = exu.SystemContainer()
        self.mbs = self.system_container.AddSystem()
        self._coordinate_of: dict[str, int] = {}
        self._node_names: list[tuple[int, dict[int, str]]] = []  # node -> {coordinate: name}
        self._fixed_nodes: list[int] = []
        self._symbolic_functions: list = []  # exudyn needs them alive while it integrates
        self._build()

    # -- construction ---------------------------------------------------------------
    def _build(self) -> None:
        mbs, v = self.mbs, self.vehicle
        ground_node = mbs.AddNode(ei.NodePointGround())
        self._ground_coordinate = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=ground_node, coordinate=0))
        lc = v.bogie_centre_distance_m / 2

        car_body = self._rigid_body_2d("car_body", 0.0, v.car_body_mass_kg, v.car_body_pitch_inertia_kgm2)
        bogies = [
            self._rigid_body_2d(f"bogie{j}", xb, v.bogie_mass_kg, v.bogie_pitch_inertia_kgm2)
            for j, xb in ((1, lc), (2, -lc))
        ]
        for bogie, xb in zip(bogies, (lc, -lc)):
            self._vertical_spring(car_body, [xb, 0, 0], bogie, [0, 0, 0], v.secondary_stiffness_npm, v.secondary_damping_nspm)

        self.axle_nodes, self.axle_bodies = [], []
        for i, x_axle in enumerate(v.axle_offsets_m(), start=1):
            node, body = self._vertical_mass(f"axle{i}_z", x_axle, v.axle_mass_kg)
            self.axle_nodes.append(node)
            self.axle_bodies.append(body)
            bogie, xb = (bogies[0], lc) if i <= 2 else (bogies[1], -lc)
            self._vertical_spring(bogie, [x_axle - xb, 0, 0], body, [0, 0, 0], v.primary_stiffness_npm, v.primary_damping_nspm)

        self.contacts, self.layer_springs, self.layer_bodies, self.layer_nodes = [], [], [], []
        for i, (x_axle, ts) in enumerate(zip(v.axle_offsets_m(), self.sets), start=1):
            nodes, bodies = {}, {}
            for layer in SET_LAYERS:
                nodes[layer], bodies[layer] = self._vertical_mass(f"{layer}{i}_z", x_axle, getattr(ts, f"{layer}_mass_kg"))
            axle_marker = self._coordinate_marker(self.axle_nodes[i - 1])
            markers = {layer: self._coordinate_marker(nodes[layer]) for layer in SET_LAYERS}
            contact = mbs.AddObject(ei.CoordinateSpringDamper(
                markerNumbers=[markers["sleeper"], axle_marker],
                stiffness=ts.contact_stiffness_npm, damping=ts.contact_damping_nspm))
            springs = {
                "sleeper": self._coordinate_spring(markers["ballast"], markers["sleeper"], ts.sleeper_stiffness_npm, ts.layer_damping_nspm),
                "ballast": self._coordinate_spring(markers["subgrade"], markers["ballast"], ts.ballast_stiffness_npm, ts.layer_damping_nspm),
                "subgrade": self._coordinate_spring(self._ground_coordinate, markers["subgrade"], ts.subgrade_stiffness_npm, ts.layer_damping_nspm),
            }
            self.contacts.append(contact)
            self.layer_springs.append(springs)
            self.layer_bodies.append(bodies)
            self.layer_nodes.append(nodes)
        self._targets = {"contact_offset_m": (self.contacts, "offset")}
        for layer in SET_LAYERS:
            self._targets[f"{layer}_stiffness_npm"] = ([s[layer] for s in self.layer_springs], "stiffness")
            self._targets[f"{layer}_mass_kg"] = ([b[layer] for b in self.layer_bodies], "mass")
        mbs.Assemble()

    def _rigid_body_2d(self, name: str, x_m: float, mass_kg: float, inertia_kgm2: float) -> int:
        node = self.mbs.AddNode(ei.NodeRigidBody2D(referenceCoordinates=[x_m, 0.0, 0.0]))
        body = self.mbs.AddObject(ei.ObjectRigidBody2D(nodeNumber=node, mass=mass_kg, inertia=inertia_kgm2))
        horizontal = self._coordinate_marker(node, 0)
        self.mbs.AddObject(ei.CoordinateConstraint(markerNumbers=[self._ground_coordinate, horizontal]))
        self._fixed_nodes.append(node)
        self._add_gravity(body)
        self._node_names.append((node, {1: f"{name}_z", 2: f"{name}_pitch"}))
        return body

    def _vertical_mass(self, name: str, x_m: float, mass_kg: float) -> tuple[int, int]:
        node = self.mbs.AddNode(ei.Node1D(referenceCoordinates=[0.0]))
        body = self.mbs.AddObject(ei.ObjectMass1D(nodeNumber=node, mass=mass_kg, referencePosition=[x_m, 0.0, 0.0],
                                                  referenceRotation=_VERTICAL))
        self._add_gravity(body)
        self._node_names.append((node, {0: name}))
        return node, body

    def _add_gravity(self, body: int) -> None:
        if self.gravity:
            marker = self.mbs.AddMarker(ei.MarkerBodyMass(bodyNumber=body))
            self.mbs.AddLoad(ei.LoadMassProportional(markerNumber=marker, loadVector=[0.0, -GRAVITY_MS2, 0.0]))

    def _coordinate_marker(self, node: int, coordinate: int = 0) -> int:
        return self.mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=node, coordinate=coordinate))

    def _coordinate_spring(self, marker_below: int, marker_above: int, stiffness: float, damping: float) -> int:
        return self.mbs.AddObject(ei.CoordinateSpringDamper(markerNumbers=[marker_below, marker_above], stiffness=stiffness,
                                                            damping=damping))

    def _vertical_spring(self, body0: int, local0, body1: int, local1, stiffness: float, damping: float) -> int:
        m0 = self.mbs.AddMarker(ei.MarkerBodyPosition(bodyNumber=body0, localPosition=local0))
        m1 = self.mbs.AddMarker(ei.MarkerBodyPosition(bodyNumber=body1, localPosition=local1))
        return self.mbs.AddObject(ei.CartesianSpringDamper(markerNumbers=[m0, m1], stiffness=[0.0, stiffness, 0.0],
                                                           damping=[0.0, damping, 0.0]))

    def modulate_sleeper_stiffness(self, amplitude: float, spacing_m: float, x0_m, speed_ms: float) -> None:
        """Sleeper-spacing effect: k_sl(t) = k_sl (1 + a cos(2 pi (x0_i + v t) / L_sl)) per set.

        Runs inside exudyn as a symbolic (C++) spring-force user function, so it costs no
        Python call per step; k_sl itself may still be updated as a parameter.
        """
        if amplitude == 0.0:
            return
        for i, springs in enumerate(self.layer_springs):
            phase0, rate = 2 * np.pi * float(x0_m[i]) / spacing_m, 2 * np.pi * speed_ms / spacing_m

            def springForceUserFunction(mbs, t, itemNumber, displacement, velocity, stiffness, damping, offset):
                return stiffness * (1.0 + amplitude * exu.symbolic.cos(phase0 + rate * t)) * (displacement - offset) \
                    + damping * velocity

            function = CreateSymbolicUserFunction(self.mbs, springForceUserFunction, "springForceUserFunction",
                                                  springs["sleeper"])
            self.mbs.SetObjectParameter(springs["sleeper"], "springForceUserFunction", function)
            self._symbolic_functions.append(function)

    # -- coordinates ----------------------------------------------------------------
    def coordinate_indices(self) -> dict[str, int]:
        """Exudyn ODE2 index of every named coordinate (``linear_model.DOF_NAMES``)."""
        if not self._coordinate_of:
            for node, names in self._node_names:
                start = self.mbs.GetNodeODE2Index(node)
                for offset, name in names.items():
                    self._coordinate_of[name] = start + offset
        return self._coordinate_of

    def fixed_coordinates(self) -> list[int]:
        """ODE2 indices of the constrained horizontal coordinates of car body and bogies."""
        return [self.mbs.GetNodeODE2Index(n) for n in self._fixed_nodes]

    # -- modal analysis -------------------------------------------------------------
    def undamped_modes(self) -> tuple[np.ndarray, np.ndarray]:
        """Eigenfrequencies [Hz] and mode shapes (rows in ``DOF_NAMES`` order) from exudyn.

        Uses ``ComputeODE2Eigenvalues`` with the fixed horizontal coordinates removed.
        """
        fixed = self.fixed_coordinates()
        n_free = self.mbs.systemData.ODE2Size() - len(fixed)
        settings = exu.SimulationSettings()
        settings.linearSolver.solverType = exu.LinearSolverType.EXUdense
        omega2, vectors = self.mbs.ComputeODE2Eigenvalues(
            simulationSettings=settings, constrainedCoordinates=fixed, ignoreAlgebraicEquations=True,
            numberOfEigenvalues=n_free)
        rows = [self.coordinate_indices()[name] for name in DOF_NAMES]
        return np.sqrt(np.abs(omega2)) / (2.0 * np.pi), np.asarray(vectors)[rows, :]

    # -- time integration ------------------------------------------------------------
    def simulate(
        self,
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
        """Integrate with exudyn's generalized-alpha solver; output every ``output_period_s``.

        ``update(step_index) -> dict`` (optional) gives the track state for the step that
        ends at ``step_index * step_s``: keys ``contact_offset_m``, ``<layer>_stiffness_npm``
        and, with ``update_masses``, ``<layer>_mass_kg`` (layer: sleeper, ballast, subgrade),
        each an array (4,). ``initial_displacement_m`` adds displacements (by coordinate
        name) to the start state. Output is recorded from the solver state (no exudyn
        sensors): with ``sink``, ``sink(chunk)`` receives a ``SimulationResult`` every
        ``chunk_samples`` samples (memory stays constant; return False to stop the run) and
        nothing is returned; without, the whole result is returned.
        """
        mbs = self.mbs
        settings = exu.SimulationSettings()
        settings.solution.file.write = False
        settings.solution.sensors.active = False
        settings.timeIntegration.numberOfSteps = int(round(end_time_s / step_s))
        settings.timeIntegration.endTime = settings.timeIntegration.numberOfSteps * step_s
        settings.timeIntegration.generalizedAlpha.spectralRadius = spectral_radius
        settings.timeIntegration.newton.useModifiedNewton = True
        # the track changes stiffness every step: a fresh Jacobian per step keeps Newton at ~1 iteration
        settings.timeIntegration.newton.modifiedNewtonJacUpdatePerStep = True
        settings.timeIntegration.reuseConstantMassMatrix = not update_masses
        settings.timeIntegration.verboseMode = 0
        settings.show.statistics = False
        settings.show.computationTime = False
        settings.linearSolver.solverType = exu.LinearSolverType.EXUdense

        self._offsets_now = np.zeros(N_SETS)
        if update is not None:
            self._apply(update(0))
        mbs.Assemble()  # after all items are added: Assemble resets the initial state
        if start_from_static and self.gravity:
            static = exu.SimulationSettings()
            static.solution.file.write = False
            static.solution.sensors.active = False
            static.show.statistics = False
            static.staticSolver.verboseMode = 0
            mbs.SolveStatic(static, updateInitialValues=True)
        if initial_displacement_m:
            self._displace(initial_displacement_m)

        stride = int(round(output_period_s / step_s))
        recorder = _Recorder(self, chunk_samples, sink)
        stop = []

        def pre_step(mbs_, t):  # set after the static solve, which would call it too
            k = int(round(t / step_s))
            if k % stride == 0 and not recorder.record(t):
                stop.append(t)
                return False
            if update is not None:
                self._apply(update(k + 1))
            return True

        mbs.SetPreStepUserFunction(pre_step)
        ok = mbs.SolveDynamic(settings)
        if not ok and not stop:
            raise RuntimeError("exudyn time integration did not converge")
        if not stop and settings.timeIntegration.numberOfSteps % stride == 0:
            recorder.record(settings.timeIntegration.endTime)
        return recorder.finish()

    def _apply(self, state: dict) -> None:
        """Set per-set parameters: ``state`` maps a key of ``_targets`` to 4 values."""
        set_param = self.mbs.SetObjectParameter
        if "contact_offset_m" in state:
            self._offsets_now = state["contact_offset_m"]
        for key, values in state.items():
            objects, parameter = self._targets[key]
            for item, value in zip(objects, values):
                set_param(item, parameter, float(value))

    def _displace(self, displacement: dict[str, float]) -> None:
        index = self.coordinate_indices()
        state = self.mbs.systemData.GetODE2Coordinates(configuration=exu.ConfigurationType.Initial)
        state = np.array(state)
        for name, value in displacement.items():
            state[index[name]] += value
        self.mbs.systemData.SetODE2Coordinates(state, configuration=exu.ConfigurationType.Initial)


class _Recorder:
    """Collects output samples from the solver state into fixed-size chunks."""

    FIELDS = ("acc", "disp", "sleeper", "vel", "sleeper_vel", "subgrade", "offset")

    def __init__(self, model: CoachTrackModel, chunk_samples: int, sink):
        index = model.coordinate_indices()
        self.data = model.mbs.systemData
        self.axles = np.array([index[f"axle{i}_z"] for i in range(1, N_SETS + 1)])
        self.sleepers = np.array([index[f"sleeper{i}_z"] for i in range(1, N_SETS + 1)])
        self.subgrades = np.array([index[f"subgrade{i}_z"] for i in range(1, N_SETS + 1)])
        self.k_contact = np.array([s.contact_stiffness_npm for s in model.sets])
        self.c_contact = np.array([s.contact_damping_nspm for s in model.sets])
        self.model, self.sink, self.size = model, sink, chunk_samples
        self.kept: list[SimulationResult] = []
        self._new_buffers()

    def _new_buffers(self) -> None:
        self.t = np.empty(self.size)
        self.buffers = {name: np.empty((self.size, N_SETS)) for name in self.FIELDS}
        self.n = 0

    def record(self, t: float) -> bool:
        q = np.asarray(self.data.GetODE2Coordinates())
        v = np.asarray(self.data.GetODE2Coordinates_t())
        j, b = self.n, self.buffers
        self.t[j] = t
        b["acc"][j] = np.asarray(self.data.GetODE2Coordinates_tt())[self.axles]
        b["disp"][j], b["sleeper"][j], b["subgrade"][j] = q[self.axles], q[self.sleepers], q[self.subgrades]
        b["vel"][j], b["sleeper_vel"][j] = v[self.axles], v[self.sleepers]
        b["offset"][j] = self.model._offsets_now
        self.n += 1
        return self.flush() if self.n == self.size else True

    def flush(self) -> bool:
        if self.n == 0:
            return True
        b = {name: values[:self.n] for name, values in self.buffers.items()}
        # contact spring force on (axle - sleeper - offset), compressive positive
        force = -(self.k_contact * (b["disp"] - b["sleeper"] - b["offset"]) + self.c_contact * (b["vel"] - b["sleeper_vel"]))
        chunk = SimulationResult(self.t[:self.n].copy(), b["acc"].copy(), b["disp"].copy(), force, b["subgrade"].copy())
        self._new_buffers()
        if self.sink is None:
            self.kept.append(chunk)
            return True
        return self.sink(chunk) is not False

    def finish(self) -> SimulationResult | None:
        self.flush()
        if self.sink is not None:
            return None
        parts = self.kept
        return SimulationResult(*(np.concatenate([getattr(p, f) for p in parts]) for f in
                                  ("t_s", "axle_acceleration_ms2", "axle_displacement_m", "contact_force_n",
                                   "subgrade_displacement_m")))


def exudyn_version() -> str:
    return exu.GetVersionString()
