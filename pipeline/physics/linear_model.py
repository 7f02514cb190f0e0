"""The coach-and-track model's M [kg, kg m^2], C [N s/m] and K [N/m] matrices, assembled by hand.

This is the same vertical-plane model that ``pipeline.simulation.model`` builds in exudyn
(docs/model.md section 2), written out as linear algebra without exudyn, over the 22
coordinates of ``topology`` in their order (car body and two bogies in bounce and pitch,
four axles, and four sets of sleeper, ballast and subgrade in bounce). It serves two jobs:
the independent reference that exudyn's eigenfrequencies are tested against, and a fast
batched eigen-solve for ground truth along a track profile (thousands of points).

Pitch convention: a point at x (forward, from the body centre) moves by z + x * pitch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.physics.parameters import TrackSet, Vehicle
from pipeline.physics.topology import DOF, N_DOF, N_SETS, SET_LAYERS


def _pattern(pairs: dict[str, float]) -> np.ndarray:
    """Unit-stiffness matrix a a^T of a spring whose elongation is sum(coef * q[name])."""
    a = np.zeros(N_DOF)
    for name, coef in pairs.items():
        a[DOF[name]] += coef
    return np.outer(a, a)


def _vehicle_springs(vehicle: Vehicle) -> list[tuple[float, float, np.ndarray]]:
    """(stiffness, damping, pattern) for the 2 secondary and 4 primary suspensions."""
    lc, lw = vehicle.bogie_centre_distance_m / 2, vehicle.wheelbase_m / 2
    springs = []
    for j, xb in ((1, lc), (2, -lc)):
        pattern = _pattern({f"bogie{j}_z": 1.0, "car_body_z": -1.0, "car_body_pitch": -xb})
        springs.append((vehicle.secondary_stiffness_npm, vehicle.secondary_damping_nspm, pattern))
    for i, (j, xa) in enumerate(((1, lw), (1, -lw), (2, lw), (2, -lw)), start=1):
        pattern = _pattern({f"axle{i}_z": 1.0, f"bogie{j}_z": -1.0, f"bogie{j}_pitch": -xa})
        springs.append((vehicle.primary_stiffness_npm, vehicle.primary_damping_nspm, pattern))
    return springs


# per-set unit patterns, shape (N_SETS, N_DOF, N_DOF)
_CONTACT = np.stack([_pattern({f"axle{i}_z": 1.0, f"sleeper{i}_z": -1.0}) for i in range(1, 5)])
_SLEEPER = np.stack([_pattern({f"sleeper{i}_z": 1.0, f"ballast{i}_z": -1.0}) for i in range(1, 5)])
_BALLAST = np.stack([_pattern({f"ballast{i}_z": 1.0, f"subgrade{i}_z": -1.0}) for i in range(1, 5)])
_SUBGRADE = np.stack([_pattern({f"subgrade{i}_z": 1.0}) for i in range(1, 5)])
_MASS_INDEX = {
    layer: np.array([DOF[f"{layer}{i}_z"] for i in range(1, 5)]) for layer in SET_LAYERS
}


@dataclass(frozen=True)
class LinearSystem:
    """M q'' + C q' + K q = f, arrays of shape (..., 22, 22)."""

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray


def _per_set(value) -> np.ndarray:
    """Broadcast a set parameter to shape (n, 4): scalar, (n,) (all sets alike) or (n, 4)."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim <= 1:
        return np.repeat(np.atleast_1d(arr)[:, None], N_SETS, axis=1)
    return arr


def assemble(vehicle: Vehicle, sets: TrackSet | dict) -> LinearSystem:
    """Assemble M, C, K for one or many track states.

    ``sets`` is one ``TrackSet`` (all four sets equal) or a dict with the ``TrackSet`` field
    names whose values are scalars, arrays of shape (n,) (the same for all four sets at
    each of n points) or (n, 4) (one value per set). Returns matrices of shape (n, 22, 22); n = 1 for scalars.
    """
    p = sets.__dict__ if isinstance(sets, TrackSet) else sets
    k_h, k_sl, k_ba, k_su = (
        _per_set(p[k])
        for k in ("contact_stiffness_npm", "sleeper_stiffness_npm", "ballast_stiffness_npm", "subgrade_stiffness_npm")
    )
    c_h, c_l = _per_set(p["contact_damping_nspm"]), _per_set(p["layer_damping_nspm"])
    n = max(a.shape[0] for a in (k_h, k_sl, k_ba, k_su, c_h, c_l))

    stiffness = np.zeros((n, N_DOF, N_DOF))
    damping = np.zeros((n, N_DOF, N_DOF))
    for k, c, pattern in _vehicle_springs(vehicle):
        stiffness += k * pattern
        damping += c * pattern
    stiffness += np.einsum("ns,sij->nij", np.broadcast_to(k_h, (n, 4)), _CONTACT)
    stiffness += np.einsum("ns,sij->nij", np.broadcast_to(k_sl, (n, 4)), _SLEEPER)
    stiffness += np.einsum("ns,sij->nij", np.broadcast_to(k_ba, (n, 4)), _BALLAST)
    stiffness += np.einsum("ns,sij->nij", np.broadcast_to(k_su, (n, 4)), _SUBGRADE)
    damping += np.einsum("ns,sij->nij", np.broadcast_to(c_h, (n, 4)), _CONTACT)
    for pattern in (_SLEEPER, _BALLAST, _SUBGRADE):
        damping += np.einsum("ns,sij->nij", np.broadcast_to(c_l, (n, 4)), pattern)

    diag = np.zeros((n, N_DOF))
    diag[:, DOF["car_body_z"]] = vehicle.car_body_mass_kg
    diag[:, DOF["car_body_pitch"]] = vehicle.car_body_pitch_inertia_kgm2
    for j in (1, 2):
        diag[:, DOF[f"bogie{j}_z"]] = vehicle.bogie_mass_kg
        diag[:, DOF[f"bogie{j}_pitch"]] = vehicle.bogie_pitch_inertia_kgm2
    for i in range(1, 5):
        diag[:, DOF[f"axle{i}_z"]] = vehicle.axle_mass_kg
    for layer in SET_LAYERS:
        diag[:, _MASS_INDEX[layer]] = _per_set(p[f"{layer}_mass_kg"])
    mass = np.zeros((n, N_DOF, N_DOF))
    idx = np.arange(N_DOF)
    mass[:, idx, idx] = diag
    return LinearSystem(mass=mass, damping=damping, stiffness=stiffness)


def undamped_modes(system: LinearSystem) -> tuple[np.ndarray, np.ndarray]:
    """Eigenfrequencies [Hz] (n, 22) ascending and mass-normalized mode shapes (n, 22, 22).

    M is diagonal here, so K phi = w^2 M phi becomes a symmetric standard problem
    (M^-1/2 K M^-1/2) solved batched with numpy's eigh.
    """
    m_diag = np.diagonal(system.mass, axis1=1, axis2=2)
    inv_sqrt = 1.0 / np.sqrt(m_diag)
    a = system.stiffness * inv_sqrt[:, :, None] * inv_sqrt[:, None, :]
    omega2, psi = np.linalg.eigh(a)
    shapes = psi * inv_sqrt[:, :, None]
    return np.sqrt(np.clip(omega2, 0.0, None)) / (2.0 * np.pi), shapes
