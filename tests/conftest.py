"""Shared test fixtures."""

import pytest


@pytest.fixture(scope="session")
def meshcat():
    """One Meshcat (localhost) for the whole test session: each instance takes a port from 7000."""
    from pydrake.geometry import Meshcat

    return Meshcat()
