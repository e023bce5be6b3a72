"""A long recording's windows recorded once, and the scene map rebuilt from them at will.

Offline processing runs the model on every window and feeds the scene map as it goes; scoring
map settings that way would run the model again for each. Here the windows (which frames of the
recording each held) and their predictions are recorded once (record_windows), and replay feeds a
fresh SceneMap exactly what offline processing fed it: each window's prediction and poses. The
figures are training/scene_eval.py's.
"""

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from p2r_ros.bags.offline import process_trajectory
from p2r_ros.core.classes import class_index
from p2r_ros.core.layout import Prediction
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.predictor import Predictor
from p2r_ros.streaming.scene_map import MapObject, MapSettings, SceneMap
from p2r_ros.training.scene_eval import Snapshot


def object_arrays(objects: Sequence[MapObject]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(N, 7) boxes, (N,) class ids, (N,) beliefs and (N,) ids of map objects."""
    if not objects:
        return np.zeros((0, 7)), np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64)
    return (np.stack([o.box.as_array() for o in objects]), np.array([class_index(o.label) for o in objects]),
            np.array([o.belief for o in objects]), np.array([o.id for o in objects]))


@dataclass(frozen=True)
class RecordedWindow:
    """One tick of offline processing: the frames [first, end) of its window and its prediction."""

    first: int
    end: int
    prediction: Prediction


class _WindowRecorder:
    """A Predictor that notes which frames of the recording each window it predicts holds."""

    def __init__(self, predictor: Predictor, stamps: np.ndarray) -> None:
        self._predictor, self._stamps = predictor, stamps
        self.spans: list[tuple[int, int]] = []

    def __getattr__(self, name: str) -> object:
        return getattr(self._predictor, name)

    def _note(self, window: Trajectory) -> None:
        first = int(np.searchsorted(self._stamps, window.timestamps_ns[0]))
        end = int(np.searchsorted(self._stamps, window.timestamps_ns[-1], side='right'))
        if end - first != len(window):
            raise RuntimeError('a window is not a run of the recording\'s frames')
        self.spans.append((first, end))

    def predict_many(self, trajs: Sequence[Trajectory], *args: object, **kwargs: object) -> list[Prediction]:
        """What offline processing calls for each batch of windows (streaming.stream.run_jobs)."""
        for window in trajs:
            self._note(window)
        return self._predictor.predict_many(trajs, *args, **kwargs)


def record_windows(traj: Trajectory, predictor: Predictor, values: Mapping[str, object]
                   ) -> tuple[list[RecordedWindow], SceneMap]:
    """Every window offline processing predicts over `traj` with the node's `values`, in order,
    and the map it built.
    """
    recorder = _WindowRecorder(predictor, traj.timestamps_ns)
    predictions: list[Prediction] = []
    result = process_trajectory(traj, recorder, values, progress=False,  # type: ignore[arg-type]
                                on_layout=lambda _at, prediction: predictions.append(prediction))
    windows = [RecordedWindow(first, end, p)
               for (first, end), p in zip(recorder.spans, predictions, strict=True)]
    return windows, result.map


def window_of(traj: Trajectory, first: int, end: int) -> Trajectory:
    """Frames [first, end) of a trajectory."""
    return Trajectory(traj.joints[first:end], traj.mask[first:end], traj.timestamps_ns[first:end],
                      traj.frame_id)


def replay(traj: Trajectory, windows: Sequence[RecordedWindow],
           settings: MapSettings) -> Iterator[tuple[SceneMap, RecordedWindow]]:
    """A fresh map fed the recorded windows in order; yields it after each window."""
    scene = SceneMap(settings)
    for window in windows:
        scene.update(window.prediction, window_of(traj, window.first, window.end))
        yield scene, window


def snapshot(scene: SceneMap, end: int) -> Snapshot:
    """Every object of the map now, after the window ending at frame `end`."""
    boxes, labels, beliefs, ids = object_arrays(scene.objects())
    return Snapshot(end, ids, boxes, labels, beliefs)
