"""Shared, session-scoped fixtures and the hypothesis profile (derandomised under CI)."""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings

from bimapper.rigs import Rig, load_rig

settings.register_profile("default", deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("ci", parent=settings.get_profile("default"), derandomize=True)
settings.load_profile("ci" if os.environ.get("CI") else "default")


@pytest.fixture(scope="session")
def nuscenes_rig() -> Rig:
    return load_rig("nuscenes-n015")


@pytest.fixture(scope="session")
def cam2bev_rig() -> Rig:
    return load_rig("cam2bev-1_FRLR")
