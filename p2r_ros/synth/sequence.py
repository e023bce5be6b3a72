"""One generated sequence: script -> paths -> motion -> physical checks -> a dataset sample.

The checks here are the generator's contract with the model: a sequence that fails any of them is
thrown away and drawn again, so every stored sequence satisfies all of them.
"""

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from p2r_ros.core.actions import ACTION_INDEX
from p2r_ros.core.geometry import distance_to_boxes, points_to_box_frames
from p2r_ros.core.skeleton import FOOT_JOINTS, JOINT_INDEX, bone_lengths
from p2r_ros.synth.behaviour import VIRTUALHOME, Behaviour
from p2r_ros.synth.body import sample_body
from p2r_ros.synth.motion import perform
from p2r_ros.synth.navigation import Navigator
from p2r_ros.synth.pauses import insert_pauses
from p2r_ros.synth.scene import InteractionSpec, Motion, Room
from p2r_ros.synth.script import plan_script
from p2r_ros.training.data import Sample

MAX_FLOOR_PENETRATION = 0.02  # m, feet below the floor
MAX_JOINT_SPEED = 5.0  # m/s
TOUCH_DISTANCE = 0.15  # m, some joint this close to a target's box during its interaction
SEAT_BAND = (0.0, 0.15)  # m, sitting pelvis above the seat top
MIN_SEATED_S = 0.5  # s, a sit must rest on the seat at least this long
BONE_LENGTH_TOLERANCE = 1e-4  # m, spread of each bone's length over the sequence

Legs = list[tuple[np.ndarray, InteractionSpec]]  # each path walked and the spec done at its end
_PELVIS = JOINT_INDEX['pelvis']


class GenerationError(RuntimeError):
    """A sequence could not be made valid within the allowed attempts."""


def check_motion(motion: Motion, room: Room, legs: Legs) -> list[str]:
    """Every violated physical-validity rule of a performed motion, as readable strings."""
    joints = motion.joints.astype(np.float64)
    problems = []
    lengths = bone_lengths(joints)
    spread = lengths.max(axis=0) - lengths.min(axis=0)
    if spread.max() > BONE_LENGTH_TOLERANCE:
        problems.append(f'bone lengths vary by {spread.max():.2e} m')
    lowest = joints[:, FOOT_JOINTS, 2].min()
    if lowest < -MAX_FLOOR_PENETRATION:
        problems.append(f'feet {-lowest:.3f} m below the floor')
    speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1).max(initial=0.0) * motion.fps
    if speed > MAX_JOINT_SPEED:
        problems.append(f'a joint moves at {speed:.2f} m/s')
    boxes = room.boxes()
    walking = motion.action == ACTION_INDEX['walk']
    if walking.any() and len(boxes):
        local_xy = points_to_box_frames(joints[walking, _PELVIS], boxes)[..., :2]
        inside = (np.abs(local_xy) <= boxes[None, :, 3:5] / 2.0).all(axis=-1).any(axis=-1)
        if inside.any():
            problems.append(f'walking pelvis inside a footprint in {int(inside.sum())} frames')
    for leg_index, first, end in motion.extras['segments']:
        spec = legs[leg_index][1]
        problems.extend(_check_interaction(joints[first:end], motion.fps, spec, room))
    return problems


def _check_interaction(joints: np.ndarray, fps: float, spec: InteractionSpec, room: Room) -> list[str]:
    problems = []
    if spec.is_target:
        box = room.items[spec.item_index].box
        nearest = distance_to_boxes(joints.reshape(-1, 3), box[None]).min(initial=np.inf)
        if nearest > TOUCH_DISTANCE:
            problems.append(f'{spec.kind} target never touched (closest joint {nearest:.2f} m)')
    if spec.kind in ('sit', 'type'):
        above = joints[:, _PELVIS, 2] - spec.seat[2]
        over_seat = np.linalg.norm(joints[:, _PELVIS, :2] - spec.seat[:2], axis=-1) < 0.25
        seated = over_seat & (above >= SEAT_BAND[0]) & (above <= SEAT_BAND[1])
        if seated.sum() < MIN_SEATED_S * fps:
            problems.append(f'{spec.kind}: pelvis rests on the seat for only {seated.sum()} frames')
        if (over_seat & (above < SEAT_BAND[0])).any():
            problems.append(f'{spec.kind}: pelvis sinks into the seat')
    return problems


def generate_sequence(
    sequence_id: int,
    room: Room,
    nav: Navigator,
    rng: np.random.Generator,
    internal_fps: float,
    store_fps: float,
    max_targets: int,
    max_attempts: int,
    style: Behaviour = VIRTUALHOME,
) -> Sample:
    """Draw scripts and motions until one passes every check; subsample it to `store_fps`.

    style: who the person is and how they behave (p2r_ros.synth.behaviour).
    """
    return perform_checked(f'sequence {sequence_id}', sequence_id, room, rng, internal_fps, store_fps,
                           max_attempts, style, lambda: plan_legs(room, nav, rng, max_targets, style))


# Plans one attempt's legs from the shared generator; None when no script could be reached.
LegPlanner = Callable[[], Legs | None]
# Shortens a performed motion and its legs to what is kept (a walk cut to its length).
MotionCut = Callable[[Motion, Legs], tuple[Motion, Legs]]


def perform_checked(name: str, sequence_id: int, room: Room, rng: np.random.Generator,
                    internal_fps: float, store_fps: float, max_attempts: int, style: Behaviour,
                    plan: LegPlanner, cut: MotionCut | None = None) -> Sample:
    """Plan legs, draw a body and perform them (then `cut` them, if given) until the motion passes
    every check, at most `max_attempts` times; the sample at `store_fps`. A GenerationError names
    what failed last.
    """
    step = round(internal_fps / store_fps)
    if step < 1 or abs(internal_fps / step - store_fps) > 1e-9:
        raise ValueError(f'store fps {store_fps} must divide the internal {internal_fps} fps')
    problems: list[str] = []
    for _ in range(max_attempts):
        legs = plan()
        if legs is None:
            problems = ['no reachable script']
            continue
        body = style.person(sample_body(rng), rng)
        start_yaw = float(rng.uniform(-np.pi, np.pi))
        motion = perform(body, legs[0][0][0], start_yaw, legs, rng, fps=internal_fps, style=style)
        if cut is not None:
            motion, legs = cut(motion, legs)
        stored = subsample(motion, step)
        # Checked at both rates: speeds need the full rate, and a touch or a sit must survive
        # into the frames that are actually stored.
        problems = check_motion(motion, room, legs) + check_motion(stored, room, legs)
        if not problems:
            return to_sample(sequence_id, room, legs, stored, body.stature)
    raise GenerationError(f'{name} in room {room.room_id}: {"; ".join(problems)}')


def subsample(motion: Motion, step: int) -> Motion:
    """Every step-th frame of a motion, with its interaction segments mapped onto those frames."""
    segments = [(leg, -(-first // step), -(-end // step)) for leg, first, end in motion.extras['segments']]
    return Motion(joints=motion.joints[::step], fps=motion.fps / step, action=motion.action[::step],
                  active_item=motion.active_item[::step], extras={**motion.extras, 'segments': segments})


def plan_legs(
    room: Room, nav: Navigator, rng: np.random.Generator, max_targets: int, style: Behaviour,
    start_xy: np.ndarray | None = None,
) -> Legs | None:
    """One script's legs (path, spec), walked from `start_xy` (None: a random free point, drawn
    after the script, so a sequence's draws do not depend on whether a start was given); None
    when the script is empty or a stand point cannot be reached.
    """
    specs = plan_script(room, nav, rng, max_targets=max_targets,
                        cap=style.target_cap(rng))
    if style.has_pauses:
        specs = [replace(spec, duration_s=style.redraw_duration(spec.kind, spec.duration_s, rng))
                 if spec.is_target else spec for spec in specs]
        specs = insert_pauses(specs, room, nav, style, rng)
    if not specs:
        return None
    position = nav.random_free_point(rng) if start_xy is None else start_xy
    legs = []
    for spec in specs:
        path = nav.path(position, spec.stand_xy)
        if path is None:
            return None
        legs.append((path, spec))
        position = spec.stand_xy
    return legs


def to_sample(
    sequence_id: int,
    room: Room,
    legs: Legs,
    motion: Motion,
    stature: float,
) -> Sample:
    """The stored sample of a performed motion; a target used more than once (a long walk's
    later scripts) is listed once, with its first interaction, so the targets stay the set of
    objects the person used: the ground truth.
    """
    first_use: dict[int, InteractionSpec] = {}
    for _, spec in legs:
        if spec.is_target:
            first_use.setdefault(spec.item_index, spec)
    targets = list(first_use.values())
    return Sample(
        sequence_id=sequence_id,
        room_id=room.room_id,
        room_kind=room.kind,
        fps=motion.fps,
        joints=np.ascontiguousarray(motion.joints, dtype=np.float32),
        action=motion.action.astype(np.int8),
        active_item=motion.active_item.astype(np.int16),
        room_outline=np.asarray(room.outline, dtype=np.float64),
        furniture_boxes=room.boxes(),
        furniture_labels=[item.label for item in room.items],
        target_items=np.array([spec.item_index for spec in targets], dtype=np.int64),
        target_interactions=[spec.kind for spec in targets],
        body_height=float(stature),
    )
