"""A seat under a body that sat: boxes from posture, where the network gave none.

Nobody sits in the air. Where the window's body rests on something (p2r_ros.model.posture: thighs
flat, trunk upright or flat, the pelvis off the floor) during what the interaction head calls an
interaction, for MIN_REST_S or with its feet too far ahead of the pelvis to stand on them
(UNSUPPORTED_FEET_M), and no seat-class box the network gave is under the resting pelvis or
overlaps the seat, a chair is put under the sitting pelvis, facing where the hips face. The
network trained on generated data misses seats the generator never lists as used (the chair under
a typist) and, on real people, seats it has not learned to see; the posture finds those, while
the interaction head keeps out the rests that are no use of anything (a squat held to look under
a bed). A body that lies gets no seat here: on the generated takes that lie, completing lying
rests added a seat to none, and a crouch bent far forward (in the bundled house's bathroom) has a
lying trunk on flat thighs for seconds.

The seat rule (p2r_ros.training.seat_rule, the baseline of every table) draws its boxes with the
same geometry, from its own cruder test of a low pelvis.
"""

from dataclasses import dataclass

import numpy as np

from p2r_ros.core.classes import CLASS_INDEX, CLASSES, SEAT_CLASSES
from p2r_ros.core.geometry import aabb_iou, footprint_distances, wrap_angle
from p2r_ros.core.skeleton import FOOT_JOINTS, JOINT_INDEX, ROOT

_NECK, _LEFT_HIP, _RIGHT_HIP = JOINT_INDEX['neck'], JOINT_INDEX['left_hip'], JOINT_INDEX['right_hip']
_ANKLES = [JOINT_INDEX['left_ankle'], JOINT_INDEX['right_ankle']]
_ANKLES_OF_FEET = [FOOT_JOINTS.index(joint) for joint in _ANKLES]
CHAIR_SIZE = (0.55, 0.55, 0.9)  # m, length (facing), width, height: a dining chair with its back
SOFA_WIDTH = 0.9  # m
SOFA_HEIGHT = 0.8  # m
SOFA_MIN_LENGTH = 1.6  # m: a sofa is at least this long, whatever the body's extent
SOFA_MARGIN = 0.2  # m added to the body's extent along its axis
LYING_ANGLE_DEG = 60.0  # a torso further than this from vertical lies
UNDER_PELVIS = 0.1  # m: a box whose footprint comes this near the mean resting pelvis is under it
# s a rest lasts at the least to be given a seat: in the generated takes a crouch to a cabinet's
# bottom shelf rests the body like sitting for 1-4 s, and 95 % of the sits last over 5.5 s.
MIN_REST_S = 4.0
# m the ankles lie ahead of the pelvis, along where the hips face, in a shorter rest that still
# gets a seat: a body whose feet are that far out in front cannot be balanced on them, so something
# holds it up. A crouch or a squat keeps the pelvis over the feet (in the generated v4 and v6 test
# parts at most 0.23 m ahead in a rest of 1 s, squats 0.15 at the 95th percentile); sitting puts
# them out (sits: 0.43 m at the median, 85 % of them 0.25 m or more).
UNSUPPORTED_FEET_M = 0.25
# A completed seat's score is its objectness times this: the posture says that a seat is there,
# not which kind (chair, stool, bench, sofa) nor quite where its edges are.
KIND_SHARE = 0.5
_SEATS = np.array([name in SEAT_CLASSES for name in CLASSES])


@dataclass
class Stay:
    """One rest: where the pelvis was, how the body was turned, and for how long."""

    lying: bool
    pelvis_xy: np.ndarray  # (2,) mean pelvis position
    direction: np.ndarray  # (2,) summed unit vectors: where the hips face (sitting) or the body axis (lying)
    extent: tuple[float, float]  # lying: nearest and farthest joint along the axis, from the pelvis
    seconds: float


def lying_frames(joints: np.ndarray, angle_deg: float = LYING_ANGLE_DEG) -> np.ndarray:
    """(T,) bool: the frames of joints (T, 22, 3) whose torso (pelvis to neck) is further than
    angle_deg from vertical.
    """
    torso = joints[:, _NECK] - joints[:, ROOT]
    return np.abs(torso[:, 2]) < np.cos(np.radians(angle_deg)) * np.linalg.norm(torso, axis=1)


def stay_of(joints: np.ndarray, lying: np.ndarray, seconds: float) -> Stay:
    """The Stay of the frames joints (T, 22, 3) of one rest; lying (T,) marks the frames that lie,
    and the rest lies when most of them do.
    """
    pelvis = joints[:, ROOT, :2].mean(axis=0)
    if lying.mean() > 0.5:
        axis = joints[lying][:, _NECK, :2] - joints[lying][:, ROOT, :2]
        axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-9)
        direction = axis.sum(axis=0)
        unit = direction / max(float(np.linalg.norm(direction)), 1e-9)
        along = (joints[:, :, :2] - pelvis) @ unit
        return Stay(True, pelvis, direction, (float(along.min()), float(along.max())), seconds)
    left = joints[:, _LEFT_HIP, :2] - joints[:, _RIGHT_HIP, :2]
    facing = np.stack([left[:, 1], -left[:, 0]], axis=1)  # REP 103: forward is left turned by -90 deg
    facing /= np.maximum(np.linalg.norm(facing, axis=1, keepdims=True), 1e-9)
    return Stay(False, pelvis, facing.sum(axis=0), (0.0, 0.0), seconds)


def feet_ahead(joints: np.ndarray, stay: Stay, feet: np.ndarray) -> float:
    """Median over the frames of a sitting stay's joints (T, 22, 3) of how far the ankles' midpoint
    lies ahead of the pelvis along where the hips face, in m; NaN when no frame saw both ankles.
    The ankles are read from feet (T, len(FOOT_JOINTS), 3), NaN where not seen (Encoding.feet),
    never from the joints: the filled-in joints put a missing ankle at its knee, which is ahead
    of the pelvis in a squat too.
    """
    ankles = feet[:, _ANKLES_OF_FEET, :2]
    seen = np.isfinite(ankles).all(axis=(1, 2))
    if not seen.any():
        return float('nan')
    unit = stay.direction / max(float(np.linalg.norm(stay.direction)), 1e-9)
    ahead = (ankles[seen].mean(axis=1) - joints[seen, ROOT, :2]) @ unit
    return float(np.median(ahead))


def chair_box(stay: Stay, floor: float, size: tuple[float, float, float] = CHAIR_SIZE) -> np.ndarray:
    """(7,) a chair standing on the floor under the stay's pelvis, facing where the hips faced."""
    length, width, height = size
    yaw = float(np.arctan2(stay.direction[1], stay.direction[0]))
    return np.array([*stay.pelvis_xy, floor + height / 2.0, length, width, height, yaw])


def sofa_box(stay: Stay, floor: float, width: float = SOFA_WIDTH, height: float = SOFA_HEIGHT,
             min_length: float = SOFA_MIN_LENGTH, margin: float = SOFA_MARGIN) -> np.ndarray:
    """(7,) a sofa on the floor along a lying stay's body, covering it end to end."""
    yaw = float(np.arctan2(stay.direction[1], stay.direction[0]))
    near, far = stay.extent
    length = max(far - near + margin, min_length)
    centre = stay.pelvis_xy + (near + far) / 2.0 * np.array([np.cos(yaw), np.sin(yaw)])
    return np.array([*centre, floor + height / 2.0, length, width, height, wrap_angle(yaw)])


def seats_under(pelvis: np.ndarray, boxes: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(P, N) bool: box n (of boxes (N, 7), labels (N,)) is of a seat class and its footprint comes
    within UNDER_PELVIS of the xy pelvis position p (of pelvis (P, 2 or 3)): a seat under it.
    """
    if not len(boxes):
        return np.zeros((len(pelvis), 0), dtype=bool)
    return _SEATS[labels][None] & (footprint_distances(pelvis, boxes) <= UNDER_PELVIS)


@dataclass(frozen=True)
class RestSeats:
    """The seats a window's rests call for: (K, 7) boxes, (K,) labels, (K,) objectness, and the
    (K, 2) mean pelvis of each rest, by which a layout's own seats are found under it.
    """

    boxes: np.ndarray
    labels: np.ndarray
    objectness: np.ndarray
    pelvis: np.ndarray

    def __len__(self) -> int:
        """Number of seats."""
        return len(self.boxes)

    def missing_from(self, boxes: np.ndarray, labels: np.ndarray, overlap: float) -> np.ndarray:
        """(K,) bool: the seats a layout of boxes (N, 7) and labels (N,) lacks: no seat-class box
        of it is within UNDER_PELVIS of the seat's pelvis, nor overlaps the seat by more than
        `overlap` (IoU of the axis-aligned hulls, as decoding's NMS: the network's own box of a
        bed lain on askew is that bed, not a place for a second one).
        """
        seats = _SEATS[labels]
        if not seats.any():
            return np.ones(len(self), dtype=bool)
        under = seats_under(self.pelvis, boxes, labels).any(axis=1)
        return ~under & ~(aabb_iou(self.boxes, boxes[seats]) > overlap).any(axis=1)


def rest_seats(joints: np.ndarray, resting: np.ndarray, interaction: np.ndarray, frame_s: float,
               threshold: float, feet: np.ndarray) -> RestSeats:
    """One chair per run of resting frames (T,) of joints (T, 22, 3), floor at z = 0, frames
    frame_s apart, that sits (most frames do not lie), lasts MIN_REST_S or has its feet
    UNSUPPORTED_FEET_M ahead (feet_ahead, of feet (T, len(FOOT_JOINTS), 3) with NaN where not
    seen), and whose mean interaction probability (T,) passes threshold,
    but none under the pelvis of a chair given before (sitting down twice on one chair);
    a seat's objectness is that mean. Found once per window, the seats are then given to each
    of its layouts that lacks them (RestSeats.missing_from).
    """
    rows, kinds, objectness, pelvis = [], [], [], []
    edges = np.flatnonzero(np.diff(np.r_[0, np.asarray(resting, dtype=np.int8), 0]))
    for first, end in zip(edges[::2], edges[1::2], strict=True):
        p = float(np.mean(interaction[first:end]))
        if not p > threshold:
            continue
        run = joints[first:end]
        stay = stay_of(run, lying_frames(run), (end - first) * frame_s)
        if stay.lying:
            continue
        if (stay.seconds < MIN_REST_S - 1e-9
                and not feet_ahead(run, stay, feet[first:end]) >= UNSUPPORTED_FEET_M):
            continue
        if rows and (footprint_distances(stay.pelvis_xy, np.array(rows)) <= UNDER_PELVIS).any():
            continue
        rows.append(chair_box(stay, 0.0))
        kinds.append(CLASS_INDEX['chair'])
        objectness.append(p)
        pelvis.append(stay.pelvis_xy)
    return RestSeats(np.array(rows).reshape(-1, 7), np.array(kinds, dtype=np.int64),
                     np.array(objectness, dtype=np.float64), np.array(pelvis).reshape(-1, 2))
