"""Confirmation: a window's box is published once a window before it gave it too.

The node runs a window a second, and consecutive windows share all but a second of their poses,
so an object the person uses is boxed window after window. A box that one window gives and the
windows just before did not is mostly the model reacting to the newest second alone: on real
motion with no furniture, a crouch to put something on the floor draws a cabinet in the window
that ends in it and none in the next. Publishing a box only when one of the `windows` windows
before gave one of its class with the centre within `distance_m` on the floor costs a used object
one tick of delay and keeps these flickers off p2r/layout; asking one of two rather than the one
before keeps a used object through a window that missed it (docs/NODE.md has the measured trade).

The windows compared are the model's own layouts, before this test: a confirmed box never needs
its own earlier publication. A window counts only if it shares poses with the new one (it ended
after the new one began) and is in the same frame, so a window started afresh (after a pause in
the input, a time jump or a new frame) starts confirmation afresh too, at any inference rate.
The sampled layouts' boxes pass the same test against the earlier maximum-likelihood layouts.
"""

from collections import deque
from dataclasses import dataclass

import numpy as np

from p2r_ros.core.checks import require_count
from p2r_ros.core.geometry import floor_distances
from p2r_ros.core.layout import Layout, Prediction


@dataclass(frozen=True)
class ConfirmSettings:
    """How many earlier windows must hold a box before it is published, and what holds it."""

    windows: int = 2          # one of this many windows before must hold it; 0: every box as given
    distance_m: float = 0.5   # the same class with its centre this close on the floor

    def __post_init__(self) -> None:
        require_count(self.windows, 'confirm windows', minimum=0)
        if not np.isfinite(self.distance_m) or self.distance_m < 0:
            raise ValueError(f'confirm distance_m must be a finite number >= 0, got {self.distance_m!r}')


@dataclass(frozen=True)
class _Seen:
    """One earlier window's ML layout: its frame, newest pose, box centres on the floor, classes."""

    frame_id: str
    last_ns: int
    xy: np.ndarray      # (N, 2)
    labels: np.ndarray  # (N,)


class Confirmation:
    """Filters each window's prediction by the windows before it; see the module docstring.

    `settings` may be replaced at any time; the next window uses them.
    """

    def __init__(self, settings: ConfirmSettings | None = None) -> None:
        self.settings = settings or ConfirmSettings()
        self._seen: deque[_Seen] = deque()
        self.held_back = 0  # boxes of ML layouts not published for want of confirmation

    def clear(self) -> None:
        """Forget the earlier windows (the input went stale or the window was reset)."""
        self._seen.clear()

    def confirm(self, prediction: Prediction, first_ns: int, last_ns: int) -> Prediction:
        """The prediction of the window of poses stamped first_ns to last_ns, with only its
        confirmed boxes; then the window is remembered as it came.
        """
        settings, ml = self.settings, prediction.ml
        earlier = [seen for seen in list(self._seen)[-settings.windows:]
                   if seen.frame_id == ml.frame_id and first_ns <= seen.last_ns <= last_ns]
        if settings.windows:
            shown = Prediction(ml=self._kept(ml, earlier),
                               samples=tuple(self._kept(s, earlier) for s in prediction.samples))
            self.held_back += len(ml) - len(shown.ml)
        else:
            shown = prediction
        rows, labels, _ = ml.arrays()
        self._seen.append(_Seen(ml.frame_id, last_ns, rows[:, :2], labels))
        while len(self._seen) > max(settings.windows, 1):
            self._seen.popleft()
        return shown

    def _kept(self, layout: Layout, earlier: list[_Seen]) -> Layout:
        """The layout's boxes that one of the earlier windows holds."""
        rows, labels, _ = layout.arrays()
        keep = np.zeros(len(rows), bool)
        for seen in earlier:
            near = floor_distances(rows, seen.xy) <= self.settings.distance_m
            keep |= ((labels[:, None] == seen.labels[None]) & near).any(axis=1)
        return Layout(tuple(b for b, k in zip(layout.boxes, keep.tolist(), strict=True) if k),
                      layout.frame_id, layout.stamp_ns)
