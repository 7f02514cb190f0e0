"""Irregularity spectra against literal reference values typed in here (not the module's
constants): FRA classes 1-6, the German ORE B176 levels and the ISO 3095:2013 rail
roughness limit. Conventions (docs/model.md section 6): Omega = 2 pi / lambda in rad/m,
every PSD one-sided in m^2/(rad/m)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.config.typed import build
from pipeline.track.irregularity import IrregularitySpec, fra_psd, german_psd, iso3095_roughness_psd, psd

OMEGAS_RADPM = np.array([0.05, 0.8, 6.0])  # a long wave (126 m), the corner, a short wave (1 m)

# FRA (US Federal Railroad Administration) track classes 1-6, vertical profile, the table
# in common use in railway-dynamics work; source here: docs/model.md section 6 and the
# project brief: A_v [cm^2 rad/m], k = 0.25, Omega_c = 0.8245 rad/m,
# S = k A_v Omega_c^2 / (Omega^2 (Omega^2 + Omega_c^2)) [cm^2/(rad/m)], 1 cm^2 = 1e-4 m^2.
FRA_AV = {1: 1.2107, 2: 1.0181, 3: 0.6816, 4: 0.5376, 5: 0.2095, 6: 0.0339}


@pytest.mark.parametrize("fra_class", [1, 2, 3, 4, 5, 6])
def test_fra_psd_matches_the_literal_formula(fra_class):
    a_v, k, omega_c = FRA_AV[fra_class], 0.25, 0.8245
    w = OMEGAS_RADPM
    expected_m2 = k * a_v * omega_c**2 / (w**2 * (w**2 + omega_c**2)) * 1e-4
    # closed form, so rtol 1e-12 (round-off only)
    np.testing.assert_allclose(fra_psd(w, fra_class), expected_m2, rtol=1e-12)


def test_fra_hand_value_at_one_rad_per_m():
    # class 4 at Omega = 1 rad/m by hand: 0.25 * 0.5376 * 0.67980 / (1 * 1.67980)
    # = 0.054390 cm^2/(rad/m) = 5.4390e-6 m^2/(rad/m); 5 significant digits
    assert fra_psd(1.0, 4) == pytest.approx(5.4390e-6, rel=1e-4)


# German (ORE B176) vertical level spectrum, low and high disturbance (source: docs/model.md
# section 6 and the project brief): A_v [m rad], Omega_c = 0.8246 rad/m, Omega_r = 0.0206 rad/m,
# S = A_v Omega_c^2 / ((Omega^2 + Omega_r^2)(Omega^2 + Omega_c^2)) [m^2/(rad/m)].
GERMAN_AV = {"low": 4.032e-7, "high": 1.080e-6}


@pytest.mark.parametrize("level", ["low", "high"])
def test_german_psd_matches_the_literal_formula(level):
    a_v, omega_c, omega_r = GERMAN_AV[level], 0.8246, 0.0206
    w = OMEGAS_RADPM
    expected = a_v * omega_c**2 / ((w**2 + omega_r**2) * (w**2 + omega_c**2))
    np.testing.assert_allclose(german_psd(w, a_v), expected, rtol=1e-12)


def test_german_hand_value_at_one_rad_per_m():
    # low disturbance at Omega = 1 rad/m by hand: 4.032e-7 * 0.67996 / (1.000424 * 1.67996)
    # = 1.6312e-7 m^2/(rad/m); 5 significant digits
    assert german_psd(1.0, 4.032e-7) == pytest.approx(1.6312e-7, rel=1e-4)


def spec(spectrum, fra_class=None, roughness=False):
    return build(IrregularitySpec, {"spectrum": spectrum, "fra_class": fra_class, "wavelength_min_m": 0.2,
                                    "wavelength_max_m": 150.0, "dx_m": 0.025,
                                    "roughness": {"enabled": roughness}}, "irregularity")


@pytest.mark.parametrize("spectrum, fra_class", [("german_low", None), ("german_high", None)]
                         + [("fra", c) for c in range(1, 7)])
def test_configured_spectra_use_the_literal_constants(spectrum, fra_class):
    # what a dataset run synthesizes from (irregularity=german_low / german_high / fra):
    # the literal formulas above with the literal A_v of the chosen level or class, rtol 1e-12;
    # inside the band [2 pi / 150 m, 2 pi / 0.2 m] all three Omegas are
    w = OMEGAS_RADPM
    if spectrum == "fra":
        expected = 0.25 * FRA_AV[fra_class] * 0.8245**2 / (w**2 * (w**2 + 0.8245**2)) * 1e-4
    else:
        a_v = GERMAN_AV[spectrum.removeprefix("german_")]
        expected = a_v * 0.8246**2 / ((w**2 + 0.0206**2) * (w**2 + 0.8246**2))
    np.testing.assert_allclose(psd(spec(spectrum, fra_class), w), expected, rtol=1e-12)
    # rail roughness adds as an independent process (6 rad/m = 1.05 m: outside ISO's band)
    w_short = 2 * np.pi / 0.3
    with_roughness = psd(spec(spectrum, fra_class, roughness=True), w_short)
    assert with_roughness == pytest.approx(psd(spec(spectrum, fra_class), w_short)
                                           + iso3095_roughness_psd(w_short), rel=1e-12)


# ISO 3095:2013 rail roughness limit for the reference test track: one-third-octave band
# levels [dB re 1 um] by centre wavelength [m], 0.4 m ... 3.15 mm, 22 bands (source: the
# standard's limit spectrum as tabulated in the project brief; typed here, not imported).
ISO3095_LEVELS_DB = [
    (0.4, 17.1), (0.315, 15.0), (0.25, 13.0), (0.2, 11.0), (0.16, 9.0), (0.125, 7.0), (0.1, 4.9),
    (0.08, 2.9), (0.063, 0.9), (0.05, -1.1), (0.04, -3.2), (0.0315, -5.0), (0.025, -5.6), (0.02, -6.2),
    (0.016, -6.8), (0.0125, -7.4), (0.01, -8.0), (0.008, -8.6), (0.0063, -9.2), (0.005, -9.8),
    (0.004, -10.4), (0.00315, -11.0),
]


def band_level_db(omega_centre, offset_db=0.0):
    """10 log10 of the PSD's integral over the third-octave band (edges Omega_c 2^-+1/6),
    re (1 um)^2; trapezoid on 4001 log-spaced points (the PSD is smooth in log-log)."""
    w = np.geomspace(omega_centre * 2 ** (-1 / 6), omega_centre * 2 ** (1 / 6), 4001)
    mean_square = np.trapezoid(iso3095_roughness_psd(w, offset_db), w)
    return 10 * np.log10(mean_square / 1e-12)


@pytest.mark.parametrize("wavelength_m, level_db", ISO3095_LEVELS_DB, ids=[f"{w:g}m" for w, _ in ISO3095_LEVELS_DB])
def test_iso3095_band_levels_reproduced_within_0_2_db(wavelength_m, level_db):
    # the PSD interpolates log S linearly in log Omega between band centres, so each band
    # integral comes back to within 0.2 dB of its tabulated level (docs: ~0.15 dB)
    assert band_level_db(2 * np.pi / wavelength_m) == pytest.approx(level_db, abs=0.2)


def test_iso3095_offset_and_support():
    # offset_db shifts every band by exactly that (0.01 dB), ...
    assert band_level_db(2 * np.pi / 0.1, offset_db=10.0) == pytest.approx(4.9 + 10.0, abs=0.2)
    assert band_level_db(2 * np.pi / 0.1, 10.0) - band_level_db(2 * np.pi / 0.1) == pytest.approx(10.0, abs=0.01)
    # ... and the spectrum is zero outside the outer band edges 0.4 m * 2^(1/6) = 0.449 m and
    # 3.15 mm / 2^(1/6) = 2.81 mm (and positive just inside them)
    assert iso3095_roughness_psd(2 * np.pi / 0.46) == 0.0
    assert iso3095_roughness_psd(2 * np.pi / 0.0027) == 0.0
    assert iso3095_roughness_psd(2 * np.pi / 0.44) > 0.0
    assert iso3095_roughness_psd(2 * np.pi / 0.0029) > 0.0
