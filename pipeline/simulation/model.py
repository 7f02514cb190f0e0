"""The coach-and-track multibody model built in exudyn: bodies, springs, markers, modes.

This module builds the system, modulates and updates its track parameters and solves its
undamped modes; ``solver`` integrates it and ``recorder`` samples the output
(docs/model.md section 2). SI units: m, rad, kg, kg m^2, N/m, N s/m; frequencies in Hz;
coordinates named and ordered as in ``pipeline.physics.topology``.

Vertical plane, x forward, y up. Car body and bogies are ``RigidBody2D`` bodies whose
unused horizontal coordinate is fixed to ground (``CoordinateConstraint``; in the modal
analysis the same coordinates are removed), so they move in bounce and pitch only. Axles,
sleepers, ballast and subgrade cylinders are ``Mass1D`` bodies moving vertically.
Suspensions are ``CartesianSpringDamper`` elements acting vertically between body points;
the wheel/rail contact and the layer springs are ``CoordinateSpringDamper`` elements:
axle -(Hertz)- sleeper -(k_sl)- ballast -(k_ba)- subgrade -(k_su)- ground.

- Contact: F = C_H delta^1.5 (+ c_H d(delta)/dt while in contact, never tensile) for
  delta > 0 and F = 0 otherwise (the wheel lifts off), as a symbolic (C++) spring-force
  user function. ``delta = delta_0 + r - (z_axle - z_sleeper)``: the reference configuration
  holds the static approach delta_0 (so z = 0 is the contact under its static load W) and
  the track vertical irregularity r is the spring's offset. C_H and delta_0 follow from the
  set's linearised ``contact_stiffness_npm`` and W (``pipeline.physics.contact``).
- Self-weight preload: each layer spring carries the weight of the infrastructure bodies
  above it in its offset (sleeper spring m_sl g / k_sl, ballast spring (m_sl + m_ba) g /
  k_ba, subgrade spring (m_sl + m_ba + m_su) g / k_su), updated whenever a layer mass or
  stiffness changes. Gravity acts on every body, so the infrastructure bodies rest at z = 0
  under their own weight and move only under the axle load and the dynamics: a travelling
  set whose masses or stiffnesses change shows no self-weight settlement along the track.

Every worker builds its own ``CoachTrackModel`` (a fresh ``SystemContainer``).
"""

from __future__ import annotations

import exudyn as exu
import exudyn.itemInterface as ei
import numpy as np
from exudyn.advancedUtilities import CreateSymbolicUserFunction

from pipeline.physics.contact import GRAVITY_MS2, hertz_law_from_linearisation, static_axle_load_n
from pipeline.physics.parameters import TrackSet, Vehicle
from pipeline.physics.topology import DOF_NAMES, N_SETS, SET_LAYERS

#: numerical differentiation step for exudyn's Jacobians of the user-function springs,
#: relative to max(|q|, minimum size): with these the modes at the static state match the
#: hand-assembled (linearised) ones to ~5e-8; exudyn's defaults (1e-7, 0.01) give ~4e-5
JACOBIAN_RELATIVE_EPSILON = 1e-9
JACOBIAN_MINIMUM_COORDINATE_M = 1e-4


def numerical_differentiation(settings: exu.SimulationSettings) -> exu.SimulationSettings:
    """Set the Jacobian step of the static solver and the time integration (see above)."""
    for newton in (settings.staticSolver.newton, settings.timeIntegration.newton):
        newton.numericalDifferentiation.relativeEpsilon = JACOBIAN_RELATIVE_EPSILON
        newton.numericalDifferentiation.minimumCoordinateSize = JACOBIAN_MINIMUM_COORDINATE_M
    return settings


_VERTICAL = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # Mass1D local x -> global y


class CoachTrackModel:
    """Coach with four infrastructure sets, one under each axle (docs/model.md section 2)."""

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
        self.static_load_n = static_axle_load_n(vehicle)
        laws = [hertz_law_from_linearisation(ts.contact_stiffness_npm, self.static_load_n) for ts in sets]
        self.hertz_constant_npm15 = np.array([c for c, _ in laws])
        self.static_approach_m = np.array([d for _, d in laws])
        self.contact_damping_nspm = np.array([ts.contact_damping_nspm for ts in sets])
        self._layer_state = {f"{layer}_{what}": np.array([getattr(ts, f"{layer}_{what}") for ts in sets], dtype=float)
                             for layer in SET_LAYERS for what in ("mass_kg", "stiffness_npm")}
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
                stiffness=float(self.hertz_constant_npm15[i - 1]), damping=ts.contact_damping_nspm))
            self._hertz_contact(contact, float(self.static_approach_m[i - 1]))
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
        self._set_preload()
        mbs.Assemble()

    def _hertz_contact(self, contact: int, approach_m: float) -> None:
        """F = C_H delta^1.5 (+ c d(delta)/dt, never tensile) while delta = delta_0 + r - (z_a - z_s) > 0,
        else 0; exudyn's spring force is tension-positive: it returns -F."""

        def springForceUserFunction(mbs, t, itemNumber, displacement, velocity, stiffness, damping, offset):
            delta = approach_m + offset - displacement
            force = stiffness * exu.symbolic.max(delta, 0.0) ** 1.5 - damping * velocity
            zero = exu.symbolic.Real(0.0)
            return -exu.symbolic.IfThenElse(delta > zero, exu.symbolic.max(force, zero), zero)

        function = CreateSymbolicUserFunction(self.mbs, springForceUserFunction, "springForceUserFunction", contact)
        self.mbs.SetObjectParameter(contact, "springForceUserFunction", function)
        self._symbolic_functions.append(function)

    def _set_preload(self, changed=SET_LAYERS) -> None:
        """Layer-spring offsets carrying the self-weight of the bodies above (0 without gravity),
        for the springs whose offset depends on ``changed`` layers (a layer's mass moves its own
        spring's and every spring below; its stiffness only its own)."""
        g = GRAVITY_MS2 if self.gravity else 0.0
        state = self._layer_state
        weight = np.zeros(N_SETS)
        for layer in SET_LAYERS:  # top down: sleeper, ballast, subgrade
            weight = weight + g * state[f"{layer}_mass_kg"]
            if layer not in changed:
                continue
            offsets = (weight / state[f"{layer}_stiffness_npm"]).tolist()
            for springs, offset in zip(self.layer_springs, offsets):
                self.mbs.SetObjectParameter(springs[layer], "offset", offset)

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
        """Exudyn ODE2 index of every named coordinate (``topology.DOF_NAMES``)."""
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
    def undamped_modes(self, at_static_state: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Eigenfrequencies [Hz] and mode shapes (rows in ``DOF_NAMES`` order) from exudyn.

        With ``at_static_state`` (and gravity), the static equilibrium is solved first and
        the modes are those of the system linearised there (the Hertz contacts at their
        static load). Uses ``ComputeODE2Eigenvalues`` with the fixed horizontal coordinates
        removed; exudyn differentiates the user-function springs numerically.
        """
        fixed = self.fixed_coordinates()
        n_free = self.mbs.systemData.ODE2Size() - len(fixed)
        settings = numerical_differentiation(exu.SimulationSettings())
        settings.linearSolver.solverType = exu.LinearSolverType.EXUdense
        if at_static_state and self.gravity:
            self.place_axles_on_rails()
            static = numerical_differentiation(exu.SimulationSettings())
            static.solution.file.write = False
            static.solution.sensors.active = False
            static.staticSolver.verboseMode = 0
            self.mbs.SolveStatic(static, updateInitialValues=True)
        omega2, vectors = self.mbs.ComputeODE2Eigenvalues(
            simulationSettings=settings, constrainedCoordinates=fixed, ignoreAlgebraicEquations=True,
            numberOfEigenvalues=n_free)
        rows = [self.coordinate_indices()[name] for name in DOF_NAMES]
        return np.sqrt(np.abs(omega2)) / (2.0 * np.pi), np.asarray(vectors)[rows, :]

    def place_axles_on_rails(self) -> None:
        """Start the static solve with every axle on its rail, z_axle = z_sleeper + r (each
        contact at its static approach): from z = 0 a contact over a dip of the rail would be
        open (no stiffness) and the coach would float (singular Jacobian)."""
        index = self.coordinate_indices()
        data = self.mbs.systemData
        q = np.array(data.GetODE2Coordinates(configuration=exu.ConfigurationType.Initial))
        for i, contact in enumerate(self.contacts, start=1):
            q[index[f"axle{i}_z"]] = q[index[f"sleeper{i}_z"]] + float(self.mbs.GetObjectParameter(contact, "offset"))
        data.SetODE2Coordinates(q, configuration=exu.ConfigurationType.Initial)

    # -- track state ----------------------------------------------------------------
    def set_track_state(self, state: dict) -> None:
        """Set per-set parameters: ``state`` maps a key to 4 values (one per set).

        Keys: ``contact_offset_m`` [m] (track irregularity), ``<layer>_stiffness_npm`` [N/m]
        and ``<layer>_mass_kg`` [kg], layer in ``SET_LAYERS``. A layer change also moves the
        self-weight preload of that set's springs with it.
        """
        set_param = self.mbs.SetObjectParameter
        changed = set()
        for key, values in state.items():
            objects, parameter = self._targets[key]
            for item, value in zip(objects, values):
                set_param(item, parameter, float(value))
            if key in self._layer_state:
                self._layer_state[key] = np.asarray(values, dtype=float).copy()
                layer = key.split("_")[0]
                # a mass moves its own spring's preload and every one below it; a stiffness its own
                changed.update(SET_LAYERS[SET_LAYERS.index(layer):] if key.endswith("_mass_kg") else (layer,))
        if changed:
            self._set_preload(changed)


def exudyn_version() -> str:
    """Version of the exudyn that builds and integrates the model."""
    return exu.config.Version()
