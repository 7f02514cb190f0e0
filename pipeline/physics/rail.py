"""Load spreading by the rail: beam on elastic foundation (BOEF), characteristic length, kernel.

A wheel does not see the support of the one sleeper under it: the rail (bending stiffness
E I per rail) spreads its load over several sleepers. On a Winkler foundation of modulus k
(N/m per m of rail) the static deflection under a point load is

    w(u) = w0 phi(u),  phi(u) = exp(-|u|/L) (cos(u/L) + sin(|u|/L)),  L = (4 E I / k)^(1/4),

with ``L`` the characteristic length (about 0.65 m for a UIC60 rail on the nominal track,
so the load reaches 2-3 sleepers either side). Where the support changes locally by a
factor f(x'), the support the wheel at x sees changes, to first order in the change (a
Rayleigh quotient with the uniform-track shape phi), by the average of f weighted with
phi(x' - x)^2: the kernel ``K(u) = phi(u)^2 / (1.5 L)`` (its integral is 1). The profile
sampler (``pipeline.track.profiles``) spreads hanging-sleeper and fouled-ballast defects
with it (docs/model.md section 6). SI units: m, N/m, N m^2.
"""

from __future__ import annotations

import numpy as np

__all__ = ["support_modulus_npm2", "characteristic_length_m", "spreading_kernel", "spread"]


def support_modulus_npm2(infra) -> float:
    """Winkler modulus k of one rail [N/m^2]: the support of one rail seat (the nominal set's
    sleeper, ballast and subgrade springs in series, shared by the two rails) per sleeper spacing."""
    set_support = 1.0 / (1.0 / infra.sleeper_stiffness_per_set_npm + 1.0 / infra.ballast_stiffness_per_set_npm
                         + 1.0 / infra.subgrade_stiffness_npm)
    return set_support / 2.0 / infra.sleeper_spacing_m


def characteristic_length_m(infra) -> float:
    """L = (4 E I / k)^(1/4) of the nominal track [m] (E I: ``infra.rail_bending_stiffness_nm2``)."""
    return float((4.0 * infra.rail_bending_stiffness_nm2 / support_modulus_npm2(infra)) ** 0.25)


def spreading_kernel(u_m, length_m: float) -> np.ndarray:
    """K(u) = phi(u)^2 / (1.5 L) [1/m]: unit integral, the weight of the support at distance u."""
    s = np.abs(np.asarray(u_m, dtype=float)) / length_m
    return (np.exp(-s) * (np.cos(s) + np.sin(s))) ** 2 / (1.5 * length_m)


def spread(weight, x_m: np.ndarray, length_m: float, extent: float = 6.0, points_per_length: int = 40) -> np.ndarray:
    """The convolution of ``weight(x)`` (a function of position, evaluated on a fine grid) with
    the kernel, at the positions ``x_m``: what a wheel at x sees of a local support change.

    The fine grid has ``points_per_length`` points per L and the kernel is cut at
    ``extent`` L (where phi^2 has dropped below 1e-5). ``length_m`` <= 0 returns ``weight(x_m)``.
    """
    x = np.asarray(x_m, dtype=float)
    if not length_m or length_m <= 0:
        return np.asarray(weight(x), dtype=float)
    dx = length_m / points_per_length
    half = int(np.ceil(extent * points_per_length))
    kernel = spreading_kernel(np.arange(-half, half + 1) * dx, length_m) * dx
    kernel /= kernel.sum()
    fine = x.min() - half * dx + dx * np.arange(int(np.ceil((x.max() - x.min()) / dx)) + 2 * half + 1)
    smooth = np.convolve(np.asarray(weight(fine), dtype=float), kernel, mode="same")
    return np.interp(x, fine, smooth)
