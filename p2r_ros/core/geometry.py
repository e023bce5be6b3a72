"""Oriented 3D boxes: the one box layout of p2r_ros, and the geometry built on it.

A box is a row [cx, cy, cz, length, width, height, yaw] in REP 103 metres: the centre of the box
middle, its extent along its own x axis (length), y axis (width) and z (height), and the rotation
of its x axis about +z, wrapped to (-pi, pi]. Boxes only ever rotate about the vertical, which is
what furniture does and what lets IoU split into a bird's-eye polygon times a vertical overlap:
box_iou is exact (GEOS polygon clipping), aabb_iou is the cheaper hull IoU the official NMS uses,
and nms suppresses with either.
"""

import math

import numpy as np
import shapely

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


def wrap_yaw(angle: float) -> float:
    """wrap_angle of one float, in plain Python: the same (-pi, pi] value without numpy's cost for
    a scalar (the scene map pays it for every box it fuses).
    """
    wrapped = (angle + math.pi) % (2.0 * math.pi) - math.pi
    return math.pi if wrapped == -math.pi else wrapped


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
    """(P, N) mask: point p lies in box n grown by `margin` on every half-extent.

    Axis by axis on (P, N) planes rather than through points_to_box_frames' (P, N, 3) stack: the
    decoder's far-box test runs this on a window's root positions (one per model frame) against a
    few hundred candidate boxes, and the planes are about four times faster.
    """
    p = check_points(points)
    b = check_boxes(boxes)
    half = b[:, SIZE] / 2.0 + margin
    dx, dy = p[:, 0, None] - b[None, :, 0], p[:, 1, None] - b[None, :, 1]
    c, s = np.cos(b[:, YAW]), np.sin(b[:, YAW])
    inside = np.abs(p[:, 2, None] - b[None, :, 2]) <= half[:, 2]
    inside &= np.abs(dx * c + dy * s) <= half[:, 0]
    inside &= np.abs(dy * c - dx * s) <= half[:, 1]
    return inside


def boxes_near_points(points: np.ndarray, boxes: np.ndarray, margin: float = 0.0,
                      stride: int = 8) -> np.ndarray:
    """(N,) mask: some point lies in box n grown by `margin`; points_in_boxes(...).any(axis=0).

    Every `stride`-th point is tested first, and only the boxes none of those reach are tested
    against the rest: the decoder asks this of every window's root positions and a few hundred
    candidates, most of which an early point already settles (about 8x less work).
    """
    p = check_points(points)
    near = points_in_boxes(p[::stride], boxes, margin).any(axis=0)
    open_ = np.flatnonzero(~near)
    if len(open_) and stride > 1:
        near[open_] = points_in_boxes(p, check_boxes(boxes)[open_], margin).any(axis=0)
    return near


def distance_to_boxes(points: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(P, N) Euclidean distance from each point to each solid box (0 inside)."""
    local = points_to_box_frames(points, boxes)
    half = check_boxes(boxes)[None, :, SIZE] / 2.0
    outside = np.maximum(np.abs(local) - half, 0.0)
    return np.linalg.norm(outside, axis=-1)


def floor_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) distances on the floor between the xy of a (N, >= 2) and b (M, >= 2), box rows or
    points: the values of np.linalg.norm over their xy differences, one plane per coordinate (a
    reduction over a last axis of two costs three times as much, on every window of a stream).
    """
    dx = a[:, 0, None] - b[None, :, 0]
    dy = a[:, 1, None] - b[None, :, 1]
    return np.sqrt(dx * dx + dy * dy)


def footprint_distances(points: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Horizontal distance from xy points to each box's (N, 7) footprint, 0 inside it: (N,) for
    one point (x, y[, z]), (P, N) for points (P, 2 or 3); heights play no part.
    """
    p = np.asarray(points, dtype=np.float64)
    xy = p[..., :2].reshape(-1, 2)
    b = check_boxes(boxes)
    d = xy[:, None, :] - b[None, :, :2]
    c, s = np.cos(b[:, YAW]), np.sin(b[:, YAW])
    along = np.abs(d[..., 0] * c + d[..., 1] * s) - b[:, 3] / 2.0
    across = np.abs(d[..., 1] * c - d[..., 0] * s) - b[:, 4] / 2.0
    out = np.hypot(np.maximum(along, 0.0), np.maximum(across, 0.0))
    return out[0] if p.ndim == 1 else out


def path_crosses_footprints(path: np.ndarray, boxes: np.ndarray,
                            walked: np.ndarray | None = None) -> np.ndarray:
    """(N,) mask: the polyline through the points of path (T, 3) passes over box n's footprint
    (its bird's-eye rectangle; heights play no part).

    walked (T,) bool keeps only the pieces of the path between consecutive points that are both
    True (and a True point on its own); None keeps it all. A path of one point stays there.
    """
    p = check_points(path, 'path')
    b = check_boxes(boxes)
    keep = np.ones(len(p), dtype=bool) if walked is None else np.asarray(walked, dtype=bool)
    if keep.shape != (len(p),):
        raise ValueError(f'walked must have shape ({len(p)},), got {keep.shape}')
    if not len(b) or not keep.any():
        return np.zeros(len(b), dtype=bool)
    edges = np.flatnonzero(np.diff(np.r_[0, keep.astype(np.int8), 0]))
    pieces = [p[start:stop, :2] for start, stop in zip(edges[::2], edges[1::2], strict=True)]
    lines = [shapely.linestrings(xy) if len(xy) > 1 else shapely.points(xy[0]) for xy in pieces]
    return shapely.intersects(shapely.geometrycollections(lines), shapely.polygons(bev_corners(b)))


def check_iou_threshold(value: float, name: str = 'iou_threshold') -> float:
    """An IoU threshold as a float in [0, 1]; anything else is a caller's mistake worth naming."""
    try:
        thr = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number in [0, 1], got {value!r}') from None
    if not 0.0 <= thr <= 1.0:
        raise ValueError(f'{name} must be in [0, 1], got {value!r}')
    return thr


def _volumes(boxes: np.ndarray) -> np.ndarray:
    return boxes[:, SIZE].prod(axis=1)


def _extents(boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3, N) lower and upper corners of each rotated box's axis-aligned hull, axis first.

    In closed form: a box turned by yaw reaches |cos| l/2 + |sin| w/2 along x and
    |sin| l/2 + |cos| w/2 along y from its centre, which is where its corners' min and max are.
    """
    c, s = np.abs(np.cos(boxes[:, YAW])), np.abs(np.sin(boxes[:, YAW]))
    half_l, half_w, half_h = boxes[:, 3] / 2.0, boxes[:, 4] / 2.0, boxes[:, 5] / 2.0
    reach = np.stack([c * half_l + s * half_w, s * half_l + c * half_w, half_h])
    centre = boxes[:, CENTER].T
    return centre - reach, centre + reach


def _hull_overlap(ext_a: tuple[np.ndarray, np.ndarray],
                  ext_b: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """(3, N, M) overlap lengths of two sets of axis-aligned hulls along x, y and z.

    The axis comes first so that numpy's inner loops run over boxes, not over three coordinates.
    """
    overlap = (np.minimum(ext_a[1][:, :, None], ext_b[1][:, None])
               - np.maximum(ext_a[0][:, :, None], ext_b[0][:, None]))
    return np.maximum(overlap, 0.0, out=overlap)


def _iou_from_overlap(inter: np.ndarray, vol_a: np.ndarray, vol_b: np.ndarray,
                      valid: np.ndarray) -> np.ndarray:
    """Intersection over union where `valid`, else 0; never divides by zero, never NaN."""
    union = vol_a + vol_b - inter
    out = np.zeros(np.broadcast(inter, union, valid).shape)
    np.divide(inter, union, out=out, where=valid)
    return np.clip(out, 0.0, 1.0)


def _footprint_overlap(a: np.ndarray, footprint_b: np.ndarray) -> np.ndarray:
    """(K,) footprint overlap areas of boxes a (K, 7), of positive area, with footprints (K, 4, 2).

    Each footprint is mapped affinely into its a box's frame scaled to the unit square, so that
    every pair clips against the same rectangle: GEOS's rectangle clipper is about five times
    faster than its general overlay, and the local frame keeps far-from-origin scenes accurate.
    """
    d = footprint_b - a[:, None, :2]
    c, s = np.cos(a[:, YAW])[:, None], np.sin(a[:, YAW])[:, None]
    length, width = a[:, 3], a[:, 4]
    x = (d[..., 0] * c + d[..., 1] * s) / length[:, None]
    y = (-d[..., 0] * s + d[..., 1] * c) / width[:, None]
    clipped = shapely.clip_by_rect(shapely.polygons(np.stack([x, y], -1)), -0.5, -0.5, 0.5, 0.5)
    return shapely.area(clipped) * length * width


def _exact_pair_iou(a: np.ndarray, b: np.ndarray, footprint_b: np.ndarray) -> np.ndarray:
    """(K,) oriented IoU of row pairs a[k], b[k] (K, 7), every box of positive volume.

    footprint_b is bev_corners(b), passed in so that callers reuse it. Clipped areas and l*w*h
    volumes agree only to rounding, so a perfect overlap could land just off 1: the clip in
    _iou_from_overlap catches an overshoot, and bit-identical boxes are set to exactly 1 so that
    a box always matches its own copy.
    """
    bottom = np.maximum(a[:, 2] - a[:, 5] / 2.0, b[:, 2] - b[:, 5] / 2.0)
    top = np.minimum(a[:, 2] + a[:, 5] / 2.0, b[:, 2] + b[:, 5] / 2.0)
    inter = _footprint_overlap(a, footprint_b) * np.clip(top - bottom, 0.0, None)
    iou = _iou_from_overlap(inter, _volumes(a), _volumes(b), np.ones(len(a), bool))
    iou[(a == b).all(axis=1)] = 1.0
    return iou


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) exact 3D IoU of yaw-rotated boxes: footprint-polygon overlap times height overlap.

    Only pairs whose axis-aligned hulls overlap reach the polygon clipper, so sparse scenes cost
    little. A box of zero volume has IoU 0 with everything, itself included: its overlap with
    anything is measure-zero, so 0/0 is read as "no match" rather than NaN, and a degenerate
    prediction can never count as a hit. Bit-identical boxes of positive volume give exactly 1.
    """
    a = check_boxes(a, 'a')
    b = check_boxes(b, 'b')
    out = np.zeros((len(a), len(b)))
    if out.size == 0:
        return out
    dx, dy, dz = _hull_overlap(_extents(a), _extents(b))
    touching = dx * dy * dz > 0.0
    positive = (_volumes(a)[:, None] > 0.0) & (_volumes(b)[None] > 0.0)
    i, j = np.nonzero(touching & positive)
    out[i, j] = _exact_pair_iou(a[i], b[j], bev_corners(b)[j])
    return out


def pair_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(K,) exact 3D IoU of row pairs a[k], b[k] (K, 7): box_iou's values for chosen pairs only,
    for callers that have already narrowed N x M pairs down to a few candidates.
    """
    a = check_boxes(a, 'a')
    b = check_boxes(b, 'b')
    if len(a) != len(b):
        raise ValueError(f'pair_iou needs as many boxes in a as in b, got {len(a)} and {len(b)}')
    (lo_a, hi_a), (lo_b, hi_b) = _extents(a), _extents(b)
    touching = (np.minimum(hi_a, hi_b) - np.maximum(lo_a, lo_b) > 0.0).all(axis=0)
    live = touching & (_volumes(a) > 0.0) & (_volumes(b) > 0.0)
    out = np.zeros(len(a))
    if live.any():
        out[live] = _exact_pair_iou(a[live], b[live], bev_corners(b[live]))
    return out


def aabb_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) IoU of the axis-aligned hulls of rotated boxes, as the official class-agnostic NMS.

    A box of zero volume gives 0 here too, even when rotating it makes its hull non-degenerate,
    so that both IoUs agree on what a degenerate box is.
    """
    same = a is b  # NMS compares a set with itself: one set of hulls
    a = check_boxes(a, 'a')
    b = a if same else check_boxes(b, 'b')
    ext_a = _extents(a)
    ext_b = ext_a if same else _extents(b)
    dx, dy, dz = _hull_overlap(ext_a, ext_b)
    inter = dx * dy * dz
    hull_a = (ext_a[1] - ext_a[0]).prod(axis=0)[:, None]
    hull_b = (ext_b[1] - ext_b[0]).prod(axis=0)[None]
    valid = (_volumes(a)[:, None] > 0.0) & (_volumes(b)[None] > 0.0)
    return _iou_from_overlap(inter, hull_a, hull_b, valid)


def _oriented_iou_bound(boxes: np.ndarray) -> np.ndarray:
    """(N, N) cheap upper bound on box_iou(boxes, boxes), 0 wherever box_iou is 0.

    The intersection is at most the smaller footprint, and at most the hulls' footprint overlap,
    times the height overlap; IoU grows with the intersection, so that bound caps it.
    """
    extents = _extents(boxes)
    dx, dy, dz = _hull_overlap(extents, extents)
    area = boxes[:, 3] * boxes[:, 4]
    footprint = np.minimum(np.minimum(area[:, None], area[None]), dx * dy)
    vol = _volumes(boxes)
    valid = (vol[:, None] > 0.0) & (vol[None] > 0.0)
    return _iou_from_overlap(footprint * dz, vol[:, None], vol[None], valid)


def nms(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float,
        oriented: bool = True) -> np.ndarray:
    """Greedy non-maximum suppression; kept indices, highest score first, ties to the lower index.

    A box is suppressed by a kept one when their IoU is strictly greater than iou_threshold.
    oriented=False uses aabb_iou, which is what the official evaluation does (at 0.1). With the
    oriented IoU the polygon clipper only runs for boxes still alive whose pair passes a cheap
    bound, which keeps 128 dense proposals at a few milliseconds.
    """
    b = check_boxes(boxes)
    s = np.asarray(scores, dtype=np.float64)
    if s.shape != (len(b),):
        raise ValueError(f'scores must have shape ({len(b)},), got {np.shape(scores)}')
    if not np.isfinite(s).all():
        raise ValueError('scores contain NaN or infinite values')
    thr = check_iou_threshold(iou_threshold)
    may_overlap = (_oriented_iou_bound(b) if oriented else aabb_iou(b, b)) > thr
    footprint = bev_corners(b) if oriented else None
    alive = np.ones(len(b), dtype=bool)
    keep = []
    for k in np.argsort(-s, kind='stable'):
        if not alive[k]:
            continue
        keep.append(k)
        alive[k] = False
        victims = np.flatnonzero(alive & may_overlap[k])
        if oriented and len(victims):
            iou = _exact_pair_iou(b[[k] * len(victims)], b[victims], footprint[victims])
            victims = victims[iou > thr]
        alive[victims] = False
    return np.asarray(keep, dtype=np.int64)
