"""Long walks: one person going about a house for many minutes, the scene map's test recording.

A generated sequence is one script, a few minutes in one room or house. A walk chains scripts
drawn in the same house by the same person, each starting where the last one ended, until their
planned time passes the asked length, and is cut after the first interaction that ends past that
length (the planning estimate is low on purpose: a cut walk is as long as asked). Every script
draws its targets anew from all the house's rooms, so the person crosses from room to room and
comes back to rooms (and objects) used before, as in a day at home. The whole walk is performed
as one motion and held to every check of a sequence (sequence.perform_checked), so it is as valid
as the training data, only longer.
"""

import numpy as np

from p2r_ros.synth.behaviour import VIRTUALHOME, Behaviour
from p2r_ros.synth.navigation import Navigator
from p2r_ros.synth.scene import Motion, Room
from p2r_ros.synth.sequence import GenerationError, Legs, perform_checked, plan_legs
from p2r_ros.training.data import Sample

# Planning speed for the length estimate: walking is slower than this on average, and the idle
# starts, turns and pauses add time, so a walk planned to N minutes performs longer (about 2.5
# times for the generated houses) and is cut back.
PLANNING_SPEED_MPS = 1.2
IDLE_AFTER_CUT_S = 1.0  # the walk ends this long after its last interaction
_MAX_EMPTY_SCRIPTS = 20  # scripts in a row that found nothing reachable: the house cannot be walked


def planned_seconds(legs: Legs) -> float:
    """A lower estimate of how long legs take: their paths at PLANNING_SPEED_MPS plus every
    interaction's duration.
    """
    walked = sum(float(np.linalg.norm(np.diff(path, axis=0), axis=-1).sum()) for path, _ in legs)
    return walked / PLANNING_SPEED_MPS + sum(spec.duration_s for _, spec in legs)


def plan_walk(room: Room, nav: Navigator, rng: np.random.Generator, max_targets: int,
              minutes: float, style: Behaviour) -> Legs:
    """Scripts' legs chained end to start until they are planned to last `minutes`."""
    legs: Legs = []
    empty = 0
    while planned_seconds(legs) < minutes * 60.0:
        more = plan_legs(room, nav, rng, max_targets, style, legs[-1][1].stand_xy if legs else None)
        if more is None:
            empty += 1
            if empty == _MAX_EMPTY_SCRIPTS:
                raise GenerationError(f'room {room.room_id}: {empty} scripts in a row found no '
                                      'reachable target')
            continue
        legs += more
        empty = 0
    return legs


def cut_walk(motion: Motion, legs: Legs, minutes: float) -> tuple[Motion, Legs]:
    """The motion up to IDLE_AFTER_CUT_S after the first interaction ending past `minutes`, and
    the legs performed by then; all of it when none ends that late.
    """
    segments = motion.extras['segments']
    last = next((k for k, (_, _, end) in enumerate(segments) if end >= minutes * 60.0 * motion.fps),
                len(segments) - 1)
    leg, _, end = segments[last]
    frames = min(end + round(IDLE_AFTER_CUT_S * motion.fps), len(motion.joints))
    kept = Motion(joints=motion.joints[:frames], fps=motion.fps, action=motion.action[:frames],
                  active_item=motion.active_item[:frames],
                  extras={**motion.extras, 'segments': segments[:last + 1]})
    return kept, legs[:leg + 1]


def generate_walk(sequence_id: int, room: Room, nav: Navigator, rng: np.random.Generator,
                  internal_fps: float, store_fps: float, max_targets: int, max_attempts: int,
                  minutes: float, style: Behaviour = VIRTUALHOME) -> Sample:
    """A walk of at least `minutes` through `room` (a house of joined rooms, as a rule) as one
    Sample: its targets are every object used at least once, each listed once.
    """
    if not minutes > 0:
        raise ValueError(f'minutes must be positive, got {minutes}')
    return perform_checked(f'walk {sequence_id}', sequence_id, room, rng, internal_fps, store_fps,
                           max_attempts, style,
                           lambda: plan_walk(room, nav, rng, max_targets, minutes, style),
                           lambda motion, legs: cut_walk(motion, legs, minutes))
