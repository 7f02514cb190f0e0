"""Tests for pipeline.profiles: track-support profiles along the track (the config checks:
tests/test_profile_checks.py)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from pipeline.config.typed import build
from pipeline.track.profile_spec import ProfileSpec
from pipeline.track.profiles import gaussian_field, sample_profile
from profile_helpers import (CONF_DIR, NU, SOIL, YAMLS, assert_valid, base_cfg, check_profile, draw_profile, f1_of,
                             profile_option, rng)


# --- configs in conf/profile ------------------------------------------------------------

def test_every_kind_has_a_config():
    names = {f.stem for f in YAMLS}
    assert {"homogeneous", "piecewise", "soft_spots", "random_field", "transition"} <= names


@pytest.mark.parametrize("path", YAMLS, ids=lambda p: p.stem)
def test_yaml_configs_sample(path):
    cfg = profile_option(path)
    check_profile(cfg, length_m=1000.0)
    for seed in range(3):
        p = draw_profile(cfg, 1000.0, 0.25, rng(seed), poisson_ratio=NU)
        assert_valid(p, 1000.0, 0.25)
        f1 = p.f1_hz()
        assert np.allclose(f1, f1_of(p))
        # outside stiff structures the local f1 stays in the configured limits
        lo, hi = cfg.f1_limits_hz.min, cfg.f1_limits_hz.max
        if "structure_start_m" in p.scalars:
            s = p.scalars
            a0 = s["structure_start_m"] - s["structure_approach_length_m"]
            a1 = s["structure_start_m"] + s["structure_length_m"] + s["structure_approach_length_m"]
            free = (p.x_m < a0) | (p.x_m > a1)
        else:
            free = np.ones_like(p.x_m, dtype=bool)
        assert np.all(f1[free] >= lo * (1 - 1e-9)) and np.all(f1[free] <= hi * (1 + 1e-9))


@pytest.mark.parametrize("path", YAMLS, ids=lambda p: p.stem)
def test_yaml_same_seed_identical(path):
    cfg = profile_option(path)
    a = draw_profile(cfg, 600.0, 0.5, rng(7))
    b = draw_profile(cfg, 600.0, 0.5, rng(7))
    c = draw_profile(cfg, 600.0, 0.5, rng(8))
    for name in ("x_m", "e_su_pa", "h_su_m", "rho_su_kgm3", "k_ba_factor", "k_sl_factor"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.scalars.keys() == b.scalars.keys()
    assert all(a.scalars[k] == b.scalars[k] or (math.isnan(a.scalars[k]) and math.isnan(b.scalars[k]))
               for k in a.scalars)
    assert not np.array_equal(a.e_su_pa, c.e_su_pa)


def test_default_soil_band_keeps_f1_sane():
    cfg = profile_option(CONF_DIR / "homogeneous.yaml")
    f1 = [draw_profile(cfg, 50.0, 0.5, rng(s)).scalars["base_f1_hz"] for s in range(200)]
    assert min(f1) >= cfg.f1_band_hz.min and max(f1) <= cfg.f1_band_hz.max
    assert 12.0 <= min(f1) and max(f1) <= 70.0


# --- homogeneous ------------------------------------------------------------------------

def test_homogeneous_constant_and_in_range():
    cfg = base_cfg()
    for seed in range(20):
        p = draw_profile(cfg, 300.0, 0.5, rng(seed))
        assert_valid(p, 300.0, 0.5)
        for name, key in (("e_su_pa", "e_su_pa"), ("h_su_m", "h_su_m"), ("rho_su_kgm3", "rho_su_kgm3")):
            arr = getattr(p, name)
            assert np.all(arr == arr[0])
            assert SOIL[key]["min"] <= arr[0] <= SOIL[key]["max"]
            assert p.scalars[f"base_{name}"] == arr[0]
        assert np.all(p.k_ba_factor == 1.0) and np.all(p.k_sl_factor == 1.0)


def test_soil_given_as_p_wave_velocity():
    cfg = base_cfg()
    cfg["soil"]["measure"] = "c_p_ms"
    cfg["soil"]["c_p_ms"] = {"min": 300.0, "max": 420.0}
    for seed in range(10):
        p = draw_profile(cfg, 100.0, 0.5, rng(seed), poisson_ratio=0.35)
        c_p = p.c_p_ms()
        assert np.allclose(c_p, c_p[0]) and 300.0 <= c_p[0] <= 420.0
        assert c_p[0] == pytest.approx(p.scalars["base_c_p_ms"], rel=1e-12)
        assert p.scalars["poisson_ratio"] == 0.35


def test_loguniform_and_fixed_values():
    cfg = base_cfg()
    cfg["soil"]["e_su_pa"] = {"min": 1e8, "max": 2e8, "dist": "loguniform"}
    cfg["soil"]["h_su_m"] = 3.0
    p = draw_profile(cfg, 10.0, 0.5, rng(1))
    assert np.all(p.h_su_m == 3.0) and 1e8 <= p.e_su_pa[0] <= 2e8


def test_at_interpolates():
    p = draw_profile(base_cfg("soft_spots", soft_spots={"count": 1, "length_m": 10.0, "depth": 0.5}),
                       100.0, 0.5, rng(3))
    q = p.at([0.0, 10.25, 100.0])
    assert q["e_su_pa"][1] == pytest.approx(0.5 * (p.e_su_pa[20] + p.e_su_pa[21]))
    assert set(q) == {"e_su_pa", "h_su_m", "rho_su_kgm3", "k_ba_factor", "k_sl_factor"}


# --- piecewise --------------------------------------------------------------------------

def test_piecewise_smooth_transitions():
    t_min, dx = 10.0, 0.25
    cfg = base_cfg("piecewise", piecewise={"n_sections": {"min": 3, "max": 5},
                                           "min_section_length_m": 60.0,
                                           "transition_length_m": {"min": t_min, "max": 30.0}})
    cfg["soil"]["e_su_pa"] = {"min": 6e7, "max": 3e8}
    for seed in range(10):
        p = draw_profile(cfg, 600.0, dx, rng(seed))
        assert_valid(p, 600.0, dx)
        n = int(p.scalars["n_sections"])
        assert 3 <= n <= 5
        e_sec = np.array([p.scalars[f"section_{i + 1}_e_su_pa"] for i in range(n)])
        h_sec = np.array([p.scalars[f"section_{i + 1}_h_su_m"] for i in range(n)])
        # plateau values are the section values; the ends sit in the first / last section
        assert p.e_su_pa[0] == pytest.approx(e_sec[0]) and p.e_su_pa[-1] == pytest.approx(e_sec[-1])
        assert p.h_su_m[0] == pytest.approx(h_sec[0])
        # raised-cosine ramp over >= t_min: slope <= pi/2 * jump / T
        bound = math.pi / 2 * dx / t_min * 1.001
        dlog = np.abs(np.diff(np.log(p.e_su_pa)))
        assert dlog.max() <= bound * np.abs(np.diff(np.log(e_sec))).max() + 1e-12
        assert np.abs(np.diff(p.h_su_m)).max() <= bound * np.abs(np.diff(h_sec)).max() + 1e-12
        assert np.all(np.isnan([p.scalars[f"section_{i + 1}_e_su_pa"] for i in range(n, 5)]))


# --- soft spots -------------------------------------------------------------------------

def test_soft_spot_reduces_e_by_depth():
    dx = 0.1
    cfg = base_cfg("soft_spots", soft_spots={"count": 1, "length_m": {"min": 3.0, "max": 30.0},
                                             "depth": {"min": 0.1, "max": 0.9}})
    for seed in range(10):
        p = draw_profile(cfg, 200.0, dx, rng(seed))
        s = p.scalars
        e0, d, c, L = s["base_e_su_pa"], s["soft_spot_1_depth"], s["soft_spot_1_x_m"], s["soft_spot_1_length_m"]
        assert s["n_soft_spots"] == 1.0 and s["soft_spot_depth"] == d
        ratio = p.e_su_pa / e0
        assert ratio.min() == pytest.approx(1.0 - d, abs=d * (math.pi * dx / L) ** 2)
        assert abs(p.x_m[np.argmin(ratio)] - c) <= dx
        outside = np.abs(p.x_m - c) >= 0.5 * L
        assert np.all(ratio[outside] == 1.0)
        assert np.all(ratio <= 1.0)


def test_soft_spot_plateau_is_flat_at_full_depth():
    cfg = base_cfg("soft_spots", soft_spots={"count": 1, "length_m": 20.0, "depth": 0.4,
                                             "plateau_fraction": 0.5})
    p = draw_profile(cfg, 100.0, 0.25, rng(2))
    ratio = p.e_su_pa / p.scalars["base_e_su_pa"]
    assert np.sum(np.isclose(ratio, 0.6)) >= 10.0 / 0.25 - 1


def test_f1_limits_clip_deep_soft_spots():
    cfg = base_cfg("soft_spots", soft_spots={"count": 3, "length_m": 20.0, "depth": 0.95})
    cfg["f1_limits_hz"] = {"min": 12.0, "max": 70.0}
    p = draw_profile(cfg, 300.0, 0.5, rng(4))
    assert f1_of(p).min() == pytest.approx(12.0)
    assert p.scalars["f1_clipped_fraction"] > 0.0


# --- random field -----------------------------------------------------------------------

def _corr_length(y, dx):
    y = y - y.mean()
    n = y.size
    f = np.fft.rfft(y, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n] / (y.var() * np.arange(n, 0, -1))
    k = int(np.argmax(acf < math.exp(-1.0)))
    # linear interpolation between lag k-1 and k
    a0, a1 = acf[k - 1], acf[k]
    return dx * (k - 1 + (a0 - math.exp(-1.0)) / (a0 - a1))


@pytest.mark.parametrize("covariance", ["exponential", "gaussian"])
def test_random_field_statistics(covariance):
    cov, ell, dx, length = 0.25, 8.0, 0.25, 20000.0
    cfg = base_cfg("random_field", random_field={"cov": cov, "correlation_length_m": ell,
                                                 "covariance": covariance})
    p = draw_profile(cfg, length, dx, rng(11))
    e0 = p.scalars["base_e_su_pa"]
    sigma = math.sqrt(math.log1p(cov**2))
    log_f = np.log(p.e_su_pa / e0)
    assert p.scalars["random_field_log_std"] == pytest.approx(sigma)
    # mean-preserving: E[ln F] = -sigma^2/2, E[F] = 1 (tolerances ~4 standard errors on 20 km)
    assert log_f.mean() == pytest.approx(-0.5 * sigma**2, abs=0.03)
    f = p.e_su_pa / e0
    assert f.mean() == pytest.approx(1.0, abs=0.03)
    assert f.std() / f.mean() == pytest.approx(cov, rel=0.08)
    assert log_f.std() == pytest.approx(sigma, rel=0.08)
    assert _corr_length(log_f, dx) == pytest.approx(ell, rel=0.15)


def test_random_field_median_preserving_and_zero_cov():
    cfg = base_cfg("random_field", random_field={"cov": 0.2, "correlation_length_m": 5.0,
                                                 "mean_preserving": False})
    p = draw_profile(cfg, 20000.0, 0.5, rng(5))
    assert np.log(p.e_su_pa / p.scalars["base_e_su_pa"]).mean() == pytest.approx(0.0, abs=0.02)
    cfg["random_field"]["cov"] = 0.0
    p = draw_profile(cfg, 100.0, 0.5, rng(5))
    assert np.allclose(p.e_su_pa, p.scalars["base_e_su_pa"])


def test_random_field_fast_on_long_tracks():
    cfg = base_cfg("random_field", random_field={"cov": 0.2, "correlation_length_m": 20.0})
    draw_profile(cfg, 100.0, 0.1, rng(0))  # warm up
    t0 = time.perf_counter()
    p = draw_profile(cfg, 10000.0, 0.1, rng(0))
    assert time.perf_counter() - t0 < 1.0
    assert p.x_m.size == 100001


def test_gaussian_field_unit_variance():
    g = gaussian_field(200001, 0.5, 3.0, "exponential", rng(9))
    assert g.mean() == pytest.approx(0.0, abs=0.03) and g.std() == pytest.approx(1.0, rel=0.03)


# --- transition -------------------------------------------------------------------------

@pytest.mark.parametrize("stiff", [{"e_su_pa": {"min": 2e9, "max": 4e9}}, {"e_factor": 10.0}])
def test_transition_structure_and_monotone_ramps(stiff):
    dx = 0.25
    st = {"type": "bridge", "length_m": {"min": 10.0, "max": 40.0},
          "approach_length_m": {"min": 5.0, "max": 25.0}, **stiff}
    cfg = base_cfg("transition", structure=st)
    for seed in range(8):
        p = draw_profile(cfg, 300.0, dx, rng(seed))
        s = p.scalars
        x0, x1 = s["structure_start_m"], s["structure_start_m"] + s["structure_length_m"]
        la, e_st, e0 = s["structure_approach_length_m"], s["structure_e_su_pa"], s["base_e_su_pa"]
        if "e_factor" in stiff:
            assert e_st == pytest.approx(10.0 * e0)
        else:
            assert 2e9 <= e_st <= 4e9
        on = (p.x_m >= x0) & (p.x_m <= x1)
        np.testing.assert_allclose(p.e_su_pa[on], e_st, rtol=1e-12)
        left = (p.x_m >= x0 - la - dx) & (p.x_m <= x0)
        right = (p.x_m >= x1) & (p.x_m <= x1 + la + dx)
        assert np.all(np.diff(p.e_su_pa[left]) >= 0.0)
        assert np.all(np.diff(p.e_su_pa[right]) <= 0.0)
        far = (p.x_m < x0 - la) | (p.x_m > x1 + la)
        np.testing.assert_allclose(p.e_su_pa[far], e0, rtol=1e-12)
        # smooth: raised-cosine approach, slope bounded by pi/2 * jump / La per step
        dlog = np.abs(np.diff(np.log(p.e_su_pa))).max()
        assert dlog <= math.pi / 2 * dx / la * math.log(e_st / e0) * 1.001


def test_transition_structure_height_and_density():
    st = {"type": "culvert", "length_m": 4.0, "approach_length_m": 10.0, "e_factor": 5.0,
          "h_su_m": 1.0, "rho_su_kgm3": 2400.0}
    p = draw_profile(base_cfg("transition", structure=st), 100.0, 0.5, rng(1))
    s = p.scalars
    on = (p.x_m >= s["structure_start_m"]) & (p.x_m <= s["structure_start_m"] + 4.0)
    assert np.all(p.h_su_m[on] == 1.0) and np.all(p.rho_su_kgm3[on] == 2400.0)
    assert p.h_su_m[0] == s["base_h_su_m"]


# --- nuisance ---------------------------------------------------------------------------

def _runs(mask):
    """(start, stop) index pairs of the True runs of a boolean array."""
    d = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def test_nuisance_factors_one_away_from_defects():
    dx = 0.1
    nuisance = {
        "fouled_ballast": {"count": 1, "length_m": 12.0, "k_ba_factor": {"min": 1.2, "max": 2.0},
                           "taper_m": 1.0},
        "hanging_sleepers": {"count": 1, "n_sleepers": {"min": 1, "max": 3},
                             "k_sl_factor": {"min": 0.2, "max": 0.5}, "sleeper_spacing_m": 0.6},
    }
    for seed in range(10):
        p = draw_profile(base_cfg(nuisance=nuisance), 200.0, dx, rng(seed))
        s = p.scalars
        runs = _runs(p.k_ba_factor != 1.0)
        assert len(runs) == 1 and (runs[0][1] - runs[0][0]) * dx <= 12.0 + dx
        assert p.k_ba_factor.max() == pytest.approx(s["fouled_k_ba_factor_mean"])
        assert np.all(p.k_ba_factor >= 1.0)
        runs = _runs(p.k_sl_factor != 1.0)  # no load spreading here: the group's own extent
        width = s["n_hanging_sleepers"] * 0.6
        assert len(runs) == 1 and (runs[0][1] - runs[0][0]) * dx <= width + dx
        assert p.k_sl_factor.min() == pytest.approx(s["hanging_k_sl_factor_min"])
        assert 0.2 <= p.k_sl_factor.min() <= 0.5 and np.all(p.k_sl_factor <= 1.0)
        # the nuisance does not change the soil draws (independent streams)
        q = draw_profile(base_cfg(), 200.0, dx, rng(seed))
        np.testing.assert_array_equal(p.e_su_pa, q.e_su_pa)


def test_defects_are_spread_over_the_rails_load_spreading_length():
    # with the rail's characteristic length L (beam on elastic foundation), a hanging-sleeper
    # group reaches its configured factor only at its centre and ramps over several
    # sleepers: the wheel sees the loss fall gradually; fouled-ballast edges are spread too
    from pipeline.physics.rail import spreading_kernel

    dx, length_l = 0.05, 0.643  # L of the nominal track (per_rail): (4 E I / k)^(1/4)
    nuisance = {"fouled_ballast": {"count": 1, "length_m": 12.0, "k_ba_factor": 1.5, "taper_m": 1.0},
                "hanging_sleepers": {"count": 1, "n_sleepers": 1, "k_sl_factor": 0.7, "sleeper_spacing_m": 0.5}}
    for seed in range(5):
        spec = build(ProfileSpec, base_cfg(nuisance=nuisance), "profile")
        sharp = sample_profile(spec, 200.0, dx, rng(seed), 0.3)
        p = sample_profile(spec, 200.0, dx, rng(seed), 0.3, spreading_length_m=length_l)
        np.testing.assert_array_equal(p.e_su_pa, sharp.e_su_pa)  # the soil is untouched
        # the lowest support the wheel sees is the configured one, 30 % less, at the group's centre
        assert p.k_sl_factor.min() == pytest.approx(0.7, abs=2e-3)  # the centre falls between grid points
        centre = p.x_m[np.argmin(p.k_sl_factor)]
        assert abs(centre - sharp.x_m[np.argmin(sharp.k_sl_factor)]) <= 0.25
        # the loss extends over several sleepers: more than half of it 0.45 m from the centre
        # (the sharp group ends at 0.25 m), 5 % of it still 1 m away; exactly none beyond 6 L
        loss = 1.0 - p.k_sl_factor
        assert np.interp(centre + 0.45, p.x_m, loss) > 0.5 * 0.3
        assert np.interp(centre + 1.0, p.x_m, loss) > 0.05 * 0.3
        assert np.all(loss[np.abs(p.x_m - centre) > 0.25 + 6 * length_l + dx] == 0.0)
        # gradual: the steepest change is a fraction of the sharp group's step per sleeper
        assert np.max(np.abs(np.diff(p.k_sl_factor))) / dx < 0.3 / 0.5
        # the shape is the group convolved with the kernel, scaled to its centre
        u = np.arange(-4.0, 4.0, 0.001)
        group = np.abs(u) <= 0.25
        expected = np.convolve(group, spreading_kernel(u, length_l), "same") * 0.001
        above = np.flatnonzero(loss > 0.15)  # the exact centre: midway between the half-loss crossings
        i, j = above[0], above[-1]
        left = np.interp(0.15, loss[[i - 1, i]], p.x_m[[i - 1, i]])
        right = np.interp(0.15, loss[[j + 1, j]], p.x_m[[j + 1, j]])
        centre = 0.5 * (left + right)
        near = np.abs(p.x_m - centre) < 3.0
        np.testing.assert_allclose(loss[near] / 0.3, np.interp(p.x_m[near] - centre, u, expected / expected.max()),
                                   atol=0.02)
        # fouled ballast: still 1.5 inside the zone, the tapered edges spread a little wider
        assert p.k_ba_factor.max() == pytest.approx(1.5, rel=1e-4)
        assert _runs(p.k_ba_factor > 1.0 + 1e-12)[0][1] - _runs(p.k_ba_factor > 1.0 + 1e-12)[0][0] > \
            _runs(sharp.k_ba_factor > 1.0)[0][1] - _runs(sharp.k_ba_factor > 1.0)[0][0]


def test_nuisance_zero_count():
    nuisance = {"fouled_ballast": {"count": 0, "length_m": 5.0, "k_ba_factor": 1.5},
                "hanging_sleepers": {"count": 0, "n_sleepers": 2, "k_sl_factor": 0.3}}
    p = draw_profile(base_cfg(nuisance=nuisance), 50.0, 0.5, rng(0))
    assert np.all(p.k_ba_factor == 1.0) and np.all(p.k_sl_factor == 1.0)
    assert p.scalars["n_fouled_zones"] == 0.0 and p.scalars["n_hanging_groups"] == 0.0
