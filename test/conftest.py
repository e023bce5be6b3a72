"""Shared test set-up: ROS discovery stays on this machine, and the shared data is found."""

import os
from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[1].parent / 'shared'


def pytest_configure(config: pytest.Config) -> None:
    # Before any rclpy.init in this process: never talk to other hosts, and keep clear of other
    # test runs on the same machine.
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(40 + os.getpid() % 50))


@pytest.fixture(scope='session')
def demo_joints_path() -> Path:
    """The VirtualHome demo trajectory that ships in ../shared/data."""
    path = SHARED / 'data' / 'pose2room_demo_input_joints.npy'
    assert path.is_file(), f'{path} missing: CI must have ../shared beside the project'
    return path
