"""Fixtures of the model tests."""

import pytest
import torch

from p2r_ros.model import P2RNet, P2RNetConfig


@pytest.fixture(scope='module')
def small():
    torch.manual_seed(0)
    return P2RNet(P2RNetConfig.from_preset('small'))
