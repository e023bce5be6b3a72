"""Fixtures of the training tests."""

import pytest

from p2r_ros.synth.dataset import default_options, generate_dataset


@pytest.fixture(scope='session')
def tiny_data(tmp_path_factory):
    """24 generated sequences in 6 rooms, read-only for the tests that share them. Profile 1:
    every sequence uses several targets, so one epoch already finds some of them."""
    out = tmp_path_factory.mktemp('tiny') / 'data'
    generate_dataset(out, default_options(24, rooms=6, seed=3, behaviour_version=1), workers=1,
                     progress=False)
    return out
