"""Voting: where the seeds go along the root path."""

import torch

from p2r_ros.model.voting import sample_seeds


def test_seeds_follow_arc_length_and_time():
    frames = 101
    walk = torch.zeros(frames, 3)
    walk[:51, 0] = torch.arange(51) * 0.02  # 1 m of walking, then 50 frames standing still
    walk[51:, 0] = 1.0
    m = 200
    arc = sample_seeds(walk[None], m, 0.0, 0.05)[0]
    assert (arc <= 50).all()  # arc length alone: no seed in the still half
    blend = sample_seeds(walk[None], m, 0.5, 0.05)[0]
    # u = s / 2 + t / 2: the still half (t in [0.5, 1]) covers u in [0.75, 1], a quarter.
    assert abs(int((blend > 50).sum()) - m / 4) <= 2
    assert (blend.diff() >= 0).all()
    still = torch.zeros(1, frames, 3) + torch.randn(1, 1, 3)
    # A person standing still: seeds even in time, frame round(10 m) of 101 for 11 seeds.
    assert sample_seeds(still, 11, 0.0, 0.05)[0].tolist() == list(range(0, 101, 10))
