"""Fixtures shared by the controller's tests."""

from __future__ import annotations

import pytest

from ccr_model.config import default_system_path, load_system
from ccr_model.statics import solve_equilibrium


@pytest.fixture(scope="module")
def rig():
    """(chain, q0): the shipped rig and its zero-tension equilibrium, one per test module."""
    chain = load_system(default_system_path())
    return chain, solve_equilibrium(chain).q
