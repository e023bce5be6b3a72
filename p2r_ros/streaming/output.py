"""What is on display: p2r/layout and p2r/layout_samples per window, p2r/scene for the scene map.

The live node and offline bag processing show the same markers in the same order, so one object
per display decides them: each prediction replaces the previous one slot by slot (MarkerSlots
DELETEs exactly the boxes that vanished), and a stale input deletes what is shown, once. A box is
shown once the windows before it gave it too (streaming.confirm). The scene map outlives windows
and silences, so its display is another object: every window goes into the map as the model gave
it (the map asks for support of its own), and the map's shown objects go out, each in its own
namespace, with DELETEs for the refuted. Where the bytes go is the caller's: the node hands over
its publishers, offline processing its bag writer.
"""

from collections.abc import Callable
from dataclasses import replace

from p2r_ros.core.layout import Prediction
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.messages.markers import (
    MarkerSlots,
    MarkerStyle,
    layout_markers,
    sample_markers,
    scene_markers,
    serialize_markers,
)
from p2r_ros.messages.topics import LAYOUT_TOPIC, SAMPLES_TOPIC, SCENE_TOPIC
from p2r_ros.streaming.confirm import Confirmation, ConfirmSettings
from p2r_ros.streaming.errors import MapError
from p2r_ros.streaming.scene_map import MapUpdate, SceneMap

# Receives one serialised visualization_msgs/MarkerArray and the (relative) topic it belongs on.
MarkerSink = Callable[[str, bytes], None]


class LayoutOutput:
    """Turns predictions into marker updates on the two layout topics and remembers what is shown.

    `output_frame` ('' = the window's own frame), `style` and `confirmation.settings` may be
    replaced at any time; the next update uses them.
    """

    def __init__(self, send: MarkerSink, style: MarkerStyle, output_frame: str = '',
                 confirm: ConfirmSettings | None = None) -> None:
        self.send = send
        self.style = style
        self.output_frame = output_frame
        self.confirmation = Confirmation(confirm)
        self._ml_slots, self._sample_slots = MarkerSlots(), MarkerSlots()
        self._shown: tuple[str, int] | None = None  # frame and stamp of the layouts on display
        self.published = 0      # layouts sent
        self.stale_clears = 0   # times the display was deleted because the input went silent

    @property
    def showing(self) -> bool:
        """Whether some layout is on display."""
        return self._shown is not None

    def publish(self, prediction: Prediction, window: Trajectory, with_samples: bool) -> Prediction:
        """Show a window's prediction, its confirmed boxes, in the window's frame (or output_frame)
        and at the stamp of its newest pose, so that consumers line the boxes up with the poses
        they came from. Returns what is shown.
        """
        stamp = int(window.timestamps_ns[-1])
        prediction = self.confirmation.confirm(prediction, int(window.timestamps_ns[0]), stamp)
        frame = self.output_frame or window.frame_id
        self.send(LAYOUT_TOPIC, serialize_markers(
            self._ml_slots.update(layout_markers(prediction.ml, self.style)), frame, stamp))
        if with_samples:
            self.send(SAMPLES_TOPIC, serialize_markers(
                self._sample_slots.update(sample_markers(prediction.samples, self.style)), frame, stamp))
        self._shown = (frame, stamp)
        self.published += 1
        return prediction

    def clear_stale(self) -> bool:
        """Delete the layouts on display, once: nothing supports them any more. False if none were."""
        self.confirmation.clear()
        if self._shown is None:
            return False
        frame, stamp = self._shown
        self.send(LAYOUT_TOPIC, serialize_markers(self._ml_slots.clear(), frame, stamp))
        self.send(SAMPLES_TOPIC, serialize_markers(self._sample_slots.clear(), frame, stamp))
        self._shown = None
        self.stale_clears += 1
        return True


class SceneOutput:
    """Feeds each window into a scene map and shows the map's believed objects on p2r/scene.

    Each message holds every shown object (so a late subscriber of the latched topic has the whole
    map) and DELETEs the namespaces of objects refuted or fallen below publish_above since the last.
    `scene`, `style` and `output_frame` may be replaced at any time; the next message uses them.
    """

    def __init__(self, scene: SceneMap, send: MarkerSink, style: MarkerStyle, output_frame: str = '') -> None:
        self.scene = scene
        self.send = send
        self.style = style
        self.output_frame = output_frame
        self._slots = MarkerSlots()
        self._frame: str | None = None  # the frame of the last message, for DELETEs after a clear
        self.errors = 0                 # windows the map refused (another frame)
        self.last_error: MapError | None = None

    def take(self, prediction: Prediction, window: Trajectory) -> MapUpdate | None:
        """One window into the map, then the map on display; None (counted, `last_error` says
        why) when the map refuses the window.
        """
        try:
            update = self.scene.update(prediction, window)
        except MapError as error:
            self.errors += 1
            self.last_error = error
            return None
        self.show()
        return update

    def show(self) -> None:
        """Publish the map as it is now (after a load or a clear too); nothing while nothing was
        ever shown and there is no frame to show it in.
        """
        frame = self.output_frame or self.scene.frame_id or self._frame
        if frame is None:
            return
        shown = {o.id: replace(o.box, score=o.belief) for o in self.scene.shown()}
        markers = self._slots.update(scene_markers(shown, self.style))
        self.send(SCENE_TOPIC, serialize_markers(markers, frame, self.scene.stamp_ns))
        self._frame = frame
