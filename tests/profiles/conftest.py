"""Shared material: the committed example profile, and a small valid profile document to break."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest

from pvitune.defaults import default_impedance_dict

EXAMPLE = Path(__file__).resolve().parents[2] / "profiles" / "example.yaml"


@pytest.fixture(scope="session")
def example_text() -> str:
    return EXAMPLE.read_text()


@pytest.fixture(scope="session")
def _minimal() -> dict:
    return {"schema": "pvitune/profile/v1", "revision": 0,
            "user": {"id": "alice", "display_name": "Alice", "body_mass_kg": 70.0},
            "impedance": default_impedance_dict()}


@pytest.fixture
def minimal(_minimal) -> dict:
    """The smallest valid profile document (defaults for everything optional); a fresh copy per test."""
    return copy.deepcopy(_minimal)
