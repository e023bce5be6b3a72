"""The data passed between the generator's stages: rooms, scripted interactions, recorded motion.

world (rooms.py, furniture.py) -> script (script.py) -> path (navigation.py) -> motion (motion.py)
-> validity checks and dataset samples (sequence.py, dataset.py). Each stage reads and writes only
these types, so a stage can be replaced without touching the others. All coordinates are REP 103
metres with the floor at z = 0; boxes use the layout of p2r_ros.core.geometry.
"""

from dataclasses import dataclass, field

import numpy as np

ROOM_KINDS: tuple[str, ...] = ('kitchen', 'living_room', 'bedroom', 'bathroom', 'office')


@dataclass(frozen=True)
class FurnitureItem:
    """One object in a room. `label` is a class of p2r_ros.core.classes or a clutter kind."""

    label: str
    box: np.ndarray  # (7,)
    interactable: bool


@dataclass(frozen=True)
class Room:
    """A furnished room. `outline` is the floor polygon (counter-clockwise, (P, 2))."""

    room_id: str
    kind: str
    outline: np.ndarray
    doors: np.ndarray  # (D, 2, 2): door openings as segments on the outline
    items: tuple[FurnitureItem, ...]

    def boxes(self) -> np.ndarray:
        """(M, 7) boxes of every item, in item order."""
        return np.stack([item.box for item in self.items]) if self.items else np.zeros((0, 7))


@dataclass(frozen=True)
class InteractionSpec:
    """Everything the motion needs to perform one interaction, derived from the object's geometry.

    The person walks to `stand_xy`, turns to `facing_yaw` (the direction the body faces while it
    interacts; for sit and type it faces away from the backrest), and then:
    - reach-like kinds (open_close, switch, put_in, put_on, grab_from, grab): a hand goes to
      `contact` (a handle, a switch, a point on the top surface); low contacts make it bend or crouch;
    - sit and type: the pelvis goes onto `seat` (x, y, seat top z), and for type the wrists go to
      `contact` on the desk top;
    - lie: the pelvis goes onto `seat` on the lying surface and the head toward `head_xy`;
    - exercise (a pause, p2r_ros.synth.exercise): moves on the spot, any jogging round `jog`.
    """

    item_index: int  # into Room.items
    kind: str  # one of INTERACTIONS, or GRAB
    is_target: bool
    stand_xy: np.ndarray  # (2,)
    facing_yaw: float
    contact: np.ndarray  # (3,)
    seat: np.ndarray | None = None  # (3,) for sit, type, lie
    head_xy: np.ndarray | None = None  # (2,) for lie
    duration_s: float = 4.0  # time spent in the interaction itself, transitions included
    jog: tuple[float, float] = (0.0, 1.0)  # exercise: radius (0: on the spot) and turn of a jog


@dataclass
class Motion:
    """A recorded performance: joints at `fps` with per-frame labels."""

    joints: np.ndarray  # (T, 22, 3) float32
    fps: float
    action: np.ndarray  # (T,) int8 index into ACTIONS
    active_item: np.ndarray  # (T,) int16 index into Room.items, -1 when none
    extras: dict = field(default_factory=dict)
