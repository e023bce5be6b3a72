"""Oriented 3D boxes: the one box layout of p2r_ros, and the geometry built on it.

A box is a row [cx, cy, cz, length, width, height, yaw] in REP 103 metres: the centre of the box
middle, its extent along its own x axis (length), y axis (width) and z (height), and the rotation of
its x axis about +z, wrapped to (-pi, pi]. Boxes only ever rotate about the vertical, which is what
furniture does and what lets IoU split into a bird's-eye polygon times a vertical overlap.
"""

import numpy as np

BOX_DIM = 7
CENTER = slice(0, 3)
SIZE = slice(3, 6)
YAW = 6

# Corner signs along (x, y, z) in the box frame: the bottom face counter-clockwise seen from above,
# starting at (-l/2, -w/2), then the top face in the same order.
_CORNER_SIGNS = np.array([
    [-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1],
    [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1],
], dtype=np.float64) / 2.0


def check_boxes(boxes: np.ndarray, name: str = 'boxes') -> np.ndarray:
    """Return boxes as a float64 (N, 7) array, or raise a ValueError that says what is wrong."""
    arr = np.asarray(boxes, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] == BOX_DIM:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != BOX_DIM:
        raise ValueError(f'{name} must have shape (N, {BOX_DIM}), got {np.shape(boxes)}')
    if not np.isfinite(arr).all():
        raise ValueError(f'{name} contain NaN or infinite values')
    if (arr[:, SIZE] < 0).any():
        raise ValueError(f'{name} have negative sizes')
    return arr


def check_points(points: np.ndarray, name: str = 'points') -> np.ndarray:
    """Return points as a float64 (P, 3) array, or raise a ValueError that says what is wrong."""
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] == 3:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f'{name} must have shape (P, 3), got {np.shape(points)}')
    if not np.isfinite(arr).all():
        raise ValueError(f'{name} contain NaN or infinite values')
    return arr


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Wrap angles to (-pi, pi]."""
    wrapped = np.mod(np.asarray(angle, dtype=np.float64) + np.pi, 2.0 * np.pi) - np.pi
    return np.where(wrapped == -np.pi, np.pi, wrapped)


def yaw_rotation(yaw: np.ndarray) -> np.ndarray:
    """(..., 2, 2) matrices that rotate box-frame xy into the world by yaw."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def box_corners(boxes: np.ndarray) -> np.ndarray:
    """(N, 8, 3) corners in the order of _CORNER_SIGNS."""
    b = check_boxes(boxes)
    local = _CORNER_SIGNS[None] * b[:, None, SIZE]
    xy = np.einsum('nij,nkj->nki', yaw_rotation(b[:, YAW]), local[..., :2])
    return np.concatenate([xy, local[..., 2:]], axis=-1) + b[:, None, CENTER]


def bev_corners(boxes: np.ndarray) -> np.ndarray:
    """(N, 4, 2) footprint corners, counter-clockwise seen from above."""
    return box_corners(boxes)[:, :4, :2]


def points_to_box_frames(points: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(P, N, 3) coordinates of every point in every box's own frame (origin at the box centre)."""
    p = check_points(points)
    b = check_boxes(boxes)
    d = p[:, None, :] - b[None, :, CENTER]
    c, s = np.cos(b[:, YAW]), np.sin(b[:, YAW])
    x = d[..., 0] * c + d[..., 1] * s
    y = -d[..., 0] * s + d[..., 1] * c
    return np.stack([x, y, d[..., 2]], axis=-1)


def points_in_boxes(points: np.ndarray, boxes: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """(P, N) mask: point p lies in box n grown by `margin` on every half-extent."""
    local = points_to_box_frames(points, boxes)
    half = check_boxes(boxes)[None, :, SIZE] / 2.0 + margin
    return (np.abs(local) <= half).all(axis=-1)


def distance_to_boxes(points: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(P, N) Euclidean distance from each point to each solid box (0 inside)."""
    local = points_to_box_frames(points, boxes)
    half = check_boxes(boxes)[None, :, SIZE] / 2.0
    outside = np.maximum(np.abs(local) - half, 0.0)
    return np.linalg.norm(outside, axis=-1)
