"""Ramps and random fields along x: raised-cosine steps and bumps, stationary Gaussian and
log-normal fields (circulant embedding). Dimensionless shapes; positions in m."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["smoothstep", "bump", "gaussian_field", "lognormal_field"]


def smoothstep(u):
    """Raised-cosine step: 0 for u <= 0, 1 for u >= 1, (1 - cos(pi u)) / 2 between (C1)."""
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * u))


def bump(x, start, end, taper):
    """0 outside [start, end], 1 on [start + taper, end - taper], raised-cosine tapers."""
    x = np.asarray(x, dtype=float)
    if taper <= 0.0:
        return ((x >= start) & (x <= end)).astype(float)
    return smoothstep((x - start) / taper) * smoothstep((end - x) / taper)


def _correlation(lag, corr_len, covariance):
    if covariance == "exponential":
        return np.exp(-np.abs(lag) / corr_len)
    return np.exp(-((lag / corr_len) ** 2))


def gaussian_field(n, dx_m, correlation_length_m, covariance, rng):
    """Zero-mean, unit-variance stationary Gaussian field on n points spaced dx_m.

    Circulant embedding: the correlation is embedded in a periodic sequence of length
    m >= 2 (n - 1) (and >= 10 correlation lengths), whose FFT gives the eigenvalues
    (small negative ones, possible for the Gaussian covariance, are clipped to 0).
    """
    if n == 1:
        return rng.standard_normal(1)
    half = max(n - 1, int(math.ceil(5.0 * correlation_length_m / dx_m)), 8)
    m = 1 << int(math.ceil(math.log2(2 * half)))
    k = np.arange(m)
    lag = np.minimum(k, m - k) * dx_m
    eig = np.fft.fft(_correlation(lag, correlation_length_m, covariance)).real
    eig = np.clip(eig, 0.0, None)
    z = rng.standard_normal(m) + 1j * rng.standard_normal(m)
    y = np.fft.fft(np.sqrt(eig / m) * z)
    return y.real[:n]


def lognormal_field(n, dx_m, cov, correlation_length_m, covariance, rng, mean_preserving=True):
    """Log-normal multiplicative field F with coefficient of variation ``cov``.

    ln F = mu + sigma g, sigma^2 = ln(1 + cov^2), mu = -sigma^2/2 (E[F] = 1) when
    ``mean_preserving`` else 0 (median 1). Returns (F, mu, sigma).
    """
    sigma = math.sqrt(math.log1p(cov**2))
    mu = -0.5 * sigma**2 if mean_preserving else 0.0
    g = gaussian_field(n, dx_m, correlation_length_m, covariance, rng)
    return np.exp(mu + sigma * g), mu, sigma
