"""Fixtures for the controller tests."""

from __future__ import annotations

import pytest

from controller.arms import System


@pytest.fixture
def system() -> System:
    return System()
