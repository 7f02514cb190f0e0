"""One drive-by: the coach at constant speed over a sampled track, integrated in exudyn.

The infrastructure sets travel with their axles (the paper's Simpack approach,
docs/model.md section 5): each set carries the track values at its axle's position
x_i(t) = x_c0 + v t + offset_i: layer stiffnesses (parameter updates), layer masses (mass
updates; the mass matrix is rebuilt each step) on the profile grid, and the vertical
irregularity as the offset of the wheel/rail contact spring, every step (``TrackFeed``).
The sleeper-level stiffness carries a small harmonic modulation with the sleeper spacing
period L_sl.

The run starts with the leading axle ``lead_in_m`` before x = 0 (transients from the
static start decay there) and ends when the trailing axle reaches the track end; each
axle's samples are kept while it is on the track, 0 <= x <= length. SI units throughout
(m, s, m/s, m/s^2, N), as the names' suffixes say.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.physics.parameters import Infrastructure, TrackSet, Vehicle
from pipeline.simulation.model import CoachTrackModel
from pipeline.simulation.solver import simulate
from pipeline.track.ground_truth import GROUND_TRUTH_COLUMNS, Track


class ContactLossError(RuntimeError):
    """The wheel/rail contact force went tensile: the linear contact model is invalid."""


@dataclass(frozen=True)
class DriveBySettings:
    """Time integration and sensor settings (SI)."""

    speed_ms: float
    length_m: float
    lead_in_m: float = 20.0
    step_s: float = 1e-3
    output_rate_hz: float = 1000.0
    sleeper_stiffness_modulation: float = 0.1  # relative amplitude of the k_sl harmonic
    accelerometer_noise_ms2: float = 0.0  # white noise std added to the measured acceleration


#: largest relative period error of the subgrade mode the time step may cause (free-decay test)
MAX_PERIOD_ERROR = 0.005


def period_error(frequency_hz: float, step_s: float) -> float:
    """Relative period elongation of the (generalized-alpha / Newmark) step at a frequency:
    (omega h)^2 / 12; checked against free-decay runs in ``tests/test_drive_by.py``."""
    return (2.0 * np.pi * frequency_hz * step_s) ** 2 / 12.0


def choose_step(max_frequency_hz: float, output_rate_hz: float, max_error: float = MAX_PERIOD_ERROR) -> float:
    """Largest step 1 / (n output_rate_hz), n = 1, 2, ..., whose period error at the run's
    highest subgrade frequency stays below ``max_error`` [s]."""
    n = 1
    while period_error(max_frequency_hz, 1.0 / (n * output_rate_hz)) > max_error:
        n += 1
    return 1.0 / (n * output_rate_hz)


def axle_schedule(vehicle: Vehicle, settings: DriveBySettings) -> tuple[float, float]:
    """Car-body centre start position [m] and duration [s] of the passage."""
    offsets = np.asarray(vehicle.axle_offsets_m())
    x_start = -settings.lead_in_m - offsets.max()
    x_end = settings.length_m - offsets.min()
    return x_start, (x_end - x_start) / settings.speed_ms


class TrackFeed:
    """Serves the solver the track state at step k for the four travelling sets.

    The contact offset (irregularity) changes every step and is sent every step. The layer
    stiffnesses and masses (linearly interpolated from the profile) are sent when they have
    moved by more than ``update_tolerance`` (relative) since last sent: the model sees them
    within 0.5 % and in small steps (larger jumps kick the model: spurious contact loss),
    and a homogeneous section costs no call at all. Everything is computed in
    vectorized chunks of steps, so memory does not grow with the track length. The
    sleeper-spacing modulation of k_sl runs inside exudyn
    (``CoachTrackModel.modulate_sleeper_stiffness``).
    """

    LAYERS = {"sleeper_stiffness_npm": "k_sl_npm", "ballast_stiffness_npm": "k_ba_npm",
              "subgrade_stiffness_npm": "k_su_npm", "sleeper_mass_kg": "m_sl_kg",
              "ballast_mass_kg": "m_ba_kg", "subgrade_mass_kg": "m_su_kg"}

    def __init__(self, track: Track, irregularity: tuple[np.ndarray, np.ndarray], x0_m: np.ndarray,
                 speed_ms: float, step_s: float, update_tolerance: float = 5e-3, chunk_steps: int = 8192):
        self.track, self.irregularity = track, irregularity
        self.x0_m, self.speed_ms, self.step_s = np.asarray(x0_m, float), speed_ms, step_s
        self.update_tolerance, self.chunk_steps = update_tolerance, chunk_steps
        self._last: dict[str, np.ndarray] = {}  # quantized layer values last sent
        self._prepare(0)

    def positions(self, steps) -> np.ndarray:
        """Axle positions [m] at the given step indices, shape (len(steps), 4)."""
        return self.x0_m[None, :] + self.speed_ms * self.step_s * np.asarray(steps, float)[:, None]

    def layer_values(self, x_m: np.ndarray) -> dict[str, np.ndarray]:
        """Layer stiffnesses and masses at positions ``x_m``, keyed as ``CoachTrackModel`` wants."""
        values = self.track.at(x_m, self.LAYERS.values())
        return {key: values[column] for key, column in self.LAYERS.items()}

    def _prepare(self, start: int) -> None:
        """Offsets and layer updates for steps start .. start + chunk_steps."""
        x = self.positions(np.arange(start, start + self.chunk_steps))
        self._offsets = np.interp(x, *self.irregularity)
        values = self.layer_values(x)
        # send a layer value when it has moved by more than update_tolerance (relative) since
        # it was last sent: small steps, no Python call while the track does not change
        levels = {key: np.floor(np.log(v) / np.log1p(self.update_tolerance)) for key, v in values.items()}
        changed = {key: np.any(lv != np.vstack([self._last.get(key, np.full((1, lv.shape[1]), np.nan)), lv[:-1]]), axis=1)
                   for key, lv in levels.items()}
        self._updates: dict[int, dict[str, np.ndarray]] = {}
        for step in np.flatnonzero(np.any(list(changed.values()), axis=0)):
            self._updates[int(step)] = {key: values[key][step] for key in values if changed[key][step]}
        self._last = {key: lv[-1:] for key, lv in levels.items()}
        self._chunk_start = start

    def __call__(self, k: int) -> dict[str, np.ndarray]:
        j = k - self._chunk_start
        if not 0 <= j < self.chunk_steps:
            self._prepare(k - k % self.chunk_steps)
            j = k - self._chunk_start
        state = {"contact_offset_m": self._offsets[j]}
        state.update(self._updates.get(j, {}))
        return state


def simulate_drive_by(
    vehicle: Vehicle,
    infra: Infrastructure,
    track: Track,
    irregularity: tuple[np.ndarray, np.ndarray],
    settings: DriveBySettings,
    rng: np.random.Generator,
    write=None,
) -> dict[str, np.ndarray] | None:
    """Integrate one passage into tidy signal columns (one row per axle x sample).

    ``irregularity`` is ``(x_m, z_m)`` on a fine grid covering the whole passage. With
    ``write``, the signals stream out in chunks, ``write(columns)``, as the solver produces
    them (memory independent of the track length) and nothing is returned; without, the
    whole table is returned. Raises ``ContactLossError`` if a contact force goes tensile on
    the track (the run stops there).
    """
    offsets = np.asarray(vehicle.axle_offsets_m())
    x_start, duration = axle_schedule(vehicle, settings)
    n_steps = int(np.ceil(duration / settings.step_s))
    feed = TrackFeed(track, irregularity, x_start + offsets, settings.speed_ms, settings.step_s)
    first = {key: v[0] for key, v in feed.layer_values(feed.positions([0])).items()}
    start_sets = [TrackSet(**{key: float(v[i]) for key, v in first.items()}, layer_damping_nspm=infra.layer_damping_nspm,
                           contact_stiffness_npm=infra.contact_stiffness_npm,
                           contact_damping_nspm=infra.contact_damping_nspm) for i in range(offsets.size)]
    model = CoachTrackModel(vehicle, start_sets)
    model.modulate_sleeper_stiffness(settings.sleeper_stiffness_modulation, infra.sleeper_spacing_m,
                                     x_start + offsets, settings.speed_ms)
    kept: list[dict[str, np.ndarray]] = []
    loss: list[str] = []

    def sink(chunk) -> bool:
        x = x_start + settings.speed_ms * chunk.t_s[:, None] + offsets[None, :]
        on_track = (x >= 0.0) & (x <= settings.length_m)
        tensile = on_track & (chunk.contact_force_n < 0.0)
        if tensile.any():
            j, i = np.argwhere(tensile)[0]
            loss.append(f"tensile wheel/rail contact force on axle {i + 1} at x = {x[j, i]:.2f} m "
                        f"(t = {chunk.t_s[j]:.3f} s, {chunk.contact_force_n[j, i]:.0f} N): "
                        "the wheel would lift off; reduce speed or irregularity")
            return False
        columns = _tidy(chunk, x, on_track, settings.accelerometer_noise_ms2, rng)
        columns.update(track.at(columns["x_m"], GROUND_TRUTH_COLUMNS))
        if columns["t_s"].size:
            (write or kept.append)(columns)
        return True

    simulate(model, end_time_s=n_steps * settings.step_s, step_s=settings.step_s,
             output_period_s=1.0 / settings.output_rate_hz, update=feed, update_masses=True, sink=sink)
    if loss:
        raise ContactLossError(loss[0])
    if write is None:
        return {k: np.concatenate([c[k] for c in kept]) for k in kept[0]}
    return None


def _tidy(chunk, x: np.ndarray, on_track: np.ndarray, noise_ms2: float, rng: np.random.Generator) -> dict:
    """Sensor chunk -> tidy rows (axle-major) of the samples on the track, noise added."""
    acc = chunk.axle_acceleration_ms2
    if noise_ms2 > 0:
        acc = acc + rng.normal(0.0, noise_ms2, size=acc.shape)
    rows = [np.flatnonzero(on_track[:, i]) for i in range(x.shape[1])]
    return {
        "axle": np.concatenate([np.full(r.size, i + 1, dtype=np.int16) for i, r in enumerate(rows)]),
        "t_s": np.concatenate([chunk.t_s[r] for r in rows]),
        "x_m": np.concatenate([x[r, i] for i, r in enumerate(rows)]),
        "acc_ms2": np.concatenate([acc[r, i] for i, r in enumerate(rows)]),
        "contact_force_n": np.concatenate([chunk.contact_force_n[r, i] for i, r in enumerate(rows)]),
    }
