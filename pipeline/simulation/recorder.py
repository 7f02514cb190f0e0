"""Output of a time integration: samples read from the solver state into fixed-size chunks.

SI units: time [s], axle acceleration [m/s^2], displacements [m] (up positive, from the
reference configuration), wheel/rail contact force [N] (compressive positive). No exudyn
sensors: the ``Recorder`` reads the ODE2 coordinates of the running ``CoachTrackModel``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

from pipeline.physics.topology import N_SETS

if TYPE_CHECKING:
    from pipeline.simulation.model import CoachTrackModel


@dataclass
class SimulationResult:
    """Output sampled every ``output_period_s``; arrays (n_samples,) or (n_samples, 4 axles/sets)."""

    t_s: np.ndarray
    axle_acceleration_ms2: np.ndarray
    axle_displacement_m: np.ndarray
    contact_force_n: np.ndarray  # compressive positive
    subgrade_displacement_m: np.ndarray


class Recorder:
    """Collects output samples from the solver state into chunks of ``chunk_samples``.

    Each full chunk goes to ``sink(chunk)`` (``False`` back stops the run) or, without a
    sink, is kept for ``finish`` to join.
    """

    FIELDS = ("acc", "disp", "sleeper", "vel", "sleeper_vel", "subgrade", "offset")

    def __init__(self, model: CoachTrackModel, chunk_samples: int, sink=None):
        index = model.coordinate_indices()
        self.data = model.mbs.systemData
        self.axles, self.sleepers, self.subgrades = (
            np.array([index[f"{body}{i}_z"] for i in range(1, N_SETS + 1)]) for body in ("axle", "sleeper", "subgrade"))
        self.k_contact = np.array([s.contact_stiffness_npm for s in model.sets])
        self.c_contact = np.array([s.contact_damping_nspm for s in model.sets])
        self.sink, self.size = sink, chunk_samples
        self.kept: list[SimulationResult] = []
        self._new_buffers()

    def _new_buffers(self) -> None:
        self.t = np.empty(self.size)
        self.buffers = {name: np.empty((self.size, N_SETS)) for name in self.FIELDS}
        self.n = 0

    def record(self, t: float, contact_offset_m: np.ndarray) -> bool:
        """Sample the current state at time ``t`` [s] with the contact offsets [m] in force."""
        q = np.asarray(self.data.GetODE2Coordinates())
        v = np.asarray(self.data.GetODE2Coordinates_t())
        j, b = self.n, self.buffers
        self.t[j] = t
        b["acc"][j] = np.asarray(self.data.GetODE2Coordinates_tt())[self.axles]
        b["disp"][j], b["sleeper"][j], b["subgrade"][j] = q[self.axles], q[self.sleepers], q[self.subgrades]
        b["vel"][j], b["sleeper_vel"][j] = v[self.axles], v[self.sleepers]
        b["offset"][j] = contact_offset_m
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
        """Flush the last samples; the whole result without a sink, else None."""
        self.flush()
        if self.sink is not None:
            return None
        return SimulationResult(*(np.concatenate([getattr(part, f.name) for part in self.kept])
                                  for f in fields(SimulationResult)))
