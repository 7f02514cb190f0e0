"""Tests for pipeline.profiles: a bad profile config is refused naming its key, before any draw."""

from __future__ import annotations

import copy

import pytest
from omegaconf import OmegaConf

from profile_helpers import assert_valid, base_cfg, check_profile, draw_profile, rng


# --- validation -------------------------------------------------------------------------

def _set(path, value):
    def mutate(cfg):
        node = cfg
        *parents, last = path.split(".")
        for k in parents:
            node = node.setdefault(k, {})
        node[last] = value
        return cfg
    return mutate


def _cfg_all():
    return base_cfg(
        "mixed",
        piecewise={"n_sections": {"min": 2, "max": 3}, "min_section_length_m": 50.0,
                   "transition_length_m": {"min": 5.0, "max": 20.0}},
        random_field={"cov": 0.1, "correlation_length_m": 10.0},
        soft_spots={"count": 1, "length_m": 10.0, "depth": 0.3},
        structure={"length_m": 10.0, "approach_length_m": 10.0, "e_factor": 10.0},
        nuisance={"fouled_ballast": {"count": 1, "length_m": 5.0, "k_ba_factor": 1.5},
                  "hanging_sleepers": {"count": 1, "n_sleepers": 2, "k_sl_factor": 0.3}},
    )


def test_valid_mixed_config_passes():
    check_profile(_cfg_all(), length_m=300.0)
    assert_valid(draw_profile(_cfg_all(), 300.0, 0.5, rng(0)), 300.0, 0.5)


BAD = [
    (_set("kind", "wavy"), "profile.kind", "'wavy'"),
    (_set("colour", 1), "profile.colour", "unknown key"),
    (_set("soil.measure", "g_pa"), "profile.soil.measure", "'g_pa'"),
    (_set("soil.e_su_pa", {"min": 3e8, "max": 1e8}), "profile.soil.e_su_pa.min", "300000000"),
    (_set("soil.h_su_m", {"min": -1.0, "max": 3.0}), "profile.soil.h_su_m.min", "-1.0"),
    (_set("soil.rho_su_kgm3", 0.0), "profile.soil.rho_su_kgm3", "a number > 0"),
    (_set("soil.e_su_pa", {"min": 1e8, "max": 2e8, "dist": "normal"}), "profile.soil.e_su_pa.dist", "normal"),
    (_set("soil.e_su_pa", {"min": 1e8}), "profile.soil.e_su_pa.max", "missing"),
    (_set("soil.e_su_pa", "soft"), "profile.soil.e_su_pa", "number"),
    (_set("f1_band_hz", {"min": 80.0, "max": 90.0}), "profile.f1_band_hz", "does not meet"),
    (_set("f1_limits_hz", {"min": 50.0, "max": 20.0}), "profile.f1_limits_hz.min", "50"),
    (_set("random_field.cov", -0.1), "profile.random_field.cov", "-0.1"),
    (_set("random_field.correlation_length_m", 0.0), "profile.random_field.correlation_length_m", "0.0"),
    (_set("random_field.covariance", "matern"), "profile.random_field.covariance", "matern"),
    (_set("soft_spots.depth", 1.0), "profile.soft_spots.depth", "> 0 and < 1"),
    (_set("soft_spots.depth", {"min": 0.0, "max": 0.5}), "profile.soft_spots.depth.min", "> 0 and < 1"),
    (_set("soft_spots.length_m", 500.0), "profile.soft_spots.length_m", "length_m = 300"),
    (_set("soft_spots.count", {"min": 1.5, "max": 2}), "profile.soft_spots.count.min", "whole number"),
    (_set("piecewise.transition_length_m", {"min": 5.0, "max": 80.0}),
     "profile.piecewise.transition_length_m.max", "min_section_length_m"),
    (_set("piecewise.n_sections", {"min": 2, "max": 7}), "profile.piecewise.n_sections.max", "fit"),
    (_set("structure.approach_length_m", 400.0), "profile.structure.approach_length_m", "400"),
    (_set("structure.length_m", 290.0), "profile.structure.length_m", "must fit"),
    (_set("structure.e_su_pa", 1e9), "profile.structure.e_su_pa", "exactly one"),
    (_set("nuisance.hanging_sleepers.k_sl_factor", 1.5), "profile.nuisance.hanging_sleepers.k_sl_factor", "1.5"),
    (_set("nuisance.fouled_ballast.k_ba_factor", 0.0), "profile.nuisance.fouled_ballast.k_ba_factor", "0.0"),
    (_set("nuisance.fouled_ballast.taper_m", 3.0), "profile.nuisance.fouled_ballast.taper_m", "3.0"),
]


@pytest.mark.parametrize("mutate,key,text", BAD, ids=[b[1] + ":" + b[2] for b in BAD])
def test_bad_config_raises_naming_key(mutate, key, text):
    cfg = mutate(_cfg_all())
    with pytest.raises(ValueError) as err:
        check_profile(cfg, length_m=300.0)
    msg = str(err.value)
    assert key in msg and text in msg
    # the spec is refused before any draw: the generator is left untouched
    g = rng(0)
    state = copy.deepcopy(g.bit_generator.state)
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        draw_profile(OmegaConf.create(cfg), 300.0, 0.5, g)
    assert g.bit_generator.state == state


def test_block_of_other_kind_rejected():
    cfg = base_cfg("homogeneous", soft_spots={"count": 1, "length_m": 10.0, "depth": 0.3})
    with pytest.raises(ValueError, match=r"profile\.soft_spots.*kind 'soft_spots' or 'mixed'"):
        check_profile(cfg)
    with pytest.raises(ValueError, match=r"profile\.structure.*missing"):
        check_profile(base_cfg("transition"))


def test_bad_grid_and_poisson():
    with pytest.raises(ValueError, match="length_m"):
        draw_profile(base_cfg(), -1.0, 0.5, rng(0))
    with pytest.raises(ValueError, match="dx_m"):
        draw_profile(base_cfg(), 10.0, 20.0, rng(0))
    with pytest.raises(ValueError, match="poisson_ratio"):
        draw_profile(base_cfg(), 10.0, 0.5, rng(0), poisson_ratio=0.5)
