"""Shared pytest fixtures: a private rclpy context per test, and the location of the shared data."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

# Running plain `pytest` (not `make test`) must also work.
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)

REPO = Path(__file__).resolve().parents[1]


def shared_data_dir() -> Path:
    """``../shared/data`` next to the repository, or ``$PEDSEM_SHARED_DATA``."""
    return Path(os.environ.get('PEDSEM_SHARED_DATA', REPO.parent / 'shared' / 'data'))


@pytest.fixture
def shared_data() -> Path:
    """The shared real data folder; the test is skipped when it is absent."""
    path = shared_data_dir()
    if not path.is_dir():
        pytest.skip(f'shared data not found at {path} (set PEDSEM_SHARED_DATA)')
    return path


@pytest.fixture
def ros():
    """A :class:`pedsem_ros.testing.RosHarness`: own context, domain id and executor."""
    from pedsem_ros.testing import RosHarness
    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.shutdown()
