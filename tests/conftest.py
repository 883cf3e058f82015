"""Shared fixtures: case files of the repository and small derived cases."""

from pathlib import Path

import pytest
from _paths import CASES


@pytest.fixture
def seed_case_path() -> Path:
    return CASES / "seed_pom_steel.toml"


@pytest.fixture
def seed_case(seed_case_path):
    from gearwear_ccx.case import load_case

    return load_case(seed_case_path)
