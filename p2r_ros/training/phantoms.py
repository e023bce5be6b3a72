"""Phantom furniture: boxes a predictor reports on motion that involves no furniture at all.

Real motion capture of people walking, squatting, lying on the floor or reaching up touches no
furniture, so every box the node would publish on it is a phantom: every box whose objectness
passes the publish threshold, whatever its score (objectness times class probability). Each clip
is one window, as Predictor.predict takes it (`p2r predict` refuses one under the node's 10 s, and
runs a longer one as one window up to 120 s); counts go per activity (the clip's `activity`
field) and overall, per clip and per minute of motion. The rate the model card reports and the
tests hold to is boxes per minute over all clips (target: at most 0.2). Clips are also grouped by
length: the node infers only on windows of at least its min_window_s (10 s), so a shorter clip is
a window it never publishes for, and one the model, trained on windows of 10 s and more, sees
stretched in time.

What the node itself publishes, window after window over a recording, is counted by
bags.window_phantoms, on the short clips joined into recordings (training.joined_clips).
"""

from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from p2r_ros.inference.inputs import load_trajectory

ALL = 'all'
NODE_MIN_WINDOW_S = 10.0  # streaming.StreamSettings.min_window_s (a layer above; a test ties them)
LONG = 'clips of 10 s or more'
SHORT = 'clips under 10 s'


@dataclass
class PhantomCount:
    """Clips, seconds and phantom boxes per activity ('all' for the whole set), and their classes."""

    clips: Counter = field(default_factory=Counter)
    seconds: Counter = field(default_factory=Counter)
    boxes: Counter = field(default_factory=Counter)
    classes: Counter = field(default_factory=Counter)

    def per_minute(self, activity: str = ALL) -> float:
        """Phantom boxes per minute of motion."""
        return self.boxes[activity] / max(self.seconds[activity] / 60.0, 1e-9)

    def per_clip(self, activity: str = ALL) -> float:
        """Phantom boxes per clip."""
        return self.boxes[activity] / max(self.clips[activity], 1)

    @property
    def activities(self) -> list[str]:
        """The activities seen, sorted, with 'all' last."""
        return sorted(self.clips, key=lambda a: (a in (ALL, LONG, SHORT), a == ALL, a))


def clip_activity(path: Path) -> str:
    """The `activity` field of a clip .npz, or 'unknown'."""
    with np.load(path, allow_pickle=False) as archive:
        return str(archive['activity']) if 'activity' in archive.files else 'unknown'


def count_phantoms(predictor: object, paths: Iterable[Path], threshold: float = 0.5) -> PhantomCount:
    """The boxes `predictor` (a Predictor or the SeatRule) publishes on each clip at `threshold`
    (the model's objectness threshold; the rule's own score, 0 for all its boxes).
    """
    count = PhantomCount()
    for path in paths:
        traj = load_trajectory(path)
        found = predictor.predict(traj, threshold=threshold).boxes
        count.classes.update(b.label for b in found)
        length = LONG if traj.duration_s >= NODE_MIN_WINDOW_S else SHORT
        for group in (clip_activity(path), length, ALL):
            count.clips[group] += 1
            count.seconds[group] += traj.duration_s
            count.boxes[group] += len(found)
    return count
