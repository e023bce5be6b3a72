"""Point-set operations: furthest point sampling, ball query, ball centroids."""

import pytest
import torch

from p2r_ros.model.points import ball_centroids, ball_query, furthest_point_sample


def _line(xs):
    return torch.tensor([[x, 0.0, 0.0] for x in xs])


def test_furthest_point_sample_hand_made():
    points = torch.stack([_line([0, 1, 2, 10, 11]), _line([5, 0, 1, 6, 20])])
    assert furthest_point_sample(points, 3).tolist() == [[0, 4, 2], [0, 4, 1]]
    assert furthest_point_sample(points, 1).tolist() == [[0], [0]]
    with pytest.raises(ValueError):
        furthest_point_sample(points, 6)


def test_ball_centroids_average_the_points_in_range():
    points = torch.tensor([[[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.0, 0.25, 0.0], [1.0, 0.0, 0.0],
                            [0.3, 0.0, 0.0]]])
    centres = torch.tensor([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [5.0, 5.0, 5.0]]])
    # Strictly within 0.3: the first three points for the origin (0.3 itself is out), itself only
    # for (1, 0, 0), nothing for the far centre (the origin comes back).
    torch.testing.assert_close(ball_centroids(points, centres, 0.3),
                               torch.tensor([[[0.2 / 3, 0.25 / 3, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]]))
    points.requires_grad_(True)
    ball_centroids(points, centres[:, :1], 0.3).sum().backward()
    torch.testing.assert_close(points.grad[0, :, 0], torch.tensor([1 / 3, 1 / 3, 1 / 3, 0.0, 0.0]))


def test_ball_query_order_and_padding():
    points = _line([0, 0.5, 0.1, 0.25, 0.29, 0.31, 5])[None]
    centres = _line([0, 0.45, 5, 3])[None]
    assert ball_query(points, centres, 0.3, 3).tolist() == \
        [[[0, 2, 3], [1, 3, 4], [6, 6, 6], [0, 0, 0]]]
    assert ball_query(points, centres[:, :1], 0.3, 6).tolist() == [[[0, 2, 3, 4, 0, 0]]]
    assert ball_query(points, centres[:, :1], 0.3, 9).tolist() == [[[0, 2, 3, 4] + [0] * 5]]
