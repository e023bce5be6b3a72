"""Exercise and sport at a free spot: kicks, knee lifts, throws, stretches, jogging.

Real recordings hold a lot of motion that is neither walking, standing nor using furniture: the
HDM05 long takes are kicks, elbow-to-knee exercises, basketball throws and jogging in circles
between squats and floor picks, and a model that has never seen a raised knee or a kicking foot
reads them as someone climbing onto a chair or working at a desk. The generator's people therefore
sometimes exercise at a free spot (the 'exercise' pause of p2r_ros.synth.pauses): a run of moves
in random order for the pause's duration, each from and back to the standing pose, with the
supporting foot planted.

Speeds stay under the generator's validity limit (5 m/s for any joint, p2r_ros.synth.sequence):
a move that would be faster for its distance is slowed to `_FOOT_SPEED`, so the fastest real kicks
are a little slower here than in HDM05.
"""

from collections.abc import Callable

import numpy as np

from p2r_ros.core.geometry import wrap_angle
from p2r_ros.synth.body import Body
from p2r_ros.synth.gait import (
    SIDE_SIGN,
    Stance,
    arm_targets,
    heel_raised,
    keyframes,
    pulse,
    rest_arms,
    standing,
)
from p2r_ros.synth.poses import Controls

MOVES: tuple[str, ...] = ('kick', 'knee_lift', 'throw', 'stretch', 'jog')
_FOOT_SPEED = 3.6  # m/s, peak ankle speed of a move (the toe joint, further out, goes faster)
_MIN_JERK_PEAK = 1.875  # peak speed of a minimum-jerk move, in units of distance / duration
_JOG_RADIUS = (0.6, 1.3)  # m, a jogged circle around a point beside the start
_JOG_SPEED = (1.0, 1.5)  # m/s along the circle
_JOG_CADENCE = (150.0, 180.0)  # steps per minute
_JOG_SWING = 0.7  # share of a stride each foot is in the air
_JOG_FOOT_SPEED = 2.4  # m/s, a jogging ankle's peak over the floor: it also lifts, turns, swings back
_HEEL_BACK = 0.8  # a jogging ankle goes back by this share of its lift, heel toward the buttock
_REST_FLEX = 0.04  # shoulder flexion of relaxed arms (gait.rest_arms)


def jog_circle(rng: np.random.Generator) -> tuple[float, float]:
    """The radius of a jogged circle (0: on the spot) and its turn (+1 to the left, -1 right).

    The circle starts and ends at the stance, tangent to its heading; pauses.pause_spec checks
    that it runs clear of the furniture before the move is performed.
    """
    if rng.random() < 0.4:
        return 0.0, 1.0
    return float(rng.uniform(*_JOG_RADIUS)), float(rng.choice([-1.0, 1.0]))


def circle_points(center: np.ndarray, yaw: float, radius: float, turn: float,
                  count: int = 48) -> np.ndarray:
    """(count, 2) points on the circle jogged from `center` facing `yaw`: what must be clear."""
    return _circle(center, yaw, radius, turn, np.linspace(0.0, 1.0, count, endpoint=False))


def _circle(center: np.ndarray, yaw: float, radius: float, turn: float,
            phase: np.ndarray) -> np.ndarray:
    """(..., 2) points of the circle through `center`, tangent to the heading `yaw`, at `phase`
    (0 -> 1 once round).
    """
    normal = turn * np.array([-np.sin(yaw), np.cos(yaw)])
    around = np.arctan2(-normal[1], -normal[0]) + turn * 2 * np.pi * np.asarray(phase)
    return center + radius * (normal + np.stack([np.cos(around), np.sin(around)], axis=-1))


def exercise(body: Body, stance: Stance, t: np.ndarray, rng: np.random.Generator,
             jog: tuple[float, float] = (0.0, 1.0)) -> Controls:
    """Moves one after another over the times `t` (s from the chunk's start), from standing.

    `jog` is the circle of any jogging in this run (jog_circle); the run ends where it started.
    """
    c = standing(body, stance, len(t))
    at = float(t[0]) + rng.uniform(0.2, 0.6)
    end = float(t[-1]) - 0.3
    while at < end:
        move = MOVES[int(rng.integers(len(MOVES)))]
        length = _MOVE_TIME[move](rng)
        if move == 'jog':
            stride, strides = jog_strides(rng, jog[0], length)
            length = stride * strides
        if at + length > end:
            break
        if move == 'jog':
            _jog(body, stance, c, t, at, stride, strides, rng, *jog)
        else:
            _MOVES[move](body, stance, c, t, at, length, rng)
        at += length + rng.uniform(0.2, 1.0)
    return c


def _weight(t: np.ndarray, start: float, top: float, fall: float, end: float) -> np.ndarray:
    return pulse(t, start, top, fall, end)


def _forward(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw), np.sin(yaw), 0.0])


def _hip_point(body: Body, stance: Stance, side: int) -> np.ndarray:
    """Where a standing hip joint is, in the world."""
    normal = np.array([-np.sin(stance.yaw), np.cos(stance.yaw)])
    xy = stance.center + normal * SIDE_SIGN[side] * body.stance_width / 2
    return np.r_[xy, body.pelvis_height]


def _leg_length(body: Body, side: int) -> float:
    return float(body.legs[side, 0] + body.legs[side, 1])


def _move_time(distance: float, drawn: float) -> float:
    """A minimum-jerk move's duration: as drawn, or longer where that would be too fast."""
    return max(drawn, _MIN_JERK_PEAK * distance / _FOOT_SPEED)


def _lift_foot(body: Body, stance: Stance, c: Controls, t: np.ndarray, side: int,
               target: np.ndarray, toe: np.ndarray, times: tuple[float, float, float, float]
               ) -> np.ndarray:
    """Swing one ankle from its planted spot to `target` and back (toe direction `toe` at the top),
    shifting the pelvis over the other foot first; returns the swing's weight (T,).
    """
    start, top, fall, end = times
    w = _weight(t, start, top, fall, end)
    planted = c.ankle[0, side].copy()
    c.ankle[:, side] = planted + w[:, None] * (target - planted)
    flat = c.toe[0, side]
    direction = flat + w[:, None] * (toe - flat)
    c.toe[:, side] = direction / np.linalg.norm(direction, axis=-1, keepdims=True)
    # weight onto the standing foot from a little before the lift to a little after the return
    shift = _weight(t, start - 0.25, start, end, end + 0.25)
    other = stance.feet[1 - side] - stance.center
    c.root[:, :2] += np.outer(0.7 * shift, other)
    c.roll += SIDE_SIGN[side] * 0.06 * shift
    return w


def _move_arms(body: Body, c: Controls, *poses: tuple[np.ndarray, tuple]) -> None:
    """Take the arms from rest toward each (weight (T,), (flex, elbow, abduction, inward)) pose.

    The blend is of joint angles, not of wrist positions: a straight line from a hanging wrist
    to one overhead passes through the shoulder, where the elbow would flip.
    """
    rest = np.stack([np.full(2, _REST_FLEX), np.full(2, body.elbow_bend),
                     np.full(2, body.arm_abduction), np.zeros(2)])
    angles = np.broadcast_to(rest, (len(c.root), 4, 2)).copy()
    for weight, pose in poses:
        target = np.stack([np.broadcast_to(np.asarray(a, dtype=np.float64), (len(angles), 2))
                           for a in pose], axis=1)
        angles += weight[:, None, None] * (target - rest[None])
    moved = arm_targets(body, angles[:, 0], angles[:, 1], angles[:, 2], angles[:, 3])
    c.wrist_rel += moved - rest_arms(body, False)[None]


def _kick(body: Body, stance: Stance, c: Controls, t: np.ndarray, start: float, length: float,
          rng: np.random.Generator) -> None:
    """A front kick: the leg swings up 35-90 degrees from vertical, the trunk leans back."""
    side = int(rng.integers(2))
    angle = rng.uniform(0.6, 1.55)
    hip = _hip_point(body, stance, side)
    forward = _forward(stance.yaw)
    target = hip + 0.97 * _leg_length(body, side) * (np.sin(angle) * forward
                                                     - np.cos(angle) * np.array([0.0, 0.0, 1.0]))
    pointed = np.cos(angle) * forward + np.sin(angle) * np.array([0.0, 0.0, 1.0])
    # lift 0.25 s in, swing up and down, weight back 0.25 s later: 0.55 s + 2 rises <= length
    rise = _move_time(float(np.linalg.norm(target - c.ankle[0, side])), 0.3 * (length - 0.6))
    top = start + 0.25 + rise
    w = _lift_foot(body, stance, c, t, side, target, pointed, (start + 0.25, top, top + 0.05,
                                                               top + 0.05 + rise))
    c.pitch -= 0.25 * angle * w
    _move_arms(body, c, (w, (0.5, 1.2, 0.5, 0.0)))


def _knee_lift(body: Body, stance: Stance, c: Controls, t: np.ndarray, start: float, length: float,
               rng: np.random.Generator) -> None:
    """Elbow to knee: the thigh comes up toward horizontal, the trunk bends and turns to meet it
    with the other elbow, the hands behind the head; one or a few times, sides alternating.
    """
    raise_s = 0.8  # hands up behind the head before the first lift, down after the last
    reps = max(int((length - 2 * raise_s) // 1.1), 1)
    period = (length - 2 * raise_s) / reps
    side = int(rng.integers(2))
    held = _weight(t, start, start + raise_s, start + length - raise_s, start + length)
    _move_arms(body, c, (held, (2.4, 2.3, 1.0, 0.0)))
    forward = _forward(stance.yaw)
    for rep in range(reps):
        at = start + raise_s + rep * period
        hip = _hip_point(body, stance, side)
        thigh, shank = body.legs[side, 0], body.legs[side, 1]
        lift = rng.uniform(0.6, 1.0)
        knee_up = hip + forward * thigh * 0.9 - np.array([0.0, 0.0, shank])
        target = c.ankle[0, side] + lift * (knee_up - c.ankle[0, side])
        rise = _move_time(float(np.linalg.norm(target - c.ankle[0, side])), 0.4 * period - 0.1)
        top = at + 0.1 + rise
        down = forward * 0.3 - np.array([0.0, 0.0, 0.95])
        w = _lift_foot(body, stance, c, t, side, target, down / np.linalg.norm(down),
                       (at + 0.1, top, top + 0.05, min(top + 0.05 + rise, at + period)))
        c.spine[:, 0] += 0.45 * lift * w
        c.spine[:, 2] += SIDE_SIGN[side] * 0.5 * lift * w
        side = 1 - side


def _throw(body: Body, stance: Stance, c: Controls, t: np.ndarray, start: float, length: float,
           rng: np.random.Generator) -> None:
    """A ball thrown with both hands from the chest (a dip, then up onto the toes) or one-handed
    from behind the head (the trunk turning back, then through).
    """
    gather, release = start + 0.33 * length, start + 0.6 * length
    dip = _weight(t, start, gather, gather + 0.05, release)
    follow = _weight(t, gather + 0.05, release, release + 0.05, start + length)
    if rng.random() < 0.5:
        c.root[:, 2] -= rng.uniform(0.06, 0.16) * dip
        for side in (0, 1):
            c.ankle[:, side], c.toe[:, side] = heel_raised(
                body, side, stance.feet[side], stance.feet_yaw[side], 0.5 * follow)
        _move_arms(body, c, (dip, (0.9, 2.0, 0.3, 0.8)), (follow, (2.4, 0.3, 0.2, 0.3)))
        return
    side = body.dominant
    flex, elbow = np.full(2, 0.04), np.full(2, body.elbow_bend)
    cocked, thrown = flex.copy(), flex.copy()
    cocked[side], thrown[side] = 2.6, 1.3
    bent, straight = elbow.copy(), elbow.copy()
    bent[side], straight[side] = 1.9, 0.2
    _move_arms(body, c, (dip, (cocked, bent, 0.4, 0.0)), (follow, (thrown, straight, 0.2, 0.0)))
    c.spine[:, 2] += SIDE_SIGN[side] * 0.5 * (follow - dip)
    c.pitch += 0.2 * follow - 0.1 * dip


def _stretch(body: Body, stance: Stance, c: Controls, t: np.ndarray, start: float, length: float,
             rng: np.random.Generator) -> None:
    """Arms up overhead and a bend to one side, or a forward bend toward the toes."""
    w = _weight(t, start, start + 0.35 * length, start + 0.65 * length, start + length)
    if rng.random() < 0.5:
        _move_arms(body, c, (w, (2.8, 0.3, 0.3, 0.3)))
        c.spine[:, 1] += rng.choice([-1.0, 1.0]) * rng.uniform(0.1, 0.4) * w
        c.spine[:, 0] -= 0.1 * w
        return
    bend = rng.uniform(0.7, 1.3)
    c.pitch += 0.6 * bend * w
    c.spine[:, 0] += 0.4 * bend * w
    c.root[:, :2] -= np.outer(0.08 * bend * w, _forward(stance.yaw)[:2])
    _move_arms(body, c, (w, (0.6, 0.1, 0.1, 0.0)))


def jog_strides(rng: np.random.Generator, radius: float, length: float) -> tuple[float, int]:
    """A jog's stride time and stride count: about `length` seconds on the spot, or one lap of
    the circle at a jogging speed (a whole number of strides).
    """
    stride = 2 * 60.0 / rng.uniform(*_JOG_CADENCE)
    if radius > 0.0:
        lap = 2 * np.pi * radius
        # the outer foot's travel per stride, in the swing, at most at the move speed limit
        slowest = _MIN_JERK_PEAK * lap * (1.0 + 0.2 / radius) / (_JOG_SWING * stride * _JOG_FOOT_SPEED)
        wanted = lap / (rng.uniform(*_JOG_SPEED) * stride)
        return stride, int(np.ceil(max(wanted, slowest + 1.0)))
    return stride, max(int(length // stride), 2)


def _jog(body: Body, stance: Stance, c: Controls, t: np.ndarray, start: float, stride: float,
         strides: int, rng: np.random.Generator, radius: float, turn: float) -> None:
    """Jogging on the spot or once round a circle: strides with a flight phase, arms bent and
    swinging against the legs, the pelvis bouncing; it ends in the stance it began in.
    """
    stop = start + strides * stride
    inside = (t >= start) & (t < stop)
    phase = np.clip((t - start) / (stop - start), 0.0, 1.0)  # 0 -> 1 over the lap
    heading = stance.yaw + (turn * 2 * np.pi * phase if radius > 0.0 else 0.0 * phase)
    path = _circle(stance.center, stance.yaw, radius, turn, phase)
    c.root[inside, :2] += path[inside] - stance.center
    c.yaw[inside] += heading[inside] - stance.yaw
    height = rng.uniform(0.1, 0.24)
    for side in (0, 1):
        _jog_foot(body, stance, c, t, side, start + 0.5 * side * stride, stride, strides,
                  height, path, heading)
    beat = 2 * np.pi * (t - start) / stride
    on = _weight(t, start, start + 0.4, stop - 0.4, stop)
    c.root[:, 2] += on * (0.025 * np.cos(2 * beat) - 0.03)
    c.pitch += 0.12 * on
    swing = 0.5 * np.stack([np.sin(beat), -np.sin(beat)], axis=-1)
    _move_arms(body, c, (on, (0.3 + swing, 1.6, 0.3, 0.0)))


def _jog_foot(body: Body, stance: Stance, c: Controls, t: np.ndarray, side: int, first: float,
              stride: float, strides: int, height: float, path: np.ndarray,
              heading: np.ndarray) -> None:
    """One foot's jogging swings: lift at `first` + k strides, land on the path a swing later;
    the last landing is the foot's own spot in the stance.
    """
    lifts = first + stride * np.arange(strides)
    lands = lifts + _JOG_SWING * stride
    landing = np.clip(np.searchsorted(t, lands), 0, len(t) - 1)
    across = np.stack([-np.sin(heading), np.cos(heading)], axis=-1)
    spots = path[landing] + SIDE_SIGN[side] * body.step_width / 2 * across[landing]
    yaws = heading[landing] + SIDE_SIGN[side] * body.toe_out
    spots[-1] = stance.feet[side]
    yaws[-1] = yaws[-2] + wrap_angle(stance.feet_yaw[side] - yaws[-2])  # no turn back round
    # held at each spot from landing to the next lift, moving in between
    times = np.r_[t[0], np.ravel(np.stack([lifts, lands], axis=-1))]
    keyed_xy = np.empty((2 * strides + 1, 2))
    keyed_xy[0], keyed_xy[1::2], keyed_xy[2::2] = stance.feet[side], np.vstack(
        [stance.feet[side], spots[:-1]]), spots
    keyed_yaw = np.empty(2 * strides + 1)
    keyed_yaw[0], keyed_yaw[1::2], keyed_yaw[2::2] = stance.feet_yaw[side], np.r_[
        stance.feet_yaw[side], yaws[:-1]], yaws
    foot_xy, foot_yaw = keyframes(t, times, keyed_xy), keyframes(t, times, keyed_yaw)
    bump = np.zeros_like(t)
    for lift, land in zip(lifts, lands, strict=True):
        u = (t - lift) / (land - lift)
        bump = np.maximum(bump, np.where((u > 0) & (u < 1), np.sin(np.pi * u), 0.0))
    back = _HEEL_BACK * height * bump[:, None] * np.stack([np.cos(foot_yaw), np.sin(foot_yaw)], -1)
    c.ankle[:, side] = np.concatenate([foot_xy - back, (body.ankle_height + height * bump)[:, None]],
                                      -1)
    angle = body.foot_pitch[side] + 0.6 * bump
    c.toe[:, side] = np.stack([np.cos(angle) * np.cos(foot_yaw), np.cos(angle) * np.sin(foot_yaw),
                               -np.sin(angle)], axis=-1)


# How long each move takes, drawn (a jog's is rounded to whole strides, jog_strides).
_MOVE_TIME: dict[str, Callable[[np.random.Generator], float]] = {
    'kick': lambda rng: float(rng.uniform(2.0, 2.6)),
    'knee_lift': lambda rng: float(1.6 + rng.integers(1, 5) * rng.uniform(0.9, 1.3)),
    'throw': lambda rng: float(rng.uniform(2.0, 2.8)),
    'stretch': lambda rng: float(rng.uniform(2.0, 6.0)),
    'jog': lambda rng: float(rng.uniform(3.0, 8.0)),
}
_MOVES = {'kick': _kick, 'knee_lift': _knee_lift, 'throw': _throw, 'stretch': _stretch}
