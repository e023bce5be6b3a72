"""Test set-up: ROS discovery stays on this machine; fixtures for the bundled data and the model."""

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def pytest_configure(config: pytest.Config) -> None:
    # Before any rclpy.init in this process: never talk to other hosts, and keep clear of other
    # test runs on the same machine.
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(40 + os.getpid() % 50))


@pytest.fixture(scope='session')
def demo_joints_path() -> Path:
    """The Pose2Room paper's VirtualHome demo trajectory, bundled in examples/ (MIT licence)."""
    return ROOT / 'examples' / 'pose2room_demo_input_joints.npy'


@pytest.fixture(scope='session')
def sample_30hz(tmp_path_factory):
    """One generated sequence stored at 30 frames per second, as a live source would send it
    (behaviour profile 1: seven targets, one of them a chair sat on, no pauses)."""
    from p2r_ros.synth.dataset import default_options, generate_dataset
    from p2r_ros.training.data import open_dataset

    out = tmp_path_factory.mktemp('gen30') / 'data'
    generate_dataset(out, default_options(1, rooms=1, seed=11, fps=30.0, behaviour_version=1),
                     workers=1, progress=False)
    return open_dataset(out)[0]


@pytest.fixture(scope='session')
def shipped_predictor():
    """The shipped small model, loaded once."""
    from p2r_ros.inference.predictor import Predictor

    return Predictor.load()


@pytest.fixture
def ros_context():
    """A fresh rclpy context per test (discovery already limited to this host)."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


@pytest.fixture
def executor(ros_context):
    """A single-threaded executor on the test's context."""
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=ros_context)
    yield ex
    ex.shutdown()
