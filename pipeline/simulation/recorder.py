"""Output of a time integration: samples read from the solver state into fixed-size chunks.

SI units: time [s], vertical accelerations [m/s^2], displacements [m] (up positive, from the
reference configuration, which holds the static contact approach and the infrastructure's
self-weight), wheel/rail contact force [N] (compressive positive, 0 while the wheel is in
the air). No exudyn sensors: the ``Recorder`` reads the ODE2 coordinates of the running
``CoachTrackModel``.

Vertical acceleration channels, one column per axle i (a point at x forward of a body
centre moves by z + x * pitch):

- ``axle_acceleration_ms2``: the axle (wheelset, axle box);
- ``bogie_acceleration_ms2``: the bogie frame above axle i (at the axle's x on the frame);
- ``bogie_centre_acceleration_ms2``: the centre of axle i's bogie (the same for both axles
  of a bogie);
- ``car_body_acceleration_ms2``: the car body above axle i's bogie centre (the same for both
  axles of a bogie).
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
    contact_force_n: np.ndarray  # compressive positive, 0 in the air
    subgrade_displacement_m: np.ndarray
    bogie_acceleration_ms2: np.ndarray
    bogie_centre_acceleration_ms2: np.ndarray
    car_body_acceleration_ms2: np.ndarray

    def take(self, rows) -> "SimulationResult":
        """The samples at ``rows`` (an index array or a slice)."""
        return SimulationResult(*(getattr(self, f.name)[rows] for f in fields(self)))

    @staticmethod
    def join(parts: list["SimulationResult"]) -> "SimulationResult":
        return SimulationResult(*(np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(SimulationResult)))

    def __len__(self) -> int:
        return int(self.t_s.size)


class Recorder:
    """Collects output samples from the solver state into chunks of ``chunk_samples``.

    Each full chunk goes to ``sink(chunk)`` (``False`` back stops the run) or, without a
    sink, is kept for ``finish`` to join.
    """

    def __init__(self, model: CoachTrackModel, chunk_samples: int, sink=None):
        index = model.coordinate_indices()
        self.data = model.mbs.systemData
        self.axles, self.sleepers, self.subgrades = (
            np.array([index[f"{body}{i}_z"] for i in range(1, N_SETS + 1)]) for body in ("axle", "sleeper", "subgrade"))
        # sprung channels per axle: z + x * pitch of its bogie, of the car body over its bogie
        v = model.vehicle
        lc, lw = v.bogie_centre_distance_m / 2, v.wheelbase_m / 2
        bogie = [1, 1, 2, 2]
        self.bogie_z = np.array([index[f"bogie{j}_z"] for j in bogie])
        self.bogie_pitch = np.array([index[f"bogie{j}_pitch"] for j in bogie])
        self.bogie_lever = np.array([lw, -lw, lw, -lw])
        self.car_z, self.car_pitch = index["car_body_z"], index["car_body_pitch"]
        self.car_lever = np.array([lc, lc, -lc, -lc])
        self.c_hertz = model.hertz_constant_npm15
        self.approach = model.static_approach_m
        self.c_contact = model.contact_damping_nspm
        self.n_coordinates = model.mbs.systemData.ODE2Size()
        self.sink, self.size = sink, chunk_samples
        self.kept: list[SimulationResult] = []
        self._new_buffers()

    def _new_buffers(self) -> None:
        # raw solver state per sample; the channels are formed per chunk (vectorized)
        self.t = np.empty(self.size)
        self.q, self.v, self.a = (np.empty((self.size, self.n_coordinates)) for _ in range(3))
        self.offset = np.empty((self.size, N_SETS))
        self.n = 0

    def record(self, t: float, contact_offset_m: np.ndarray) -> bool:
        """Sample the current state at time ``t`` [s] with the contact offsets [m] in force."""
        j, data = self.n, self.data
        self.t[j] = t
        self.q[j] = data.GetODE2Coordinates()
        self.v[j] = data.GetODE2Coordinates_t()
        self.a[j] = data.GetODE2Coordinates_tt()
        self.offset[j] = contact_offset_m
        self.n += 1
        return self.flush() if self.n == self.size else True

    def flush(self) -> bool:
        if self.n == 0:
            return True
        n = self.n
        q, v, a = self.q[:n], self.v[:n], self.a[:n]
        disp = q[:, self.axles]
        force = contact_force_n(self.c_hertz, self.approach, self.c_contact, disp - q[:, self.sleepers],
                                self.offset[:n], v[:, self.axles] - v[:, self.sleepers])
        centre = a[:, self.bogie_z]
        chunk = SimulationResult(self.t[:n].copy(), a[:, self.axles], disp, force, q[:, self.subgrades],
                                 centre + self.bogie_lever * a[:, self.bogie_pitch], centre,
                                 a[:, [self.car_z]] + self.car_lever * a[:, [self.car_pitch]])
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
        return SimulationResult.join(self.kept)


def contact_force_n(hertz_constant, static_approach_m, damping_nspm, relative_displacement_m, offset_m,
                    relative_velocity_ms):
    """Hertz contact force [N], compressive positive (the law of ``CoachTrackModel``):
    C_H delta^1.5 + c d(delta)/dt for delta = delta_0 + r - (z_axle - z_sleeper) > 0, never
    tensile, 0 in the air."""
    delta = static_approach_m + offset_m - relative_displacement_m
    force = hertz_constant * np.maximum(delta, 0.0) ** 1.5 - damping_nspm * relative_velocity_ms
    return np.where(delta > 0.0, np.maximum(force, 0.0), 0.0)
