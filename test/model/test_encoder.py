"""The pose encoder: the skeleton graph's partitions and the ST-GCN block."""

import math

import numpy as np
import pytest
import torch

from p2r_ros.core.skeleton import JOINT_INDEX
from p2r_ros.model.encoder import GraphTemporalBlock, spatial_partitions


def test_partitions_hand_worked_hop_one():
    a = spatial_partitions(1)
    assert a.shape == (3, 22, 22)
    p, lh, rh, s1, lk = (JOINT_INDEX[n] for n in
                         ('pelvis', 'left_hip', 'right_hip', 'spine1', 'left_knee'))
    # The pelvis has 3 neighbours + itself: each weighs 1/4 at the pelvis.
    assert a[0, p, p] == pytest.approx(0.25)
    for child in (lh, rh, s1):  # deeper than the pelvis: outward kernel
        assert a[1, child, p] == pytest.approx(0.25)
        assert a[2, child, p] == 0
    # The left hip: itself, the pelvis (inward) and the knee (outward), 1/3 each.
    assert a[0, lh, lh] == pytest.approx(1 / 3)
    assert a[2, p, lh] == pytest.approx(1 / 3)
    assert a[1, lk, lh] == pytest.approx(1 / 3)
    assert a[:, rh, lh].sum() == 0  # two hops apart


def test_partitions_columns_are_averages():
    for hop in (2, 5):
        a = spatial_partitions(hop)
        assert a.shape == (1 + 2 * hop, 22, 22)
        np.testing.assert_allclose(a.sum(axis=(0, 1)), 1.0)
        assert (np.count_nonzero(a, axis=0) <= 1).all()  # each pair in one kernel
    wrist = JOINT_INDEX['left_wrist']
    a = spatial_partitions(2)
    # The wrist's hop-2 neighbours are the shoulder (inward) only: it is a leaf.
    assert a[4, JOINT_INDEX['left_shoulder'], wrist] > 0
    assert a[3, :, wrist].sum() == 0


def test_graph_block_matches_a_channels_first_reference():
    torch.manual_seed(1)
    block = GraphTemporalBlock(4, 6, 3, 3, residual=False).eval()
    with torch.no_grad():
        block.importance.uniform_(0.5, 1.5)
    adjacency = torch.from_numpy(spatial_partitions(1)).float()
    x = torch.randn(2, 7, 22, 4)
    with torch.no_grad():
        ours = block(x, adjacency)
        # ST-GCN as published: 1x1 conv to K x C, einsum with the weighted kernels, then
        # BN-ReLU-conv(kernel x 1)-BN (eval BN with fresh statistics divides by sqrt(1 + eps)).
        bn = math.sqrt(1 + block.post_temporal.eps)
        xc = x.permute(0, 3, 1, 2)
        y = torch.nn.functional.conv2d(xc, block.graph.weight[:, :, None, None])
        y = y.view(2, 3, 6, 7, 22)
        y = torch.einsum('nkctv,kvw->nctw', y, adjacency * block.importance)
        y = torch.relu(y / bn)
        w = block.temporal.weight.view(6, 3, 6).permute(0, 2, 1)[..., None]  # (out, in, k, 1)
        y = torch.nn.functional.conv2d(y, w, padding=(1, 0)) / bn
        reference = torch.relu(y).permute(0, 2, 3, 1)
    torch.testing.assert_close(ours, reference, rtol=1e-5, atol=1e-5)
