"""The modeling solution (Eqs 1-7) against the paper's numbers and closed forms."""

import numpy as np
import pytest

from pipeline.physics import modeling as ms

NOMINAL = dict(
    subgrade_density_kgm3=2000.0, poisson_ratio=0.3, ballast_height_m=0.3,
    ballast_density_kgm3=1500.0, sleeper_mass_kg=330.0, sleeper_length_m=2.6,
    sleeper_width_m=0.25, primary_stiffness_npm=3.6e6, axle_mass_kg=1200.0,
)


def nominal(**changes):
    args = dict(NOMINAL, subgrade_height_m=3.0, subgrade_stiffness_npm=2.57e8)
    args.update(changes)
    return ms.solve_modeling_solution(**args)


def test_paper_nominal_configuration_within_one_percent():
    # paper Table 3 (with k_i,su = 257 kN/mm, docs/model.md): theta 1.075 m,
    # m_su 5446.5 kg, m_ba 408.5 kg, f1 30.07 Hz
    r = nominal()
    assert r.element_diameter_m == pytest.approx(1.0751, rel=0.01)
    assert r.subgrade_mass_kg == pytest.approx(5446.5, rel=0.01)
    assert r.ballast_mass_kg == pytest.approx(408.5, rel=0.01)
    assert r.f1_hz == pytest.approx(30.07, rel=0.01)
    assert r.p_wave_velocity_ms == pytest.approx(361.0, rel=0.01)
    assert r.shear_modulus_pa == pytest.approx(74e6, rel=0.01)


def test_light_subgrade_mass_from_paper_section_3():
    # rho_su 1000 kg/m3 at h_su 2 m: "the subgrade layer mass was only 90.7 kg"; the
    # paper's own rounding leaves ~1% (89.7 kg here for any k_i,su in 257-260 kN/mm), so
    # the check is the 90 kg within 1% and the paper's value within 1.5%
    r = nominal(subgrade_height_m=2.0, subgrade_density_kgm3=1000.0)
    assert r.subgrade_mass_kg == pytest.approx(90.0, rel=0.01)
    assert r.subgrade_mass_kg == pytest.approx(90.7, rel=0.015)


def test_eq7_imposes_eq5_equal_to_eq1():
    # the defining property of Eq 7: with the resulting masses, Eq 5 gives f1 exactly
    h = np.array([2.0, 3.0, 4.0, 6.0, 10.0])
    r = nominal(subgrade_height_m=h)
    omega1 = ms.lumped_frequency(r.subgrade_stiffness_npm, r.subgrade_mass_kg, r.ballast_mass_kg,
                                 330.0, primary_stiffness_npm=3.6e6, axle_mass_kg=1200.0)
    np.testing.assert_allclose(omega1, r.f1_hz, rtol=1e-12)


def test_one_dof_variant_drops_vehicle():
    theta = ms.element_diameter(30.0, 2.57e8, 330.0, 0.3, 1500.0, 3.0, 2000.0)
    m = ms.cylinder_mass(theta, 3.0, 2000.0) + ms.cylinder_mass(theta, 0.3, 1500.0) + 330.0
    assert np.sqrt(2.57e8 / m) / (2 * np.pi) == pytest.approx(30.0, rel=1e-12)


def test_wave_relations_closed_form():
    e, nu, rho = 2.0e8, 0.25, 1800.0
    g = ms.shear_modulus(e, nu)
    assert g == pytest.approx(8.0e7)
    assert ms.lame_lambda(e, nu) == pytest.approx(8.0e7)  # nu = 1/4 gives lambda = G
    assert ms.p_wave_velocity(e, rho, nu) == pytest.approx(np.sqrt(3 * 8.0e7 / rho))
    assert ms.youngs_modulus_from_p_wave(ms.p_wave_velocity(e, rho, nu), rho, nu) == pytest.approx(e)
    assert ms.youngs_modulus(g, nu) == pytest.approx(e)
    assert ms.layer_frequency(400.0, 4.0) == pytest.approx(25.0)


def test_eq6_closed_form_and_inverse():
    # a = 1.3, b = 0.125: k = G b / (1-nu) (3.1 (10.4)^0.75 + 1.6)
    k = ms.subgrade_stiffness(7.0e7, 0.3, 2.6, 0.25)
    assert k == pytest.approx(7.0e7 * 0.125 / 0.7 * (3.1 * 10.4**0.75 + 1.6))
    assert ms.shear_modulus_from_subgrade_stiffness(k, 0.3, 2.6, 0.25) == pytest.approx(7.0e7)


def test_vectorized_matches_scalar():
    h = np.array([2.0, 3.0, 5.0])
    r = nominal(subgrade_height_m=h)
    for i, hi in enumerate(h):
        assert r.element_diameter_m[i] == pytest.approx(float(nominal(subgrade_height_m=hi).element_diameter_m))


@pytest.mark.parametrize(
    "changes, name",
    [
        ({"subgrade_height_m": 0.0}, "subgrade_height_m"),
        ({"subgrade_height_m": -1.0}, "subgrade_height_m"),
        ({"subgrade_density_kgm3": 0.0}, "subgrade_density_kgm3"),
        ({"subgrade_stiffness_npm": -5.0}, "subgrade_stiffness_npm"),
        ({"poisson_ratio": 0.5}, "poisson_ratio"),
        ({"poisson_ratio": 0.0}, "poisson_ratio"),
        ({"ballast_density_kgm3": float("nan")}, "ballast_density_kgm3"),
    ],
)
def test_bad_input_names_parameter_and_value(changes, name):
    with pytest.raises(ValueError, match=name):
        nominal(**changes)


def test_bad_input_message_states_value_and_range():
    with pytest.raises(ValueError, match=r"poisson_ratio must lie in \(0, 0.5\) \(0.6 given\)"):
        ms.check_poisson(0.6)


def test_eq7_without_real_solution_is_an_error_with_numbers():
    # a soft subgrade (k_su 20 kN/mm) for a 60 Hz target: modal mass below sleeper + axle
    with pytest.raises(ValueError, match="no real element diameter.*kg must exceed"):
        ms.element_diameter(60.0, 2.0e7, 330.0, 0.3, 1500.0, 3.0, 2000.0,
                            primary_stiffness_npm=3.6e6, axle_mass_kg=1200.0)


def test_exactly_one_soil_measure():
    with pytest.raises(ValueError, match="exactly one soil stiffness measure"):
        ms.solve_modeling_solution(**NOMINAL, subgrade_height_m=3.0, youngs_modulus_pa=2e8,
                                   subgrade_stiffness_npm=2.57e8)


def test_lumped_frequency_literal_values():
    """Eq 5 by hand: sqrt((k_s1 + k_su) / (m_a + m_su + m_ba + m_sl)) / 2 pi with the paper's
    nominal set (Table 3, h = 3 m: m_su 5441 kg, m_ba 408.1 kg; sleeper 330 kg; axle 1200 kg;
    k_s1 3.6 MN/m; k_su 257 MN/m): 29.9093 Hz (the paper: f1 = 29.91 Hz); the 1-DoF variant
    (no vehicle): 32.4582 Hz."""
    assert ms.lumped_frequency(2.57e8, 5441.0, 408.1, 330.0, 3.6e6, 1200.0) == pytest.approx(29.9093, abs=5e-4)
    assert ms.lumped_frequency(2.57e8, 5441.0, 408.1, 330.0) == pytest.approx(32.4582, abs=5e-4)


@pytest.mark.parametrize("name, position, bad, zero_ok", [
    ("subgrade_stiffness_npm", 0, -1.0, False),
    ("subgrade_mass_kg", 1, -1.0, True),
    ("ballast_mass_kg", 2, -1.0, True),
    ("sleeper_mass_kg", 3, -1.0, True),
    ("primary_stiffness_npm", 4, -1.0, True),
    ("axle_mass_kg", 5, -1.0, True),
])
def test_lumped_frequency_names_each_bad_argument(name, position, bad, zero_ok):
    args = [2.57e8, 5441.0, 408.1, 330.0, 3.6e6, 1200.0]
    args[position] = bad
    with pytest.raises(ValueError, match=rf"^{name} must be finite and (>|>=) 0 \(-1 given\)"):
        ms.lumped_frequency(*args)
    args[position] = 0.0
    if zero_ok:
        assert ms.lumped_frequency(*args) > 0
    else:
        with pytest.raises(ValueError, match=rf"^{name} must be finite and > 0"):
            ms.lumped_frequency(*args)


def test_lumped_frequency_needs_some_mass():
    with pytest.raises(ValueError, match=r"total lumped mass m_1 \(kg\) must be finite and > 0"):
        ms.lumped_frequency(2.57e8, 0.0, 0.0, 0.0)
