"""What the node publishes on motion with no furniture: every box of every window it runs.

A clip scored as one window (training.phantoms) is what the model makes of it; the node instead
runs a window a second over a recording, from the first of min_window_s (10 s) to full ones of
window_s, and publishes each window's confirmed boxes (streaming.confirm) on p2r/layout. Offline
processing runs the same windows (bags.offline), so this counts, per recording, the boxes of
every maximum-likelihood layout the model gave and of every one published. Rates are per minute
of window (a window of 30 s with one box: 2 a minute), so they read as the clip rates do.
"""

from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields

from p2r_ros.bags.map_replay import record_windows
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.predictor import Predictor
from p2r_ros.streaming.confirm import Confirmation
from p2r_ros.streaming.params import make_confirm_settings


@dataclass
class WindowPhantoms:
    """The windows over some recordings: their seconds, and the boxes given and published."""

    recordings: int = 0
    seconds: float = 0.0         # of the recordings
    windows: int = 0
    window_seconds: float = 0.0  # summed over the windows (they overlap)
    given: int = 0               # boxes of the model's ML layouts
    published: int = 0           # of those, confirmed and shown on p2r/layout
    windows_published: int = 0   # windows that showed a box
    classes: Counter = field(default_factory=Counter)  # of the published boxes

    def per_minute(self, published: bool = True) -> float:
        """Boxes published (or given) per minute of window: each window counts as a clip of its span."""
        return (self.published if published else self.given) / max(self.window_seconds / 60.0, 1e-9)

    def __add__(self, other: 'WindowPhantoms') -> 'WindowPhantoms':
        """The counts of both sets of recordings together."""
        return WindowPhantoms(*(getattr(self, f.name) + getattr(other, f.name) for f in fields(self)))

    @property
    def share_published(self) -> float:
        """The share of windows that showed a box."""
        return self.windows_published / max(self.windows, 1)


def count_window_phantoms(predictor: Predictor, recordings: Iterable[Trajectory],
                          values: Mapping[str, object]) -> WindowPhantoms:
    """The boxes of every window offline processing runs over each recording with the node's
    parameter `values` (its window, rate, score threshold and confirmation; no samples drawn).
    """
    values = {**values, 'num_samples': 0}
    count = WindowPhantoms()
    for traj in recordings:
        windows, _ = record_windows(traj, predictor, values)
        confirmation = Confirmation(make_confirm_settings(values))  # the node's, one per recording
        times, stamps = traj.times_s, traj.timestamps_ns
        count.recordings += 1
        count.seconds += traj.duration_s
        for window in windows:
            span = int(stamps[window.first]), int(stamps[window.end - 1])
            shown = confirmation.confirm(window.prediction, *span).ml.boxes
            count.windows += 1
            count.window_seconds += float(times[window.end - 1] - times[window.first])
            count.given += len(window.prediction.ml)
            count.published += len(shown)
            count.windows_published += bool(shown)
            count.classes.update(b.label for b in shown)
    return count
