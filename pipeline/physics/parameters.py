"""Plain parameter records for the coach and the infrastructure sets, built from config.

All values SI. ``from_config`` accepts a dict or an OmegaConf node holding exactly the
keys of ``conf/vehicle/*.yaml`` or ``conf/infrastructure/*.yaml`` and checks each value.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any, Mapping

from omegaconf import DictConfig, ListConfig, OmegaConf

from pipeline.physics.modeling import check_non_negative, check_poisson, check_positive

__all__ = ["Vehicle", "Infrastructure", "TrackSet", "to_plain", "config_error"]


def config_error(key: str, value: Any, allowed: str) -> ValueError:
    """The package's one wording for a bad config value: which key, which value, what is allowed."""
    return ValueError(f"{key} = {value!r} is not allowed: {allowed}")


def to_plain(cfg: Any) -> Any:
    """Plain Python containers from an OmegaConf node (resolved) or nested mappings;
    anything else is returned as it is. Every config reader in the package uses this."""
    if isinstance(cfg, (DictConfig, ListConfig)):
        return OmegaConf.to_container(cfg, resolve=True)
    if isinstance(cfg, Mapping):
        return {k: to_plain(v) for k, v in cfg.items()}
    return cfg


def _build(cls, cfg: Mapping, group: str, non_negative: tuple[str, ...] = ()):
    values = dict(to_plain(cfg))
    names = [f.name for f in fields(cls)]
    unknown = sorted(set(values) - set(names))
    missing = [n for n in names if n not in values]
    if unknown:
        raise ValueError(f"{group}: unknown key(s) {unknown}; allowed keys are {names}")
    if missing:
        raise ValueError(f"{group}: missing key(s) {missing}")
    for name in names:
        check = check_non_negative if name in non_negative else check_positive
        if name == "poisson_ratio":
            check_poisson(values[name])
        else:
            check(f"{group}.{name}", values[name])
        values[name] = float(values[name])
    return cls(**values)


@dataclass(frozen=True)
class Vehicle:
    """Passenger coach in the vertical plane (paper Table 2); per-axle primary, per-bogie secondary."""

    car_body_mass_kg: float
    car_body_pitch_inertia_kgm2: float
    bogie_mass_kg: float
    bogie_pitch_inertia_kgm2: float
    axle_mass_kg: float
    primary_stiffness_npm: float
    primary_damping_nspm: float
    secondary_stiffness_npm: float
    secondary_damping_nspm: float
    bogie_centre_distance_m: float
    wheelbase_m: float

    @classmethod
    def from_config(cls, cfg: Mapping) -> "Vehicle":
        vehicle = _build(
            cls, cfg, "vehicle", non_negative=("primary_damping_nspm", "secondary_damping_nspm")
        )
        if vehicle.wheelbase_m >= vehicle.bogie_centre_distance_m:
            raise ValueError(
                f"vehicle.wheelbase_m ({vehicle.wheelbase_m} given) must be smaller than "
                f"vehicle.bogie_centre_distance_m ({vehicle.bogie_centre_distance_m} given)"
            )
        return vehicle

    def axle_offsets_m(self) -> tuple[float, float, float, float]:
        """Axle x positions relative to the car-body centre, leading axle first [m]."""
        lc, lw = self.bogie_centre_distance_m / 2, self.wheelbase_m / 2
        return (lc + lw, lc - lw, -lc + lw, -lc - lw)

    def with_(self, **changes) -> "Vehicle":
        return replace(self, **changes)


@dataclass(frozen=True)
class Infrastructure:
    """Nominal track (paper Table 3 with k_i,su = 257 kN/mm, see DESIGN.md section 2)."""

    sleeper_mass_kg: float
    rail_mass_per_set_kg: float
    sleeper_length_m: float
    sleeper_width_m: float
    sleeper_spacing_m: float
    sleeper_stiffness_npm: float
    ballast_stiffness_npm: float
    layer_damping_nspm: float
    ballast_height_m: float
    ballast_density_kgm3: float
    subgrade_height_m: float
    subgrade_density_kgm3: float
    subgrade_stiffness_npm: float
    poisson_ratio: float
    contact_stiffness_npm: float
    contact_damping_nspm: float

    @classmethod
    def from_config(cls, cfg: Mapping) -> "Infrastructure":
        return _build(
            cls,
            cfg,
            "infrastructure",
            non_negative=("rail_mass_per_set_kg", "layer_damping_nspm", "contact_damping_nspm"),
        )

    @property
    def sleeper_body_mass_kg(self) -> float:
        """Mass of the sleeper body in the MBS: sleeper plus the rail share [kg]."""
        return self.sleeper_mass_kg + self.rail_mass_per_set_kg

    def with_(self, **changes) -> "Infrastructure":
        return replace(self, **changes)


@dataclass(frozen=True)
class TrackSet:
    """One infrastructure set under one axle, as the MBS sees it (masses and springs)."""

    sleeper_mass_kg: float
    ballast_mass_kg: float
    subgrade_mass_kg: float
    sleeper_stiffness_npm: float
    ballast_stiffness_npm: float
    subgrade_stiffness_npm: float
    layer_damping_nspm: float
    contact_stiffness_npm: float
    contact_damping_nspm: float
