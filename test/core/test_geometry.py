import math
import warnings

import numpy as np
import pytest

from p2r_ros.core.geometry import (
    _extents,
    aabb_iou,
    bev_corners,
    box_corners,
    box_iou,
    boxes_near_points,
    check_iou_threshold,
    distance_to_boxes,
    floor_distances,
    footprint_distances,
    nms,
    pair_iou,
    path_crosses_footprints,
    points_in_boxes,
    points_to_box_frames,
    wrap_angle,
    wrap_yaw,
)


def cube(x=0.0, y=0.0, z=0.5, size=(1.0, 1.0, 1.0), yaw=0.0):
    return np.array([x, y, z, *size, yaw])


def test_wrap_yaw_is_wrap_angle_for_one_float():
    angles = np.r_[np.random.default_rng(3).uniform(-20.0, 20.0, 2000),
                   [-math.pi, math.pi, 3 * math.pi, -3 * math.pi, 0.0, -0.0, 2 * math.pi]]
    np.testing.assert_array_equal([wrap_yaw(float(a)) for a in angles], wrap_angle(angles))
    assert wrap_yaw(-math.pi) == math.pi and isinstance(wrap_yaw(1.0), float)


def test_corners_of_a_rotated_box_by_hand():
    # 2 x 1 x 1 box at (1, 2, 0.5) turned 90 degrees: its x axis points along world +y, so a
    # box-frame offset (u, v) lands at (1 - v, 2 + u).
    corners = box_corners(np.array([1.0, 2.0, 0.5, 2.0, 1.0, 1.0, math.pi / 2]))[0]
    footprint = [[1.5, 1.0], [1.5, 3.0], [0.5, 3.0], [0.5, 1.0]]
    expected = [[x, y, 0.0] for x, y in footprint] + [[x, y, 1.0] for x, y in footprint]
    np.testing.assert_allclose(corners, expected, atol=1e-12)
    # bev_corners keeps the counter-clockwise order: positive shoelace area l * w.
    xy = bev_corners(np.array([1.0, 2.0, 0.5, 2.0, 1.0, 1.0, math.pi / 2]))[0]
    area = 0.5 * np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1])
    assert area == pytest.approx(2.0)


def test_existing_helpers_keep_their_behaviour():
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    # A point 0.3 m beyond the +x face and 0.4 m above the top edge is 0.5 m from the box.
    assert distance_to_boxes(np.array([0.8, 0.0, 1.4]), cube())[0, 0] == pytest.approx(0.5)
    assert points_in_boxes(np.array([[0.4, 0.4, 0.9], [0.6, 0.0, 0.5]]), cube())[:, 0].tolist() \
        == [True, False]


def test_points_in_rotated_grown_boxes_agree_with_their_own_frames():
    rng = np.random.default_rng(5)
    points = rng.uniform(-3, 3, (300, 3))
    boxes = np.column_stack([rng.uniform(-2, 2, (40, 3)), rng.uniform(0.1, 2.5, (40, 3)),
                             rng.uniform(-4, 4, 40)])
    for margin in (0.0, 0.5):
        local = points_to_box_frames(points, boxes)
        want = (np.abs(local) <= boxes[None, :, 3:6] / 2 + margin).all(axis=-1)
        got = points_in_boxes(points, boxes, margin=margin)
        assert got.shape == (300, 40) and got.any() and not got.all()
        np.testing.assert_array_equal(got, want)
    # A 2 x 0.2 m box turned 90 degrees covers (0, 0.9) but not (0.9, 0); 0.8 m of margin covers both.
    turned = np.array([0.0, 0.0, 0.5, 2.0, 0.2, 1.0, math.pi / 2])
    probe = np.array([[0.0, 0.9, 0.5], [0.9, 0.0, 0.5]])
    assert points_in_boxes(probe, turned)[:, 0].tolist() == [True, False]
    assert points_in_boxes(probe, turned, margin=0.8)[:, 0].tolist() == [True, True]


@pytest.mark.parametrize('stride', [1, 8, 1000])
def test_boxes_near_points_is_any_point_in_the_grown_box(stride):
    rng = np.random.default_rng(6)
    # A walk through a room: consecutive points close together, as a window's root positions are.
    points = np.cumsum(rng.normal(0.0, 0.05, (256, 3)), axis=0) + [0.0, 0.0, 0.9]
    boxes = np.column_stack([rng.uniform(-3, 3, (300, 3)), rng.uniform(0.05, 1.5, (300, 3)),
                             rng.uniform(-4, 4, 300)])
    for margin in (0.0, 1.0):
        want = points_in_boxes(points, boxes, margin=margin).any(axis=0)
        assert want.any() and not want.all()
        np.testing.assert_array_equal(boxes_near_points(points, boxes, margin, stride), want)
    assert boxes_near_points(points, boxes[:0], 1.0, stride).shape == (0,)


def test_a_path_crosses_the_footprints_it_passes_over_at_any_height():
    # A walk along y = 0 from x = 0 to x = 4, sampled every 2 m: only the segments pass over x = 1.
    path = np.array([[0.0, 0.0, 0.9], [2.0, 0.0, 0.9], [4.0, 0.0, 0.9]])
    boxes = np.array([
        cube(1.0, 0.0, z=3.0, size=(0.4, 0.4, 0.4)),  # between two samples, far above the pelvis
        cube(1.0, 0.5, size=(0.4, 0.4, 1.0)),  # beside the path
        cube(5.0, 0.0, size=(0.4, 0.4, 1.0)),  # beyond its end
        cube(4.5, 0.5, size=(2.0, 0.2, 1.0), yaw=-math.pi / 4),  # its hull covers (3.9, 0), it not
        cube(4.5, 0.5, size=(2.0, 0.2, 1.0), yaw=math.pi / 4),  # turned the other way, it does
    ])
    assert path_crosses_footprints(path, boxes).tolist() == [True, False, False, False, True]
    still = path[:1] + [1.0, 0.0, 0.0]  # one sample: a person who stood at (1, 0) all along
    assert path_crosses_footprints(still, boxes).tolist() == [True, False, False, False, False]
    assert path_crosses_footprints(path, boxes[:0]).shape == (0,)
    with pytest.raises(ValueError, match='path'):
        path_crosses_footprints(path[:, :2], boxes)


def test_only_the_walked_pieces_of_a_path_cross():
    # Upright from x = 0 to 2, seated at x = 4, upright again from 6 to 8.
    path = np.array([[0.0, 0.0, 0.9], [2.0, 0.0, 0.9], [4.0, 0.0, 0.5], [6.0, 0.0, 0.9],
                     [8.0, 0.0, 0.9]])
    boxes = np.array([cube(x, 0.0, size=(0.4, 0.4, 1.0)) for x in (1.0, 3.0, 5.0, 7.0)])
    walked = path[:, 2] > 0.7
    assert path_crosses_footprints(path, boxes).tolist() == [True] * 4
    assert path_crosses_footprints(path, boxes, walked).tolist() == [True, False, False, True]
    alone = np.array([False, True, False, False, False])  # one upright point: it stood there
    at_two = np.vstack([boxes, cube(2.0, 0.0, size=(0.4, 0.4, 1.0))])
    assert path_crosses_footprints(path, at_two, alone).tolist() == [False] * 4 + [True]
    assert not path_crosses_footprints(path, boxes, np.zeros(5, bool)).any()
    with pytest.raises(ValueError, match='walked'):
        path_crosses_footprints(path, boxes, walked[:4])


@pytest.mark.parametrize('yaw', [0.0, 0.3, -2.0])
def test_half_overlapping_cubes_give_one_third(yaw):
    # Shifted by half an edge along their common x axis: overlap 0.5, union 1.5.
    shift = 0.5 * np.array([math.cos(yaw), math.sin(yaw)])
    a = cube(yaw=yaw)
    b = cube(*shift, yaw=yaw)
    assert box_iou(a, b)[0, 0] == pytest.approx(1.0 / 3.0, abs=1e-12)


def test_box_inside_another():
    # A unit cube turned 0.7 rad (half-diagonal 0.71 < 1) inside a 2 m cube: IoU = 1 / 8.
    inner = cube(z=1.0, yaw=0.7)
    outer = cube(z=1.0, size=(2.0, 2.0, 2.0))
    assert box_iou(inner, outer)[0, 0] == pytest.approx(1.0 / 8.0, abs=1e-12)


def test_square_turned_45_degrees_against_axis_aligned():
    # Two unit squares about one centre, one turned 45 degrees: the overlap is a regular octagon
    # of area 2 (sqrt 2 - 1), so IoU = 2 (sqrt 2 - 1) / (2 - 2 (sqrt 2 - 1)) = 1 / sqrt 2.
    assert box_iou(cube(), cube(yaw=math.pi / 4))[0, 0] == pytest.approx(1 / math.sqrt(2),
                                                                       abs=1e-12)
    # Their hulls: the turned one's is sqrt 2 x sqrt 2 x 1 and contains the other, so 1 / 2.
    assert aabb_iou(cube(), cube(yaw=math.pi / 4))[0, 0] == pytest.approx(0.5, abs=1e-12)


def test_vertical_offset_only():
    # Same footprint, raised by 0.25 m: height overlap 0.75, union 1.25.
    assert box_iou(cube(yaw=1.0), cube(z=0.75, yaw=1.0))[0, 0] == pytest.approx(0.6, abs=1e-12)


def test_identical_rotated_boxes_give_exactly_one():
    rng = np.random.default_rng(3)
    boxes = np.column_stack([rng.uniform(-80, 80, (50, 2)), rng.uniform(0, 2, 50),
                             rng.uniform(0.05, 3, (50, 3)), rng.uniform(-math.pi, math.pi, 50)])
    iou = box_iou(boxes, boxes)
    assert not np.isnan(iou).any()
    assert (np.diag(iou) == 1.0).all()
    assert (iou <= 1.0).all() and (iou >= 0.0).all()


def test_pair_iou_is_the_diagonal_of_box_iou_for_any_pairs():
    rng = np.random.default_rng(5)
    a = np.column_stack([rng.uniform(-2, 2, (200, 2)), rng.uniform(0, 1, 200),
                         rng.uniform(0.2, 2, (200, 3)), rng.uniform(-math.pi, math.pi, 200)])
    b = a + np.column_stack([rng.normal(0, 0.4, (200, 3)), np.zeros((200, 3)), rng.normal(0, 0.5, 200)])
    b[:5, 3] = 0.0  # flat boxes overlap nothing
    expected = np.diag(box_iou(a, b))
    got = pair_iou(a, b)
    assert np.array_equal(got, expected)
    assert (got[:5] == 0.0).all() and (got > 0.3).sum() > 40 and (got == 0.0).sum() > 10
    assert pair_iou(a[:3], a[:3]).tolist() == [1.0, 1.0, 1.0]
    assert pair_iou(np.zeros((0, 7)), np.zeros((0, 7))).shape == (0,)
    with pytest.raises(ValueError, match='as many boxes'):
        pair_iou(a[:2], b[:3])


def test_touching_boxes_give_zero():
    assert box_iou(cube(), cube(x=1.0))[0, 0] == 0.0
    assert box_iou(cube(), cube(z=1.5))[0, 0] == 0.0  # stacked
    assert aabb_iou(cube(), cube(y=-1.0))[0, 0] == 0.0
    # Turned boxes sharing a face: zero up to rounding of the rotated corners.
    yaw = 0.7
    b = cube(2.0 * math.cos(yaw), 2.0 * math.sin(yaw), size=(2.0, 1.0, 1.0), yaw=yaw)
    assert box_iou(cube(size=(2.0, 1.0, 1.0), yaw=yaw), b)[0, 0] == pytest.approx(0.0, abs=1e-12)


def test_zero_size_boxes_give_zero_without_warnings():
    flat = np.stack([cube(size=(0.0, 1.0, 1.0)), cube(size=(1.0, 1.0, 0.0), yaw=0.4),
                     cube(size=(0.0, 0.0, 0.0))])
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        iou = box_iou(flat, np.vstack([flat, cube()]))
        hull = aabb_iou(flat, np.vstack([flat, cube()]))
    assert (iou == 0.0).all() and (hull == 0.0).all()


def test_empty_inputs_give_empty_matrices():
    assert box_iou(np.zeros((0, 7)), np.stack([cube(), cube()])).shape == (0, 2)
    assert box_iou(np.stack([cube(), cube()]), np.zeros((0, 7))).shape == (2, 0)
    assert aabb_iou(np.zeros((0, 7)), np.zeros((0, 7))).shape == (0, 0)
    assert nms(np.zeros((0, 7)), np.zeros(0), 0.5).tolist() == []


def monte_carlo_iou(a, b, rng, n):
    """IoU from points uniform in box a, tested against b by the independent points_in_boxes."""
    local = (rng.random((n, 3)) - 0.5) * a[3:6]
    c, s = math.cos(a[6]), math.sin(a[6])
    points = np.column_stack([a[0] + c * local[:, 0] - s * local[:, 1],
                              a[1] + s * local[:, 0] + c * local[:, 1], a[2] + local[:, 2]])
    inter = points_in_boxes(points, b)[:, 0].mean() * np.prod(a[3:6])
    return inter / (np.prod(a[3:6]) + np.prod(b[3:6]) - inter)


def test_iou_agrees_with_monte_carlo_on_random_pairs():
    rng = np.random.default_rng(2022)
    pairs = 200
    a = np.column_stack([rng.uniform(-3, 3, (pairs, 2)), rng.uniform(0.2, 1.5, pairs),
                         rng.uniform(0.2, 2.0, (pairs, 3)), rng.uniform(-math.pi, math.pi, pairs)])
    b = a.copy()
    b[:, 3:6] *= rng.uniform(0.5, 1.5, (pairs, 3))
    b[:, 6] = rng.uniform(-math.pi, math.pi, pairs)
    b[:, :3] += rng.uniform(-0.15, 0.15, (pairs, 3)) * (a[:, 3:6] + b[:, 3:6])
    exact = np.diag(box_iou(a, b))
    # Sample inside the smaller box: the estimate's error is then at most ~2 * sqrt(p(1-p)/n).
    estimate = np.array([monte_carlo_iou(*((p, q) if np.prod(p[3:6]) <= np.prod(q[3:6])
                                           else (q, p)), rng, 100_000)
                         for p, q in zip(a, b, strict=True)])
    assert (exact > 0.1).sum() > 150  # mostly real overlaps, not trivially zero pairs
    np.testing.assert_allclose(exact, estimate, atol=0.01)


def test_iou_is_symmetric():
    rng = np.random.default_rng(7)
    a = np.column_stack([rng.uniform(0, 2, (20, 2)), rng.uniform(0, 1, 20),
                         rng.uniform(0.1, 1.5, (20, 3)), rng.uniform(-3, 3, 20)])
    b = np.column_stack([rng.uniform(0, 2, (30, 2)), rng.uniform(0, 1, 30),
                         rng.uniform(0.1, 1.5, (30, 3)), rng.uniform(-3, 3, 30)])
    np.testing.assert_allclose(box_iou(a, b), box_iou(b, a).T, atol=1e-12)
    np.testing.assert_array_equal(aabb_iou(a, b), aabb_iou(b, a).T)


def test_nms_keeps_the_expected_boxes_in_score_order():
    # 0 and 1 overlap with IoU 0.8 / 1.2 = 2/3; 2 stands apart.
    boxes = np.stack([cube(), cube(x=0.2), cube(x=5.0, y=5.0)])
    scores = np.array([0.9, 0.8, 0.85])
    assert nms(boxes, scores, 0.5).tolist() == [0, 2]
    assert nms(boxes, scores, 0.7).tolist() == [0, 2, 1]
    # Suppression needs IoU strictly above the threshold.
    assert nms(boxes, scores, 2.0 / 3.0 + 1e-9).tolist() == [0, 2, 1]
    assert nms(boxes, scores, 0.66).tolist() == [0, 2]
    assert nms(boxes, scores, 0.5, oriented=False).tolist() == [0, 2]


def test_nms_breaks_score_ties_by_lower_index():
    boxes = np.stack([cube(x=3.0), cube(), cube(x=0.1), cube(x=9.0)])
    assert nms(boxes, np.array([0.5, 0.7, 0.7, 0.5]), 0.5).tolist() == [1, 0, 3]


def test_oriented_and_axis_aligned_nms_differ_on_parallel_diagonal_bars():
    # Two 3 x 0.2 bars along the diagonal, 0.3 m apart side by side: they never touch, but
    # their axis-aligned hulls are almost the same square.
    yaw = math.pi / 4
    side = 0.3 * np.array([-math.sin(yaw), math.cos(yaw)])
    boxes = np.stack([cube(size=(3.0, 0.2, 1.0), yaw=yaw),
                      cube(*side, size=(3.0, 0.2, 1.0), yaw=yaw)])
    assert box_iou(boxes[:1], boxes[1:])[0, 0] == 0.0
    assert aabb_iou(boxes[:1], boxes[1:])[0, 0] > 0.5
    scores = np.array([0.9, 0.8])
    assert nms(boxes, scores, 0.1).tolist() == [0, 1]
    assert nms(boxes, scores, 0.1, oriented=False).tolist() == [0]


def test_nms_matches_brute_force_greedy_on_random_proposals():
    rng = np.random.default_rng(11)
    boxes = np.column_stack([rng.uniform(0, 3, (128, 2)), rng.uniform(0.3, 1.0, 128),
                             rng.uniform(0.3, 1.5, (128, 3)), rng.uniform(-3, 3, 128)])
    scores = rng.random(128)
    for oriented, iou in ((True, box_iou(boxes, boxes)), (False, aabb_iou(boxes, boxes))):
        alive, expected = set(range(128)), []
        for k in np.argsort(-scores):
            if k in alive:
                expected.append(int(k))
                alive -= {j for j in alive if iou[k, j] > 0.25} | {k}
        assert nms(boxes, scores, 0.25, oriented=oriented).tolist() == expected


@pytest.mark.parametrize('bad', [np.zeros((2, 6)), np.full((1, 7), np.nan),
                                 np.array([[0, 0, 0, -1.0, 1, 1, 0]])])
def test_bad_boxes_raise(bad):
    with pytest.raises(ValueError, match='boxes|must have shape|a contain|a have'):
        box_iou(bad, cube())
    with pytest.raises(ValueError):
        aabb_iou(cube(), bad)


def test_bad_nms_arguments_raise():
    boxes = np.stack([cube(), cube(x=0.2)])
    with pytest.raises(ValueError, match='scores must have shape'):
        nms(boxes, np.array([0.5]), 0.5)
    with pytest.raises(ValueError, match='scores contain NaN'):
        nms(boxes, np.array([0.5, np.nan]), 0.5)
    with pytest.raises(ValueError, match='iou_threshold'):
        nms(boxes, np.array([0.5, 0.4]), 1.5)
    with pytest.raises(ValueError, match='iou_threshold'):
        nms(boxes, np.array([0.5, 0.4]), float('nan'))
    with pytest.raises(ValueError, match='iou_threshold must be a number'):
        check_iou_threshold('high')


def test_hull_extents_in_closed_form_equal_the_corners_min_and_max():
    rng = np.random.default_rng(3)
    boxes = np.concatenate([rng.uniform(-50, 50, (200, 3)), rng.uniform(0.0, 4.0, (200, 3)),
                            rng.uniform(-np.pi, np.pi, (200, 1))], axis=1)
    boxes[:4, 6] = [0.0, np.pi / 2, np.pi, -np.pi / 4]  # axis-aligned and diagonal turns
    corners = box_corners(boxes)
    low, high = _extents(boxes)
    np.testing.assert_allclose(low, corners.min(axis=1).T, rtol=0, atol=1e-12)
    np.testing.assert_allclose(high, corners.max(axis=1).T, rtol=0, atol=1e-12)


def test_floor_distances_take_the_xy_of_box_rows_and_points_alike():
    rows = np.array([[0.0, 0.0, 5.0, 1.0, 1.0, 1.0, 0.3], [3.0, 4.0, 0.0, 2.0, 2.0, 2.0, 0.0]])
    points = np.array([[3.0, 0.0], [0.0, 4.0]])
    np.testing.assert_allclose(floor_distances(rows, points), [[3.0, 4.0], [4.0, 3.0]])
    np.testing.assert_allclose(floor_distances(rows, rows), [[0.0, 5.0], [5.0, 0.0]])
    assert floor_distances(rows, points[:0]).shape == (2, 0)


def test_footprint_distances_ignore_height_and_follow_the_yaw():
    boxes = np.array([[0.0, 0.0, 2.0, 2.0, 1.0, 0.5, 0.0],  # 2 m along x, high up
                      [0.0, 0.0, 0.3, 2.0, 1.0, 0.5, np.pi / 2]])  # the same turned to lie along y
    np.testing.assert_allclose(footprint_distances(np.array([2.0, 0.0, 0.9]), boxes), [1.0, 1.5])
    np.testing.assert_allclose(footprint_distances(np.array([0.0, 1.5]), boxes), [1.0, 0.5])
    np.testing.assert_allclose(footprint_distances(np.array([0.9, 0.0]), boxes), [0.0, 0.4])
    many = footprint_distances(np.array([[2.0, 0.0, 0.9], [0.0, 1.5, 0.0], [0.9, 0.0, 5.0]]), boxes)
    np.testing.assert_allclose(many, [[1.0, 1.5], [1.0, 0.5], [0.0, 0.4]])
    corner = footprint_distances(np.array([[4.0, 4.5]]), boxes[:1])  # 3 m along, 4 m across
    np.testing.assert_allclose(corner, [[5.0]])
