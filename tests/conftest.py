"""Shared fixtures: the nominal coach and track from the shipped configs."""

from pathlib import Path

import pytest
import yaml

from pipeline.physics.parameters import Infrastructure, Vehicle

CONF = Path(__file__).resolve().parents[1] / "conf"


@pytest.fixture(scope="session")
def vehicle() -> Vehicle:
    return Vehicle.from_config(yaml.safe_load((CONF / "vehicle" / "passenger_coach.yaml").read_text()))


@pytest.fixture(scope="session")
def infrastructure() -> Infrastructure:
    return Infrastructure.from_config(yaml.safe_load((CONF / "infrastructure" / "nominal.yaml").read_text()))
