"""Layouts: the predicted furniture, as the API, the JSON files and the ROS markers carry it."""

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from p2r_ros.core.classes import CLASSES, class_index
from p2r_ros.core.files import atomic_output
from p2r_ros.core.geometry import check_boxes, wrap_angle


@dataclass(frozen=True)
class Box:
    """One detected object: class, confidence, and an oriented box in REP 103 metres."""

    label: str
    score: float
    center: tuple[float, float, float]
    size: tuple[float, float, float]  # length (along the box x axis), width, height
    yaw: float

    def as_array(self) -> np.ndarray:
        """The box as a geometry row [cx, cy, cz, l, w, h, yaw]."""
        return np.array([*self.center, *self.size, self.yaw])

    @classmethod
    def from_row(cls, label: str, score: float, row: np.ndarray) -> 'Box':
        """The box of a geometry row [cx, cy, cz, l, w, h, yaw] (as_array's inverse)."""
        values = row.tolist()
        return cls(label=label, score=score, center=tuple(values[:3]), size=tuple(values[3:6]),
                   yaw=float(values[6]))

    def to_dict(self) -> dict:
        """The JSON form of docs/ARCHITECTURE.md §4.3."""
        return {'label': self.label, 'score': round(self.score, 6),
                'center': [round(v, 6) for v in self.center],
                'size': [round(v, 6) for v in self.size], 'yaw': round(self.yaw, 6)}


@dataclass(frozen=True)
class Layout:
    """A set of boxes, sorted by score (descending), in a frame at a time."""

    boxes: tuple[Box, ...] = ()
    frame_id: str = 'world'
    stamp_ns: int = 0

    @classmethod
    def from_arrays(cls, boxes: np.ndarray, labels: Sequence[int], scores: Sequence[float],
                    frame_id: str = 'world', stamp_ns: int = 0) -> 'Layout':
        """Build from (N, 7) boxes, class ids and scores; sorts by score."""
        rows = check_boxes(boxes) if len(boxes) else np.zeros((0, 7))
        if not len(rows) == len(labels) == len(scores):
            raise ValueError(f'{len(rows)} boxes, {len(labels)} labels and {len(scores)} scores differ')
        scores = [float(v) for v in scores]
        order = sorted(range(len(rows)), key=lambda i: (-scores[i], i))
        values, yaws = rows.tolist(), wrap_angle(rows[:, 6]).tolist()
        return cls(tuple(Box(label=CLASSES[int(labels[i])], score=scores[i], center=tuple(values[i][:3]),
                             size=tuple(values[i][3:6]), yaw=yaws[i]) for i in order),
                   frame_id=frame_id, stamp_ns=int(stamp_ns))

    def __len__(self) -> int:
        return len(self.boxes)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(N, 7) boxes, (N,) class ids and (N,) scores."""
        if not self.boxes:
            return np.zeros((0, 7)), np.zeros(0, dtype=np.int64), np.zeros(0)
        # One array from the tuples, not one per box stacked: the scene map asks this of every
        # sampled layout of every window.
        return (np.array([(*b.center, *b.size, b.yaw) for b in self.boxes], dtype=np.float64),
                np.array([class_index(b.label) for b in self.boxes]),
                np.array([b.score for b in self.boxes]))


def _box_from_dict(data: dict) -> Box:
    try:
        box = Box(label=str(data['label']), score=float(data['score']),
                  center=tuple(float(v) for v in data['center']),
                  size=tuple(float(v) for v in data['size']), yaw=float(data['yaw']))
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f'malformed box {data!r}: {error}') from None
    class_index(box.label)
    if len(box.center) != 3 or len(box.size) != 3:
        raise ValueError(f'malformed box {data!r}: center and size need 3 values')
    return box


@dataclass(frozen=True)
class Prediction:
    """The maximum-likelihood layout and the sampled alternatives for one window."""

    ml: Layout
    samples: tuple[Layout, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict:
        """The JSON form of docs/ARCHITECTURE.md §4.3."""
        return {'frame_id': self.ml.frame_id, 'stamp_ns': self.ml.stamp_ns, 'classes': list(CLASSES),
                'ml': [b.to_dict() for b in self.ml.boxes],
                'samples': [[b.to_dict() for b in s.boxes] for s in self.samples]}

    @classmethod
    def from_dict(cls, data: dict) -> 'Prediction':
        """Parse the JSON form; a ValueError says what is malformed."""
        if not isinstance(data, dict) or 'ml' not in data:
            raise ValueError('a prediction needs an "ml" list of boxes')
        if list(data.get('classes', CLASSES)) != list(CLASSES):
            raise ValueError('the prediction was made with another class list')
        frame, stamp = str(data.get('frame_id', 'world')), int(data.get('stamp_ns', 0))
        ml = Layout(tuple(_box_from_dict(b) for b in data['ml']), frame, stamp)
        samples = tuple(Layout(tuple(_box_from_dict(b) for b in s), frame, stamp)
                        for s in data.get('samples', []))
        return cls(ml=ml, samples=samples)

    def write_json(self, path: str | Path, extra: Mapping[str, object] | None = None) -> None:
        """Write the JSON file atomically, with `extra` top-level keys beside the prediction's
        (the scene map of a recording: `from_dict` and older readers pass over them).
        """
        data = self.to_dict()
        data.update(extra or {})
        with atomic_output(path) as tmp:
            tmp.write_text(json.dumps(data, indent=1) + '\n')
