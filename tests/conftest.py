"""Shared fixtures."""

from __future__ import annotations

import pytest

from core.vehicle import load_vehicle


@pytest.fixture(scope="session")
def params():
    """The seed's vehicle (Table 4-1) as the project ships it."""
    return load_vehicle()
