"""A person's performance of a scripted sequence: idles, walks and interactions, as a Motion.

perform() strings chunks of per-frame pose controls together (idle, walk, turn, interaction), each
starting from the standing pose the previous one ended in, adds smooth posture noise, and solves the
whole sequence into SMPL-22 joints in one batched FK/IK pass (p2r_ros.synth.poses). Interactions are
driven by the InteractionSpec's geometry alone: the reaching hand goes to `contact`, the pelvis to
`seat`, the head toward `head_xy`. Per-person style comes from the Body, per-interaction variety
from the rng: timing, strategy (stoop or crouch), fidgets.
"""

from dataclasses import replace

import numpy as np

from p2r_ros.core.actions import ACTION_INDEX, EXERCISE, GRAB, INTERACTIONS, SQUAT
from p2r_ros.core.geometry import wrap_angle
from p2r_ros.core.skeleton import JOINT_INDEX
from p2r_ros.synth.behaviour import VIRTUALHOME, Behaviour
from p2r_ros.synth.body import Body
from p2r_ros.synth.exercise import exercise
from p2r_ros.synth.gait import (
    SIDE_SIGN,
    Chunk,
    Stance,
    arm_targets,
    feet_tracks,
    flat_feet,
    heel_raised,
    keyframes,
    pulse,
    ramp,
    rest_arms,
    shuffle,
    standing,
    step_plan,
    walk,
)
from p2r_ros.synth.pauses import PAUSE
from p2r_ros.synth.poses import Controls, rotations, skeleton, trunk
from p2r_ros.synth.scene import InteractionSpec, Motion

REACH_KINDS = ('open_close', 'switch', 'put_in', 'put_on', 'grab_from', GRAB)
SEATED_KINDS = ('sit', 'type', 'lie')
_CHAIN_TOLERANCE = 0.05  # metres a path's end points may be off where the person is or goes
_WRIST_SHORT = 0.03  # the wrist stops this short of a contact: the hand covers the rest
_COMFORT = 0.86  # comfortable reach as a fraction of the arm's length
_NEAREST = 0.3  # metres ahead of the feet that a contact must be to be reached in front
_LIE_DRIFT = 0.12  # sit this far inside a bed's edge before lying down
# Channels and amplitudes (rad, or m for wrists) of the smooth posture noise over a sequence.
_NOISE = {'yaw': 0.012, 'pitch': 0.01, 'roll': 0.008, 'spine': 0.015, 'head': 0.04,
          'wrist_rel': 0.008}


def perform(body: Body, start_xy: np.ndarray, start_yaw: float,
            legs: list[tuple[np.ndarray, InteractionSpec]], rng: np.random.Generator,
            fps: float = 30.0, style: Behaviour = VIRTUALHOME) -> Motion:
    """Perform `legs` (walk along each path, then do its interaction) starting at rest.

    Each path runs from where the person is (start_xy, then the previous spec.stand_xy) to its
    spec.stand_xy. The sequence starts and ends with a few idle seconds and sometimes pauses
    between legs. Each interaction lasts spec.duration_s, transitions included, or the least its
    motion needs if that is longer (about 3.5 s to sit, 5 s to type, 6 s to lie, 2.3 s to reach,
    5 s to open and close). A pause (kind 'idle', p2r_ros.synth.pauses) stands still for its
    duration. `style` sets how people sit and lie (p2r_ros.synth.behaviour).
    extras['segments'] lists (leg_index, first_frame, end_frame_exclusive) of each interaction.
    Raises ValueError on malformed input.
    """
    start_xy, start_yaw, fps = _check_inputs(body, start_xy, start_yaw, legs, rng, fps)
    stance = Stance.at(body, start_xy, start_yaw)
    chunks = [_idle(body, stance, rng.uniform(0.8, 2.5), rng, fps)]
    segments = []
    for index, (path, spec) in enumerate(legs):
        if index > 0 and rng.random() < 0.3:
            chunks.append(_idle(body, stance, rng.uniform(0.3, 1.5), rng, fps))
        moves, stance = walk(body, stance, np.asarray(path, dtype=np.float64), rng, fps)
        chunks += moves
        first = sum(c.controls.frames for c in chunks)
        # Stepping up to the object and back to the stand point belongs to the interaction: it
        # is where the body enters the object's footprint (onto a seat, up to a counter), and
        # the next walk then starts where its path does.
        approach, stance = _approach(body, stance, spec, rng, fps)
        act, stance = _interact(body, stance, spec, rng, fps, style)
        leave, stance = shuffle(body, stance, np.asarray(spec.stand_xy, dtype=np.float64),
                                stance.yaw, rng, fps)
        chunks += [replace(c, action=spec.kind, item=spec.item_index)
                   for c in (*approach, act, *leave)]
        segments.append((index, first, sum(c.controls.frames for c in chunks)))
    chunks.append(_idle(body, stance, rng.uniform(0.8, 2.5), rng, fps))
    controls = Controls.concatenate([c.controls for c in chunks])
    _add_noise(controls, body, rng, fps)
    joints = skeleton(body, controls).astype(np.float32)
    sizes = [c.controls.frames for c in chunks]
    action = np.repeat(np.array([ACTION_INDEX[c.action] for c in chunks], dtype=np.int8), sizes)
    item = np.repeat(np.array([c.item for c in chunks], dtype=np.int16), sizes)
    return Motion(joints=joints, fps=fps, action=action, active_item=item,
                  extras={'segments': segments})


# --- input checks --------------------------------------------------------------------------------

def _vector(value: object, size: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (size,) or not np.isfinite(arr).all():
        raise ValueError(f'{name} must be {size} finite numbers, got {value!r}')
    return arr


def _check_spec(spec: object, index: int) -> None:
    if not isinstance(spec, InteractionSpec):
        raise ValueError(f'leg {index}: spec must be an InteractionSpec, got {type(spec)}')
    if spec.kind not in (*INTERACTIONS, GRAB, PAUSE, SQUAT, EXERCISE):
        raise ValueError(f'leg {index}: unknown interaction kind {spec.kind!r}')
    if not isinstance(spec.item_index, int | np.integer) or not -1 <= spec.item_index < 2 ** 15:
        raise ValueError(f'leg {index}: item_index must be an int16 index, got '
                         f'{spec.item_index!r}')
    _vector(spec.stand_xy, 2, f'leg {index}: stand_xy')
    _vector(spec.contact, 3, f'leg {index}: contact')
    _vector([spec.facing_yaw, spec.duration_s], 2, f'leg {index}: facing_yaw, duration_s')
    if spec.duration_s <= 0:
        raise ValueError(f'leg {index}: duration_s must be positive, got {spec.duration_s}')
    if spec.kind in SEATED_KINDS:
        if spec.seat is None:
            raise ValueError(f'leg {index}: {spec.kind} needs a seat')
        _vector(spec.seat, 3, f'leg {index}: seat')
    if spec.kind == 'lie':
        if spec.head_xy is None:
            raise ValueError(f'leg {index}: lie needs head_xy')
        _vector(spec.head_xy, 2, f'leg {index}: head_xy')


def _check_inputs(body: Body, start_xy: np.ndarray, start_yaw: float, legs: list,
                  rng: np.random.Generator, fps: float) -> tuple[np.ndarray, float, float]:
    if not isinstance(body, Body):
        raise ValueError(f'body must be a Body, got {type(body)}')
    if not isinstance(rng, np.random.Generator):
        raise ValueError('rng must be a numpy.random.Generator')
    start = _vector(start_xy, 2, 'start_xy')
    yaw, fps = _vector([start_yaw, fps], 2, 'start_yaw, fps')
    if not 1.0 <= fps <= 1000.0:
        raise ValueError(f'fps must be within [1, 1000], got {fps}')
    if not isinstance(legs, list | tuple) or not legs:
        raise ValueError('legs must be a non-empty list of (path, spec)')
    here = start
    for index, leg in enumerate(legs):
        if not isinstance(leg, list | tuple) or len(leg) != 2:
            raise ValueError(f'leg {index} must be a (path, spec) pair')
        path, spec = np.asarray(leg[0], dtype=np.float64), leg[1]
        if path.ndim != 2 or path.shape[1] != 2 or len(path) < 2:
            raise ValueError(f'leg {index}: path must have shape (P >= 2, 2), got {path.shape}')
        if not np.isfinite(path).all():
            raise ValueError(f'leg {index}: path contains NaN or infinite values')
        _check_spec(spec, index)
        if np.linalg.norm(path[0] - here) > _CHAIN_TOLERANCE:
            raise ValueError(f'leg {index}: path starts at {path[0]}, but the person is at {here}')
        if np.linalg.norm(path[-1] - spec.stand_xy) > _CHAIN_TOLERANCE:
            raise ValueError(f'leg {index}: path ends at {path[-1]}, not at stand_xy '
                             f'{spec.stand_xy}')
        here = np.asarray(spec.stand_xy, dtype=np.float64)
    return start, float(yaw), float(fps)


# --- small building blocks -----------------------------------------------------------------------

def _times(duration: float, fps: float) -> np.ndarray:
    return np.arange(max(int(round(duration * fps)), 1)) / fps


def _events(rng: np.random.Generator, t: np.ndarray, rate: float, amplitude: float,
            move: float) -> np.ndarray:
    """A signal that moves to random levels at random times, back to 0 by the end.

    Weight shifts, head turns and posture changes: minimum-jerk moves of `move` seconds.
    """
    duration = t[-1] if len(t) else 0.0
    if duration < 2.5 * move:
        return np.zeros_like(t)
    count = rng.poisson(rate * duration)
    if count == 0:
        return np.zeros_like(t)
    starts = np.sort(rng.uniform(0.0, duration - 2.2 * move, count))
    starts = np.append(starts, duration - move)
    levels = np.append(rng.uniform(-amplitude, amplitude, count), 0.0)
    jumps = np.diff(np.concatenate([[0.0], levels]))
    return jumps @ ramp(t[None], starts[:, None], starts[:, None] + move)


def _fidget(body: Body, rng: np.random.Generator, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Offsets for the neck (T, 2: nods, head turns) and trunk flexion (T,: posture changes)."""
    k = body.fidget
    head = np.stack([_events(rng, t, 0.25, 0.2 * k, 0.6),
                     _events(rng, t, 0.4, 0.7 * k, rng.uniform(0.4, 0.7))], axis=-1)
    return head, _events(rng, t, 0.15, 0.06 * k, 1.0)


def _add_noise(controls: Controls, body: Body, rng: np.random.Generator, fps: float) -> None:
    """Smooth posture noise (three random sinusoids of 0.1-0.8 Hz per channel), in place.

    Only angles and relative wrist targets get noise: planted feet and contact targets stay exact.
    """
    t = (np.arange(controls.frames) / fps).astype(np.float32)  # float32: vectorised sines
    for name, amplitude in _NOISE.items():
        value = getattr(controls, name)
        width = int(np.prod(value.shape[1:]))
        freq = rng.uniform(0.1, 0.8, (3, width)).astype(np.float32)
        phase = rng.uniform(0.0, 2 * np.pi, (3, width)).astype(np.float32)
        amp = amplitude * body.fidget * rng.uniform(0.3, 1.0, (3, width)) / np.sqrt(3)
        waves = np.sin(np.float32(2 * np.pi) * t[:, None, None] * freq + phase)
        wave = np.einsum('kw,tkw->tw', amp.astype(np.float32), waves)
        setattr(controls, name, value + wave.reshape(value.shape))


def _idle(body: Body, stance: Stance, duration: float, rng: np.random.Generator,
          fps: float) -> Chunk:
    """Standing still: weight shifts between the feet, head turns, arm adjustments."""
    t = _times(duration, fps)
    c = standing(body, stance, len(t))
    shift = np.clip(_events(rng, t, 0.3, body.fidget, rng.uniform(0.7, 1.1)), -1.0, 1.0)
    c.root[:, :2] += np.outer(0.3 * shift, stance.feet[0] - stance.center)
    c.roll += 0.035 * shift
    c.spine[:, 1] -= 0.02 * shift
    head, flex = _fidget(body, rng, t)
    c.head += head
    c.spine[:, 0] += flex
    if t[-1] > 3.0 and not stance.carrying and rng.random() < 0.4:
        c.wrist_rel += _arm_gesture(body, rng, t)
    return Chunk(c, 'idle')


def _squat(body: Body, stance: Stance, duration: float, rng: np.random.Generator,
           fps: float) -> Chunk:
    """Squats on the spot, hands free: as many repetitions as fit in `duration`.

    Each goes down to a pelvis 0.35-0.6 m above the floor and back up in 1.1-3 s (HDM05's
    squats take 1.1-1.6 s), with a hold of up to a second at the bottom. The body stays balanced
    over the feet, not behind them as on a seat: the pelvis goes back by a tenth to a quarter of
    its drop while the trunk leans forward, the arms come forward (or the hands to the hips), and
    the heels of most people rise at the bottom.
    """
    t = _times(duration, fps)
    c = standing(body, stance, len(t))
    depth = body.pelvis_height - rng.uniform(0.35, 0.6)
    period, hold = rng.uniform(1.1, 3.0), rng.uniform(0.0, 1.0)
    reps = max(int((t[-1] - 0.4) // (period + hold)), 1)
    down = np.zeros_like(t)
    for rep in range(reps):
        start = 0.2 + rep * (period + hold)
        down += pulse(t, start, start + 0.5 * period, start + 0.5 * period + hold,
                      start + period + hold)
    forward = _facing(stance.yaw)
    lean = rng.uniform(0.35, 0.75)
    c.root[:, :2] -= np.outer(depth * rng.uniform(0.1, 0.25) * down, forward)
    c.root[:, 2] -= depth * down
    c.pitch = lean * 0.6 * down
    c.spine[:, 0] += lean * 0.4 * down
    arms_forward = rng.random() < 0.7
    held = arm_targets(body, np.full(2, 1.45 if arms_forward else 0.1),
                       np.full(2, 0.2 if arms_forward else 2.0), body.arm_abduction,
                       0.0 if arms_forward else -0.6)
    c.wrist_rel += down[:, None, None] * (held - rest_arms(body, False))[None]
    if rng.random() < 0.6:
        for s in (0, 1):
            c.ankle[:, s], c.toe[:, s] = heel_raised(body, s, stance.feet[s], stance.feet_yaw[s],
                                                     rng.uniform(0.2, 0.6) * down)
    head, _ = _fidget(body, rng, t)
    c.head += 0.5 * head - 0.3 * lean * down[:, None] * np.array([1.0, 0.0])
    return Chunk(c, SQUAT)


def _arm_gesture(body: Body, rng: np.random.Generator, t: np.ndarray) -> np.ndarray:
    """(T, 2, 3) offsets that take the relaxed arms to a held pose and back.

    The pose: hands clasped in front, arms crossed, or one hand raised (a phone, the face).
    """
    choice = rng.integers(3)
    flex, elbow, inward = np.full(2, 0.45), np.full(2, 1.2), np.full(2, 0.7)
    if choice == 1:
        flex, elbow, inward = np.full(2, 0.5), np.full(2, 1.9), np.full(2, 1.0)
    elif choice == 2:
        side = rng.integers(2)
        flex[1 - side], elbow[1 - side], inward[1 - side] = 0.04, body.elbow_bend, 0.0
        flex[side], elbow[side], inward[side] = 0.55, 2.0, 0.5
    pose = arm_targets(body, flex, elbow, body.arm_abduction * 0.5, inward)
    start = rng.uniform(0.2, t[-1] - 2.6)
    end = rng.uniform(start + 1.5, t[-1] - 0.9)
    weight = pulse(t, start, start + 0.8, end, end + 0.8)
    return weight[:, None, None] * (pose - rest_arms(body, False))[None]


def _look(stance_yaw: np.ndarray, origin: np.ndarray, target: np.ndarray,
          trunk_pitch: np.ndarray) -> np.ndarray:
    """(T, 2) neck pitch and yaw that point the face from `origin` toward `target`."""
    d = target - origin
    yaw = np.clip(wrap_angle(np.arctan2(d[..., 1], d[..., 0]) - stance_yaw), -1.0, 1.0)
    down = np.arctan2(-d[..., 2], np.linalg.norm(d[..., :2], axis=-1))
    return np.stack([np.clip(down - trunk_pitch, -0.5, 0.8), yaw], axis=-1)


# --- approach and dispatch -----------------------------------------------------------------------

def _facing(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw), np.sin(yaw)])


def _stand_off(body: Body, rng: np.random.Generator) -> float:
    """How far in front of a seat's pelvis point the feet stand before sitting (calves at the edge).
    """
    return rng.uniform(0.26, 0.34) * body.stature / 1.7


def _approach(body: Body, stance: Stance, spec: InteractionSpec, rng: np.random.Generator,
              fps: float) -> tuple[list[Chunk], Stance]:
    """Step (and turn) from the end of the walk to where the interaction starts, facing it."""
    if spec.kind in (PAUSE, SQUAT, EXERCISE):  # turn on the spot to face wherever it faces
        return shuffle(body, stance, np.asarray(spec.stand_xy, dtype=np.float64), spec.facing_yaw,
                       rng, fps)
    if spec.kind in ('sit', 'type'):
        center = np.asarray(spec.seat[:2]) + _facing(spec.facing_yaw) * _stand_off(body, rng)
        return shuffle(body, stance, center, spec.facing_yaw, rng, fps)
    if spec.kind == 'lie':
        sit_xy, away = _bed_edge(spec, body)
        center = sit_xy + away * _stand_off(body, rng)
        return shuffle(body, stance, center, float(np.arctan2(away[1], away[0])), rng, fps)
    center = np.asarray(spec.stand_xy, dtype=np.float64)
    contact = np.asarray(spec.contact, dtype=np.float64)
    forward = _facing(spec.facing_yaw)
    ahead = (contact[:2] - center) @ forward
    if ahead < _NEAREST:  # too close to work the thing in front: step back
        center = center - forward * min(_NEAREST - ahead, 0.35)
    target = Stance.at(body, center, spec.facing_yaw, stance.carrying)
    side = _reach_side(body, stance, spec.kind)
    _, shoulder, dist = _reach_posture(body, target, contact, side, 0.5)
    length = body.arms[side].sum()
    if dist > 0.92 * length:  # step closer: bring the shoulder within comfortable reach
        gap = contact[:2] - shoulder[:2]
        flat = np.linalg.norm(gap)
        rise = abs(contact[2] - shoulder[2])
        # never closer than _NEAREST: a low contact is reached by bending, not by stepping in
        wanted = max(np.sqrt(max((_COMFORT * length) ** 2 - rise ** 2, 0.0)), _NEAREST)
        center = center + gap / max(flat, 1e-9) * min(max(flat - wanted, 0.0), 0.6)
    return shuffle(body, stance, center, spec.facing_yaw, rng, fps)


def _interact(body: Body, stance: Stance, spec: InteractionSpec, rng: np.random.Generator,
              fps: float, style: Behaviour) -> tuple[Chunk, Stance]:
    if spec.kind == PAUSE:
        return _idle(body, stance, spec.duration_s, rng, fps), stance  # perform labels it
    if spec.kind == SQUAT:
        return _squat(body, stance, spec.duration_s, rng, fps), stance
    if spec.kind == EXERCISE:
        moves = exercise(body, stance, _times(spec.duration_s, fps), rng, spec.jog)
        return Chunk(moves, EXERCISE), stance
    if spec.kind in REACH_KINDS:
        return _reach(body, stance, spec, rng, fps)
    return _seated(body, stance, spec, rng, fps, style)


# --- reaching ------------------------------------------------------------------------------------

def _reach_side(body: Body, stance: Stance, kind: str) -> int:
    """The dominant hand reaches, unless it is busy carrying something it is not putting away."""
    if stance.carrying and kind not in ('put_in', 'put_on'):
        return 1 - body.dominant
    return body.dominant


def _reach_posture(body: Body, stance: Stance, target: np.ndarray, side: int,
                   stoop: float) -> tuple[dict, np.ndarray, float]:
    """The least effortful posture that brings the shoulder within comfortable reach of `target`.

    Candidates combine trunk flexion (0-83 degrees, split between the hips and the spine) with
    crouching (pelvis down to 0.42 m, heels rising in a deep crouch); the pelvis moves back to keep
    balance. Effort weighs flexion against crouching by the person's `stoop` preference; a reach
    beyond _COMFORT of the arm, or cramped closer than 0.3 of it, costs more. Targets above the
    shoulders raise the heels. Returns the posture, its shoulder position and its reach distance.
    """
    psi = stance.yaw
    center = stance.center
    cz, sz = np.cos(psi), np.sin(psi)
    rel = target[:2] - center
    local = np.array([cz * rel[0] + sz * rel[1], -sz * rel[0] + cz * rel[1]])
    twist = float(np.clip(np.arctan2(local[1] - SIDE_SIGN[side] * 0.18, max(local[0], 0.1)),
                          -0.6, 0.6)) * 0.8
    deepest = max(body.pelvis_height - 0.42, 0.05)
    flex, crouch = np.meshgrid(np.linspace(0.0, 1.45, 12), np.linspace(0.0, deepest, 6))
    flex, crouch = flex.ravel(), crouch.ravel()
    back = 0.13 * np.sin(flex) + 0.45 * crouch
    shoulder_z = body.pelvis_height + 0.47 * body.stature / 1.7
    tiptoe = np.clip(target[2] - shoulder_z - 0.3, 0.0, 0.05) + 0.2 * np.maximum(crouch - 0.25,
                                                                                0.0)
    n = len(flex)
    root = np.column_stack([center[0] - cz * back, center[1] - sz * back,
                            body.pelvis_height - crouch + tiptoe])
    joints, _ = trunk(body, root, np.full(n, psi + 0.3 * twist), 0.55 * flex, np.zeros(n),
                      np.column_stack([0.45 * flex, np.zeros(n), np.full(n, 0.7 * twist)]),
                      np.zeros((n, 2)))
    shoulder = joints[:, JOINT_INDEX['left_shoulder'] + side]
    dist = np.linalg.norm(target - shoulder, axis=1)
    length = body.arms[side].sum()
    effort = (0.5 + 1.5 * (1 - stoop)) * (flex / 1.2) ** 2 \
        + (0.5 + 1.5 * stoop) * (crouch / 0.45) ** 2
    cost = effort + 60 * (np.maximum(dist - _COMFORT * length, 0) / length) ** 2 \
        + 20 * (np.maximum(0.3 * length - dist, 0) / length) ** 2
    best = int(np.argmin(cost))
    posture = {'flex': flex[best], 'crouch': crouch[best], 'back': back[best],
               'twist': twist, 'tiptoe': tiptoe[best]}
    return posture, shoulder[best], float(dist[best])


def _reach(body: Body, stance: Stance, spec: InteractionSpec, rng: np.random.Generator,
           fps: float) -> tuple[Chunk, Stance]:
    """Reach the hand to spec.contact and do the kind's gesture there, then return.

    switch: press and release; open_close: pull the door back along an arc (stepping back for a
    door that swings toward the person), pause, push it closed; put_in / put_on: in from the front
    or down from above, let go; grab_from / grab: close the hand, lift, carry.
    """
    kind = spec.kind
    side = _reach_side(body, stance, kind)
    contact = np.asarray(spec.contact, dtype=np.float64)
    stoop = float(np.clip(body.stoop + rng.normal(0.0, 0.2), 0.0, 1.0))
    posture, shoulder, _ = _reach_posture(body, stance, contact, side, stoop)
    approach = contact - shoulder
    target = contact - _WRIST_SHORT * approach / max(np.linalg.norm(approach), 1e-9)
    forward = np.append(_facing(stance.yaw), 0.0)
    rest_wrist = shoulder + 0.55 * body.arms[side].sum() * np.array([0.0, 0.0, -1.0])
    reach_s = float(np.clip(0.5 + 0.8 * np.linalg.norm(target - rest_wrist), 0.6, 1.4)
                    * rng.uniform(0.9, 1.15))
    back_s = reach_s * rng.uniform(0.85, 1.05)
    # the gesture at the contact: key times (from contact) and wrist targets
    hold = rng.uniform(0.2, 0.5)
    gesture_t, gesture_p = [0.0], [target]
    via = None
    if kind == 'switch':
        gesture_t += [0.15, 0.3, 0.3 + hold]
        gesture_p += [target + 0.015 * forward, target, target]
    elif kind == 'open_close':
        lateral = np.array([-forward[1], forward[0], 0.0]) * rng.choice([-1.0, 1.0])
        # pulled back toward the body along an arc, but kept in front of it
        swing = min(rng.uniform(0.22, 0.35), max((target[:2] - stance.center) @ forward[:2]
                                                 - _NEAREST + 0.05, 0.05))
        opened = target - forward * swing + lateral * rng.uniform(0.08, 0.2)
        pull, pause, push = rng.uniform(0.8, 1.2), rng.uniform(0.4, 1.5), rng.uniform(0.7, 1.0)
        gesture_t += [0.2, 0.2 + pull, 0.2 + pull + pause, 0.2 + pull + pause + push,
                      0.4 + pull + pause + push]
        gesture_p += [target, opened, opened, target, target]
    elif kind in ('put_in', 'put_on'):
        via = target - forward * 0.12 if kind == 'put_in' else target + np.array([0, 0, 0.08])
        gesture_t += [hold + 0.2]
        gesture_p += [target]
    else:  # grab_from, grab
        gesture_t += [hold + 0.2, hold + 0.5]
        gesture_p += [target, target + np.array([0.0, 0.0, 0.04])]
    minimum = reach_s + gesture_t[-1] + back_s
    extra = max(spec.duration_s - minimum, 0.0)
    linger = min(0.6 * extra, 2.0)  # extra time: a longer hold at the contact, then standing by
    gesture_t = np.array(gesture_t)
    gesture_t[-1] += linger
    contact_t = reach_s + gesture_t
    done = contact_t[-1] + back_s
    t = _times(done + extra - linger, fps)
    first = target if via is None else via
    path_t = np.concatenate([[0.0, 0.8 * reach_s], contact_t, [done]])
    path_p = np.vstack([first, first, *gesture_p, gesture_p[-1]])
    c = standing(body, stance, len(t))
    wrist = keyframes(t, path_t, path_p)
    hand = keyframes(t, [0.15 * reach_s, reach_s, contact_t[-1], done], [0, 1, 1, 0])
    body_w = keyframes(t, [0.0, 0.85 * reach_s, contact_t[-1] + 0.2 * back_s, done], [0, 1, 1, 0])
    c.wrist_world[:, side] = wrist
    c.wrist_blend[:, side] = hand
    # the hand comes back empty, or holding what it grabbed
    carrying = kind in ('grab_from', GRAB) or (stance.carrying and kind not in ('put_in',
                                                                               'put_on'))
    c.wrist_rel[:, side] = keyframes(t, [contact_t[-1], done], np.stack([
        rest_arms(body, stance.carrying)[side], rest_arms(body, carrying)[side]]))
    # the body: flex, crouch, twist toward the target, heels up for high or deep reaches
    back = posture['back'] * body_w
    c.root[:, :2] -= np.outer(back, forward[:2])
    c.root[:, 2] += (posture['tiptoe'] - posture['crouch']) * body_w
    c.yaw = c.yaw + 0.3 * posture['twist'] * body_w
    c.pitch = 0.55 * posture['flex'] * body_w
    c.spine[:, 0] += 0.45 * posture['flex'] * body_w
    c.spine[:, 2] += 0.7 * posture['twist'] * body_w
    steps_back = kind == 'open_close' and contact[2] > 0.5 and rng.random() < 0.6
    if steps_back:
        c.ankle, c.toe = _step_back_and_forth(body, stance, contact_t, rng, t)
        c.root[:, :2] += c.ankle[:, :, :2].mean(axis=1) - stance.center
    elif posture['tiptoe'] > 0:
        lift = posture['tiptoe'] * body_w
        for s in (0, 1):
            pitch0, length = body.foot_pitch[s], body.legs[s, 2]
            theta = np.arcsin(np.clip(np.sin(pitch0) + lift / length, -1, 1)) - pitch0
            c.ankle[:, s], c.toe[:, s] = heel_raised(body, s, stance.feet[s], stance.feet_yaw[s],
                                                     theta)
    gaze = keyframes(t, [0.0, 0.6 * reach_s, contact_t[-1], done], [0, 1, 1, 0])
    eye = c.root + np.array([0.0, 0.0, 0.6 * body.stature / 1.7])
    look = _look(c.yaw + c.spine[:, 2], eye, contact, c.pitch + c.spine[:, 0])
    head, flex = _fidget(body, rng, t)
    c.head = (c.head + 0.3 * head) * (1 - gaze[:, None]) + look * gaze[:, None]
    c.spine[:, 0] += 0.3 * flex
    end = Stance(stance.feet, stance.feet_yaw, stance.yaw, carrying)
    return Chunk(c, spec.kind, spec.item_index), end


def _step_back_and_forth(body: Body, stance: Stance, contact_t: np.ndarray,
                         rng: np.random.Generator, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Feet that step back while a door is pulled open and forward again while it is pushed."""
    forward = _facing(stance.yaw)
    back = stance.center - forward * rng.uniform(0.12, 0.2)
    period = rng.uniform(0.4, 0.5)
    lead = int(rng.random() < 0.5)
    out, _, _, _, moved = step_plan(body, stance, [(back, stance.yaw)], lead, contact_t[1],
                                    period, 0.02)
    home, _, _, _, _ = step_plan(body, moved, [(stance.center, stance.yaw)], lead,
                                 contact_t[3] - 0.1, period, 0.02)
    ankle_out, toe_out = feet_tracks(body, out, t)
    ankle_home, toe_home = feet_tracks(body, home, t)
    later = (t >= contact_t[3] - 0.1)[:, None, None]
    return np.where(later, ankle_home, ankle_out), np.where(later, toe_home, toe_out)


# --- sitting, typing, lying ----------------------------------------------------------------------

def _bed_edge(spec: InteractionSpec, body: Body) -> tuple[np.ndarray, np.ndarray]:
    """Where to sit on the bed's edge before lying down, and the direction away from the bed.

    The person sits on the long side nearest stand_xy: from the lying pelvis point (spec.seat) out
    across the bed's axis (toward head_xy) toward where they stand, stopping short of the feet.
    """
    seat = np.asarray(spec.seat[:2], dtype=np.float64)
    axis = np.asarray(spec.head_xy, dtype=np.float64) - seat
    axis = axis / max(np.linalg.norm(axis), 1e-9)
    out = np.asarray(spec.stand_xy, dtype=np.float64) - seat
    across = out - (out @ axis) * axis
    if np.linalg.norm(across) > 0.05:
        away = across / np.linalg.norm(across)
    elif np.linalg.norm(out) > 0.05:
        away = out / np.linalg.norm(out)
    else:
        away = _facing(spec.facing_yaw)
    reach = out @ away
    inside = np.clip(reach - 0.3 * body.stature / 1.7 - _LIE_DRIFT, 0.0, max(reach, 0.0))
    return seat + away * inside, away


def _seated_pose(body: Body, center: np.ndarray, yaw: float, height: float,
                 rng: np.random.Generator, style: Behaviour) -> dict:
    """Seated targets with the pelvis at `center`, joint `height` above the floor, facing `yaw`.

    The pelvis tilts back, the spine makes up most of it; each knee bends to 90-110 degrees with
    the foot flat on the floor, the thigh sloping as the seat height requires (feet dangle from a
    seat too high to reach the floor). Hands rest on the thighs; with style's posture variety the
    trunk also reclines and the hands rest in the lap, hold a phone at the chest or lie on armrests.
    """
    tilt = -rng.uniform(0.1, 0.25)
    spine = np.array([-tilt + rng.uniform(0.0, 0.15), 0.0, 0.0])  # upright to slouched
    if style.recline[1] > 0.0:  # reclined: half in the pelvis, half in the spine
        recline = rng.uniform(*style.recline)
        tilt -= 0.5 * recline
        spine[0] -= 0.5 * recline
    root = np.array([*center, height])
    joints, _ = trunk(body, root[None], np.array([yaw]), np.array([tilt]), np.zeros(1),
                      spine[None], np.zeros((1, 2)))
    hips = joints[0, [JOINT_INDEX['left_hip'], JOINT_INDEX['right_hip']]]
    forward = _facing(yaw)
    normal = np.array([-forward[1], forward[0]])
    feet = np.zeros((2, 3))
    hands = np.zeros((2, 3))
    for s in (0, 1):
        thigh, shank = body.legs[s, 0], body.legs[s, 1]
        knee = rng.uniform(np.pi / 2, 1.9)
        c = knee - np.pi / 2  # shank leans forward by c minus the thigh's downward slope
        radius = np.hypot(thigh + shank * np.sin(c), shank * np.cos(c))
        phase = np.arctan2(shank * np.cos(c), thigh + shank * np.sin(c))
        drop = hips[s, 2] - body.ankle_height
        slope = np.clip(np.arcsin(np.clip(drop / radius, -1, 1)) - phase, -0.35, 0.6)
        down = thigh * np.sin(slope) + shank * np.cos(c - slope)
        ahead = thigh * np.cos(slope) + shank * np.sin(c - slope)
        if hips[s, 2] - down < body.ankle_height:  # low seat: knees up, feet further out
            down = drop
            ahead = np.sqrt(max(radius ** 2 - drop ** 2, 0.0))
        hip_ahead = (hips[s, :2] - center) @ forward
        lateral = (hips[s, :2] - center) @ normal + SIDE_SIGN[s] * rng.uniform(0.0, 0.05)
        feet[s] = [*(center + forward * (hip_ahead + ahead) + normal * lateral),
                   hips[s, 2] - down]
        on_thigh = hips[s, :2] + forward * thigh * np.cos(slope) * rng.uniform(0.45, 0.7)
        hands[s] = [*on_thigh, hips[s, 2] - thigh * np.sin(slope) * 0.55 + 0.08]
    if style.seated_hands_p[0] < 1.0:
        hands = _seated_hands(hands, root, forward, normal, rng, style)
    return {'root': root, 'pitch': tilt, 'spine': spine, 'feet': feet, 'hands': hands,
            'dangling': bool((feet[:, 2] > body.ankle_height + 0.01).any())}


def _seated_hands(on_thighs: np.ndarray, root: np.ndarray, forward: np.ndarray,
                  normal: np.ndarray, rng: np.random.Generator, style: Behaviour) -> np.ndarray:
    """(2, 3) seated wrist targets: on the thighs, in the lap, a phone at the chest, armrests."""
    where = int(rng.choice(4, p=style.seated_hands_p))
    if where == 0:
        return on_thighs
    ahead, apart, up = ((0.16, 0.07, 0.1), (0.28, 0.05, 0.32), (0.02, 0.3, 0.12))[where - 1]
    ahead, up = ahead * rng.uniform(0.85, 1.15), up * rng.uniform(0.85, 1.15)
    return np.stack([np.r_[root[:2] + forward * ahead + normal * side * apart, root[2] + up]
                     for side in SIDE_SIGN])


def _seated(body: Body, stance: Stance, spec: InteractionSpec, rng: np.random.Generator,
            fps: float, style: Behaviour) -> tuple[Chunk, Stance]:
    """Sit down (trunk leaning forward), do the seated part, stand up (1-1.5 s).

    sit holds with fidgets; type moves both wrists onto the desk at spec.contact and types; lie
    sits on the bed's edge, swings the legs up and lays the torso toward spec.head_xy, holds, and
    gets back up to sitting. Feet step forward once seated and back before standing.
    """
    kind = spec.kind
    psi = stance.yaw
    forward = _facing(psi)
    seat = np.asarray(spec.seat, dtype=np.float64)
    sit_xy = _bed_edge(spec, body)[0] if kind == 'lie' else seat[:2] + np.array(
        [[forward[0], -forward[1]], [forward[1], forward[0]]]) @ rng.uniform(-0.02, 0.02, 2)
    pose = _seated_pose(body, sit_xy, psi, seat[2] + rng.uniform(0.085, 0.115), rng, style)
    down_s, up_s = rng.uniform(*style.sit_down_s), rng.uniform(*style.stand_up_s)
    seated_s = spec.duration_s - down_s - up_s  # what is left for the seated part
    # feet step out once seated, and back before standing, when there is time for it
    feet_s = rng.uniform(0.85, 1.1)
    if kind == 'lie' or pose['dangling'] or seated_s < 2 * feet_s + 1.5:
        feet_s = 0.0
    if kind == 'sit':
        middle = max(seated_s - 2 * feet_s, 1.0)
    elif kind == 'type':
        middle = max(seated_s - 2 * feet_s, 2.5)
    else:  # lying down and getting up go faster when time is short
        lie_s, rise_s = rng.uniform(1.6, 2.4), rng.uniform(1.6, 2.4)
        hurry = float(np.clip((seated_s - 1.0) / (lie_s + rise_s), 0.6, 1.0))
        lie_s, rise_s = lie_s * hurry, rise_s * hurry
        middle = max(seated_s, lie_s + rise_s + 1.0)
    seated_at = down_s
    middle_from = down_s + feet_s
    middle_to = middle_from + middle
    rise_at = middle_to + feet_s
    t = _times(rise_at + up_s, fps)
    end_t = rise_at + up_s
    c = standing(body, stance, len(t))
    stand_root = c.root[0].copy()
    # pelvis: back over the seat and down (down lags, and with style.hip_delay so does back),
    # then forward over the feet (by style.hip_lead of the stand-up) and up
    go_xy = ramp(t, style.hip_delay * seated_at, seated_at) \
        - ramp(t, rise_at, rise_at + style.hip_lead * up_s)
    go_z = ramp(t, 0.08 * down_s, seated_at) - ramp(t, rise_at + 0.15 * up_s, end_t)
    c.root = stand_root + np.column_stack([go_xy, go_xy, go_z]) * (pose['root'] - stand_root)
    sat = ramp(t, 0.0, seated_at) - ramp(t, rise_at, end_t)
    lean = rng.uniform(0.35, 0.6) * np.sin(np.pi * np.clip(t / seated_at, 0, 1)) ** 2 \
        + rng.uniform(0.5, 0.75) * np.sin(np.pi * np.clip((t - rise_at) / (0.8 * up_s), 0, 1)) ** 2
    c.pitch = pose['pitch'] * sat + 0.6 * lean
    c.spine = c.spine + np.outer(sat, pose['spine'])
    c.spine[:, 0] += 0.4 * lean
    c.head[:, 0] += 0.15 * lean
    hands = ramp(t, 0.3 * seated_at, seated_at) - ramp(t, rise_at, rise_at + 0.7 * up_s)
    c.wrist_world[:] = pose['hands']
    c.wrist_blend[:] = hands[:, None]
    if feet_s > 0:
        c.ankle, c.toe = _seated_feet(body, stance, pose['feet'], seated_at, rise_at - feet_s,
                                      feet_s, rng, t)
    elif pose['dangling']:
        hang = sat[:, None, None]
        c.ankle = c.ankle * (1 - hang) + pose['feet'][None] * hang
    if kind == 'type':
        _type(body, c, pose, spec, rng, t, middle_from, middle_to)
    elif kind == 'lie':
        _lie(body, c, pose, spec, rng, t, middle_from, middle_to, lie_s, rise_s, style)
    else:
        quiet = pulse(t, middle_from, middle_from + 0.5, middle_to - 0.5, middle_to)
        head, flex = _fidget(body, rng, t)
        c.head += head * quiet[:, None]
        c.spine[:, 0] += flex * quiet
    return Chunk(c, kind, spec.item_index), stance


def _seated_feet(body: Body, stance: Stance, seated: np.ndarray, first: float, last: float,
                 span: float, rng: np.random.Generator,
                 t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Feet that step out to the seated position once sitting and back before standing up."""
    lead = int(rng.random() < 0.5)
    half = span / 2
    tracks = []
    for begin, start_xy, goal_xy in ((first, stance.feet, seated[:, :2]),
                                     (last, seated[:, :2], stance.feet)):
        lifted = np.zeros((len(t), 2, 3))
        for k, s in enumerate((lead, 1 - lead)):
            u = np.clip((t - begin - k * half) / (0.8 * half), 0.0, 1.0)
            move = ramp(u, 0.0, 1.0)
            lifted[:, s, :2] = start_xy[s] + np.outer(move, goal_xy[s] - start_xy[s])
            lifted[:, s, 2] = body.ankle_height + 0.025 * np.sin(np.pi * u)
        tracks.append(lifted)
    return np.where((t >= last)[:, None, None], tracks[1], tracks[0]), flat_feet(
        body, stance.feet, stance.feet_yaw)[1][None].repeat(len(t), axis=0)


def _type(body: Body, c: Controls, pose: dict, spec: InteractionSpec, rng: np.random.Generator,
          t: np.ndarray, start: float, end: float) -> None:
    """Both wrists onto the desk about 0.05 m above spec.contact, typing in bursts, in place."""
    psi = float(c.yaw[0])
    forward = np.append(_facing(psi), 0.0)
    normal = np.array([-forward[1], forward[0], 0.0])
    contact = np.asarray(spec.contact, dtype=np.float64)
    half = rng.uniform(0.11, 0.16)
    keys = contact + np.array([0.0, 0.0, 0.05]) + np.outer(SIDE_SIGN * half, normal)
    move = rng.uniform(0.7, 1.0)
    # lean forward just enough for both shoulders to reach
    flexes = np.linspace(0.0, 0.7, 8)
    n = len(flexes)
    joints, _ = trunk(body, np.repeat(pose['root'][None], n, 0), np.full(n, psi),
                      pose['pitch'] + 0.6 * flexes, np.zeros(n),
                      np.column_stack([pose['spine'][0] + 0.4 * flexes, np.zeros((n, 2))]),
                      np.zeros((n, 2)))
    shoulders = joints[:, [JOINT_INDEX['left_shoulder'], JOINT_INDEX['right_shoulder']]]
    dist = np.linalg.norm(keys[None] - shoulders, axis=-1) / body.arms.sum(axis=1)[None]
    ok = np.flatnonzero((dist < _COMFORT).all(axis=1))
    flex = flexes[ok[0]] if len(ok) else flexes[-1]
    on_desk = pulse(t, start, start + move, end - move, end)
    c.pitch += 0.6 * flex * on_desk
    c.spine[:, 0] += 0.4 * flex * on_desk
    active = np.clip(2.0 * np.sin(2 * np.pi * rng.uniform(0.1, 0.25) * t + rng.uniform(0, 6)),
                     0.0, 1.0) * on_desk
    for s in (0, 1):
        tap = 0.005 * np.sin(2 * np.pi * rng.uniform(3.0, 5.0) * t + rng.uniform(0, 6)) * active
        drift = 0.01 * np.sin(2 * np.pi * rng.uniform(0.05, 0.15) * t + rng.uniform(0, 6))
        target = keys[s] + np.outer(tap, [0.0, 0.0, 1.0]) + np.outer(drift, normal)
        w = on_desk[:, None]
        c.wrist_world[:, s] = c.wrist_world[:, s] * (1 - w) + target * w
    gaze = rng.uniform(0.0, 0.4)
    c.head[:, 0] += (gaze - 0.2 * flex) * on_desk


def _lie(body: Body, c: Controls, pose: dict, spec: InteractionSpec, rng: np.random.Generator,
         t: np.ndarray, start: float, end: float, lie_s: float, rise_s: float,
         style: Behaviour) -> None:
    """Lie down from sitting on the edge, hold, and sit back up, in place; on the back, or on
    the side as often as style says (rolled most of the way over, the pelvis a little higher).

    The pelvis slides to spec.seat and turns to lie along the bed with the head toward head_xy,
    reclining to supine; legs and hands move in the pelvis frame from their seated places to
    lying ones, so they ride along with the body, lifted over the mattress edge on the way.
    """
    seat = np.asarray(spec.seat, dtype=np.float64)
    head_xy = np.asarray(spec.head_xy, dtype=np.float64)
    sit_yaw = float(c.yaw[0])
    toward_head = np.arctan2(head_xy[1] - seat[1], head_xy[0] - seat[0])
    lying_yaw = sit_yaw + float(wrap_angle(toward_head + np.pi - sit_yaw))
    lying = {'root': np.array([*seat[:2], seat[2] + rng.uniform(0.07, 0.12)]),
             'pitch': -np.pi / 2 + rng.uniform(0.0, 0.1),
             'roll': rng.uniform(-0.15, 0.15), 'spine': np.array([rng.uniform(0.05, 0.2), 0, 0]),
             'head': rng.uniform(0.2, 0.5)}
    if style.side_lying_p > 0.0 and rng.random() < style.side_lying_p:
        lying['roll'] = rng.choice([-1.0, 1.0]) * rng.uniform(1.1, 1.4)
        lying['root'][2] += 0.08
    keys = [start, start + lie_s, end - rise_s, end]
    w = keyframes(t, keys, [0.0, 1.0, 1.0, 0.0])
    frame_sit = rotations(np.array([sit_yaw]), np.array([pose['pitch']]), np.zeros(1))[0]
    # limb targets in the pelvis frame: seated (from the pose), lying (legs out, hands at sides)
    hip = body.offsets[[JOINT_INDEX['left_hip'], JOINT_INDEX['right_hip']]]
    leg = body.legs[:, :2].sum(axis=1) * rng.uniform(0.93, 0.97)
    lying_feet = hip + np.column_stack([np.full(2, 0.04), SIDE_SIGN * 0.03, -leg])
    lying_hands = hip + np.column_stack([np.full(2, 0.08), SIDE_SIGN * 0.15, np.full(2, 0.12)])
    at_start = min(int(np.searchsorted(t, start)), len(t) - 1)
    seated_feet = (c.ankle[at_start] - pose['root']) @ frame_sit
    seated_hands = (pose['hands'] - pose['root']) @ frame_sit
    yaw = sit_yaw + (lying_yaw - sit_yaw) * w
    pitch = pose['pitch'] + (lying['pitch'] - pose['pitch']) * w
    roll = lying['roll'] * w
    root = c.root * (1 - w[:, None]) + lying['root'] * w[:, None]
    frames = rotations(yaw, pitch, roll)
    legs_w = keyframes(t, [start + 0.25 * lie_s, start + lie_s, end - rise_s, end - 0.3 * rise_s],
                       [0.0, 1.0, 1.0, 0.0])[:, None, None]
    feet_local = seated_feet[None] * (1 - legs_w) + lying_feet[None] * legs_w
    hands_local = seated_hands[None] * (1 - w[:, None, None]) + lying_hands[None] * w[:, None, None]
    lift = np.sin(np.pi * legs_w[:, :, 0]) * 0.12
    inside = ((t > start) & (t < end))[:, None]
    ankle = root[:, None] + np.einsum('tij,tsj->tsi', frames, feet_local)
    ankle[..., 2] = np.maximum(ankle[..., 2] + lift, body.ankle_height)
    toe_sit = c.toe[at_start] @ frame_sit
    toe_lie = np.column_stack([np.cos(np.full(2, 0.7)), SIDE_SIGN * 0.2, -np.sin(np.full(2, 0.7))])
    toe_local = toe_sit[None] * (1 - legs_w) + toe_lie[None] * legs_w
    toe = np.einsum('tij,tsj->tsi', frames, toe_local)
    toe /= np.linalg.norm(toe, axis=-1, keepdims=True)
    c.ankle = np.where(inside[..., None], ankle, c.ankle)
    c.toe = np.where(inside[..., None], toe, c.toe)
    c.wrist_world = np.where(inside[..., None], root[:, None] + np.einsum(
        'tij,tsj->tsi', frames, hands_local), c.wrist_world)
    c.root = np.where(inside, root, c.root)
    c.yaw = np.where(inside[:, 0], yaw, c.yaw)
    c.pitch = np.where(inside[:, 0], pitch, c.pitch)
    c.roll = np.where(inside[:, 0], roll, c.roll)
    c.spine = c.spine * (1 - w[:, None]) + lying['spine'] * w[:, None]
    c.head[:, 0] = c.head[:, 0] * (1 - w) + lying['head'] * w
    hold = pulse(t, start + lie_s, start + lie_s + 0.5, end - rise_s - 0.5, end - rise_s)
    c.head[:, 1] += _events(rng, t, 0.3, 0.6 * body.fidget, 0.8) * hold
