"""Point-set operations on votes, in plain batched PyTorch so that P2R-Net runs on any device.

The official code runs these as custom CUDA ops; here they are deterministic, so that the same
votes always give the same clusters in the same order, and proposal slot k is the same cluster
in every hypothesis drawn from one encoding.

Departs from the official code (docs/DEPARTURES.md): furthest point sampling skips no points near
the origin (a quirk of the CUDA op) and starts at index 0.
"""

import math

import torch


def furthest_point_sample(points: torch.Tensor, n: int) -> torch.Tensor:
    """(B, n) indices of n points picked greedily furthest from those already picked.

    Starts at index 0 and breaks ties towards the lower index, so the same points always give
    the same picks in the same order: proposal slot k is the same cluster in every hypothesis.
    """
    if points.ndim != 3:
        raise ValueError(f'points must have shape (B, N, D), got {tuple(points.shape)}')
    b, count, _ = points.shape
    if not 1 <= n <= count:
        raise ValueError(f'cannot pick {n} points out of {count}')
    picked = torch.zeros(b, n, dtype=torch.long, device=points.device)
    nearest = torch.full((b, count), math.inf, dtype=points.dtype, device=points.device)
    rows = torch.arange(b, device=points.device)
    last = torch.zeros(b, dtype=torch.long, device=points.device)
    for i in range(1, n):
        d = (points - points[rows, last][:, None]).square().sum(-1)
        nearest = torch.minimum(nearest, d)
        last = nearest.argmax(dim=1)
        picked[:, i] = last
    return picked


def _check_ball(points: torch.Tensor, centres: torch.Tensor, radius: float) -> None:
    if points.ndim != 3 or centres.ndim != 3 or points.shape[0] != centres.shape[0]:
        raise ValueError(f'points (B, N, D) and centres (B, S, D) must share B, got '
                         f'{tuple(points.shape)} and {tuple(centres.shape)}')
    if radius <= 0:
        raise ValueError(f'radius must be positive, got {radius}')


def _check_nsample(nsample: int) -> None:
    if nsample < 1:
        raise ValueError(f'nsample must be positive, got {nsample}')


def _in_ball(points: torch.Tensor, centres: torch.Tensor, radius: float) -> torch.Tensor:
    """(B, S, N) bool: point n counts for centre s when its squared distance is strictly below
    radius^2; the one rule of ball_query and ball_centroids.
    """
    return torch.cdist(centres, points).square() < radius * radius


def _first_hits(inside: torch.Tensor, nsample: int) -> torch.Tensor:
    """ball_query's groups from its (B, S, N) in-ball mask."""
    count = inside.shape[-1]
    order = torch.arange(count, device=inside.device).expand_as(inside)
    keys = torch.where(inside, order, count)
    first = keys.topk(min(nsample, count), dim=-1, largest=False, sorted=True).values
    if nsample > count:
        first = torch.cat([first, first.new_full((*first.shape[:2], nsample - count), count)], -1)
    head = first[..., :1]
    head = torch.where(head == count, 0, head)
    return torch.where(first == count, head, first)


def _centroids(points: torch.Tensor, inside: torch.Tensor) -> torch.Tensor:
    """ball_centroids from its (B, S, N) in-ball mask."""
    weights = inside.to(points.dtype)
    return (weights @ points) / weights.sum(-1, keepdim=True).clamp(min=1.0)


def ball_query(points: torch.Tensor, centres: torch.Tensor, radius: float,
               nsample: int) -> torch.Tensor:
    """(B, S, nsample) indices of the first nsample points (in index order) within radius.

    A point counts when its squared distance is strictly below radius^2. Groups with fewer hits
    repeat their first hit; a centre with no point in range (not one of the points) gets index 0.
    """
    _check_ball(points, centres, radius)
    _check_nsample(nsample)
    return _first_hits(_in_ball(points, centres, radius), nsample)


def ball_centroids(points: torch.Tensor, centres: torch.Tensor, radius: float) -> torch.Tensor:
    """(B, S, D) mean of all points strictly within radius of each centre (B, S, D).

    A centre with no point in range gets the origin; P2R-Net's centres are points themselves, so
    each counts at least itself. Differentiable in points; which points count is not.
    """
    _check_ball(points, centres, radius)
    return _centroids(points, _in_ball(points, centres, radius))


def ball_groups(points: torch.Tensor, centres: torch.Tensor, radius: float,
                nsample: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(ball_query, ball_centroids) of the same balls, from one distance computation."""
    _check_ball(points, centres, radius)
    _check_nsample(nsample)
    with torch.no_grad():
        inside = _in_ball(points, centres, radius)
        groups = _first_hits(inside, nsample)
    return groups, _centroids(points, inside)


def gather(values: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """Rows of values (B, N, ...) at index (B, ...): (B, *index.shape[1:], ...)."""
    rows = torch.arange(values.shape[0], device=values.device).view(-1, *[1] * (index.ndim - 1))
    return values[rows, index]
