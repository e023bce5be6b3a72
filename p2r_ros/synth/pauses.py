"""Stops that use no object: most of the stops people make at home (docs/DATASET.md, "Behaviour").

A pause is an InteractionSpec with item_index -1 and is_target False, so the motion stage performs
it like any interaction and no box is ever made of it:
- stand: 'idle' at a free spot, facing anywhere (turning on the spot to get there), with the
  idle's weight shifts, head turns and held arm poses (a phone in the hand);
- floor_pick: a 'grab' at a point on the floor in front of the feet (a squat or a stoop);
- floor_sit / floor_lie: 'sit' or 'lie' with the seat on the floor, in a spot where the whole body
  clears the furniture and the walls;
- squat: one or several squats on the spot, the pelvis as low as on a low bench but over the feet;
- reach_high: a 'grab' at a point 1.6-2.0 m up in front of the person, where no furniture stands
  (a shelf the data does not have, a light bulb, a curtain);
- exercise: kicks, knee lifts, throws, stretches and jogging (p2r_ros.synth.exercise), on the spot
  or round a circle that runs clear of the furniture.
"""

from dataclasses import replace

import numpy as np

from p2r_ros.core.actions import EXERCISE, GRAB, SQUAT
from p2r_ros.synth.behaviour import Behaviour, log_uniform
from p2r_ros.synth.exercise import circle_points, jog_circle
from p2r_ros.synth.furniture import standable
from p2r_ros.synth.navigation import Navigator
from p2r_ros.synth.scene import InteractionSpec, Room

PAUSE = 'idle'  # the action and spec kind of a stand-still pause
_TRIES = 24
_PICK_S = (2.0, 5.0)
_FLOOR_SIT_S = (6.0, 40.0)
_SQUAT_REPS = (1, 8)
_SQUAT_REP_S = (1.5, 3.5)  # one squat and its hold at the bottom (motion._squat)
_HIGH_REACH = (1.6, 2.0)  # m above the floor
_BODY_EXTENT = (-1.05, 0.8)  # m along a lying body from its pelvis: feet to the top of the head
_EXERCISE_S = (6.0, 60.0)  # a run of exercise moves, log-uniform
_JOG_RADIUS_MIN = 0.5  # m; where no circle this small fits, the person jogs on the spot
_SIT_ASIDE = 0.55  # m from a floor-lying pelvis to where the person stands before sitting down


def pause_spec(room: Room, nav: Navigator, kind: str, style: Behaviour,
               rng: np.random.Generator) -> InteractionSpec | None:
    """One pause of `kind` (behaviour.PAUSE_KINDS) somewhere reachable, or None where none fits."""
    for _ in range(_TRIES):
        spot = nav.random_free_point(rng)
        yaw = float(rng.uniform(-np.pi, np.pi))
        facing = np.array([np.cos(yaw), np.sin(yaw)])
        if kind == 'stand':
            return _spec(PAUSE, spot, yaw, np.r_[spot, 1.0], log_uniform(rng, *style.pause_s))
        if kind == 'floor_pick':
            contact = np.r_[spot + facing * rng.uniform(0.35, 0.5), rng.uniform(0.02, 0.1)]
            if _clear(room, contact[None, :2]):
                return _spec(GRAB, spot, yaw, contact, rng.uniform(*_PICK_S))
        elif kind == 'floor_sit':
            seat = spot + facing * 0.3  # the pelvis goes back from the feet onto the floor
            legs = seat - facing * np.linspace(0.0, 0.9, 6)[:, None]  # legs out in front
            if _clear(room, np.vstack([seat[None], legs])) and nav.reachable(seat - facing * 0.3):
                stand = seat - facing * 0.3
                return _spec('sit', stand, yaw + np.pi, np.r_[seat, 0.0],
                             rng.uniform(*_FLOOR_SIT_S), seat=np.r_[seat, 0.0])
        elif kind == 'floor_lie':
            body = spot + facing * np.linspace(*_BODY_EXTENT, 8)[:, None]
            side = np.array([-facing[1], facing[0]]) * rng.choice([-1.0, 1.0])
            stand = spot + side * _SIT_ASIDE
            if _clear(room, body) and nav.reachable(stand) and _clear(room, stand[None]):
                duration = log_uniform(rng, *style.seated_s.get('lie', (8.0, 60.0)))
                return _spec('lie', stand, yaw, np.r_[spot, 0.0], duration,
                             seat=np.r_[spot, 0.0], head=spot + facing * 0.6)
        elif kind == 'squat':
            reps = int(rng.integers(_SQUAT_REPS[0], _SQUAT_REPS[1] + 1))
            return _spec(SQUAT, spot, yaw, np.r_[spot, 0.5], reps * rng.uniform(*_SQUAT_REP_S))
        elif kind == 'reach_high':
            contact = np.r_[spot + facing * rng.uniform(0.3, 0.45), rng.uniform(*_HIGH_REACH)]
            if _clear(room, contact[None, :2]):
                return _spec(GRAB, spot, yaw, contact, rng.uniform(*_PICK_S))
        elif kind == 'exercise':
            radius, turn = jog_circle(rng)
            while radius >= _JOG_RADIUS_MIN and not _clear(
                    room, circle_points(spot, yaw, radius, turn)):
                radius *= 0.75  # a tighter circle where the room is full
            radius = radius if radius >= _JOG_RADIUS_MIN else 0.0
            return replace(_spec(EXERCISE, spot, yaw, np.r_[spot, 1.0],
                                 log_uniform(rng, *_EXERCISE_S)), jog=(radius, turn))
        else:
            raise ValueError(f'unknown pause kind {kind!r}')
    return None


def insert_pauses(specs: list[InteractionSpec], room: Room, nav: Navigator, style: Behaviour,
                  rng: np.random.Generator) -> list[InteractionSpec]:
    """The script with style.pause_count pauses placed between its interactions.

    A pause never separates a detour grab from the put-in or put-on it is carried to.
    """
    interactions = sum(spec.is_target for spec in specs)
    count = style.pause_count(interactions, rng)
    gaps = [i for i in range(len(specs) + 1) if i == 0 or not _is_detour(specs[i - 1])]
    out = list(specs)
    for _ in range(count):
        pause = pause_spec(room, nav, style.pause_kind(rng), style, rng)
        if pause is None:
            continue
        at = int(rng.choice(gaps))
        out.insert(at, pause)
        gaps = [g + (g >= at) for g in gaps] + [at]
    return out


def _is_detour(spec: InteractionSpec) -> bool:
    """A grab of something to carry to the next interaction (not a pause's floor pick)."""
    return spec.kind == GRAB and spec.item_index >= 0


def _clear(room: Room, points: np.ndarray) -> bool:
    return bool(standable(room, np.asarray(points, dtype=np.float64)).all())


def _spec(kind: str, stand: np.ndarray, yaw: float, contact: np.ndarray, duration: float,
          seat: np.ndarray | None = None, head: np.ndarray | None = None) -> InteractionSpec:
    return InteractionSpec(item_index=-1, kind=kind, is_target=False,
                           stand_xy=np.asarray(stand, dtype=np.float64), facing_yaw=yaw,
                           contact=np.asarray(contact, dtype=np.float64), seat=seat, head_xy=head,
                           duration_s=float(duration))
