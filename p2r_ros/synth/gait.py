"""Footsteps: walking along a path and stepping in place, as per-frame pose controls.

A walk is planned as footsteps first (where and when each foot lands, alternating sides), and the
pelvis then rides over them: it passes over each planted foot a little after heel strike, bobs
twice per stride (highest at mid-stance), sways toward the stance foot and rotates with the
leading hip, while the arms swing against the legs. Everything is a function of a gait phase
phi(t), where heel strike k happens at phi = k, so the curves stay in step however the step
durations vary. Planted feet are pinned: the ankle while the foot is flat, the toe joint while
the heel rises, so nothing slides.
"""

from dataclasses import dataclass, replace

import numpy as np

from p2r_ros.core.geometry import wrap_angle
from p2r_ros.core.skeleton import JOINT_INDEX
from p2r_ros.synth.body import Body
from p2r_ros.synth.poses import Controls

SIDE_SIGN = np.array([1.0, -1.0])  # left foot/arm at +y in the body frame
_HIPS = [JOINT_INDEX['left_hip'], JOINT_INDEX['right_hip']]
_MAX_FOOT_SPEED = 4.3  # m/s; the generator's validity limit for any joint is 5
_PLATEAU = 0.3  # fraction of a swing spent accelerating (and decelerating)
_WALK_LIFT = 0.3  # a walking foot's speed at toe-off and heel strike, fraction of its top
_UNROLL = 0.12  # seconds for the foot to come flat after heel strike
_TURN_COST = 0.3  # extra metres of "effort" per radian turned: steps shorten in curves
_TIP = 0.35  # toe tips ahead of the toe (ball) joint, as a fraction of the ankle-ball bone
_BALL_ROLL = 0.45  # heel-rise angle at which the foot starts rolling on the toe tips
_TOE_OFF_REACH = 0.55  # a planted foot lifts once the hip is this far (x leg) past its toes
_PASS = 0.40  # the pelvis passes over a planted ankle this far (in steps) after its heel strike


# --- timing curves -------------------------------------------------------------------------------

def minimum_jerk(u: np.ndarray) -> np.ndarray:
    """0 -> 1 with zero velocity and acceleration at both ends (u clipped to [0, 1])."""
    u = np.clip(u, 0.0, 1.0)
    return u ** 3 * (10.0 + u * (-15.0 + 6.0 * u))


def smoothstep(u: np.ndarray) -> np.ndarray:
    """0 -> 1 with zero velocity at both ends (u clipped to [0, 1])."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def ramp(t: np.ndarray, start: np.ndarray | float, end: np.ndarray | float) -> np.ndarray:
    """Minimum-jerk rise from 0 at `start` to 1 at `end` (broadcasting)."""
    return minimum_jerk((t - start) / np.maximum(np.subtract(end, start), 1e-9))


def keyframes(t: np.ndarray, times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Minimum-jerk moves between consecutive keyed values, held before the first and after the last.

    values has shape (K, ...) for K increasing key times; equal neighbours make a hold.
    """
    times = np.asarray(times, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    i = np.clip(np.searchsorted(times, t, side='right') - 1, 0, len(times) - 2)
    u = minimum_jerk((t - times[i]) / np.maximum(times[i + 1] - times[i], 1e-9))
    u = u.reshape(u.shape + (1,) * (values.ndim - 1))
    return values[i] + (values[i + 1] - values[i]) * u


def pulse(t: np.ndarray, start: np.ndarray | float, top: np.ndarray | float,
          fall: np.ndarray | float, end: np.ndarray | float) -> np.ndarray:
    """0 before `start`, rising to 1 by `top`, holding, back to 0 from `fall` to `end`."""
    return ramp(t, start, top) - ramp(t, fall, end)


def plateau(u: np.ndarray, edge: float = _PLATEAU, end_speed: float = 0.0) -> np.ndarray:
    """0 -> 1 at a flat top speed, reached from and left for `end_speed` (a fraction of the top
    speed) smoothly over the first and last `edge` of u.

    A swinging foot covers two step lengths in 40 % of a stride; a minimum-jerk profile (peak 1.9
    times the mean) would push fast walkers past the 5 m/s joint-speed limit. A walking foot also
    leaves and meets the floor moving at about the pelvis's speed: starting or stopping at rest
    in the air would leave it behind the pelvis after toe-off, or ahead of it before heel strike,
    beyond the leg's reach.
    """
    u = np.clip(u, 0.0, 1.0)
    a = np.minimum(u, edge) / edge
    b = (np.maximum(u, 1.0 - edge) - (1.0 - edge)) / edge
    rest = 1.0 - end_speed
    rise = edge * (a - rest * (a - a ** 3 + 0.5 * a ** 4))
    fall = edge * (b - rest * (b ** 3 - 0.5 * b ** 4))
    middle = np.clip(u, edge, 1.0 - edge) - edge
    return (rise + middle + fall) / (1.0 - edge + edge * end_speed)


def monotone_cubic(xk: np.ndarray, yk: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Fritsch-Carlson monotone Hermite interpolation, flat at both ends and held beyond them.

    Monotone knots give a monotone curve, so the pelvis never steps back between footholds.
    """
    h = np.diff(xk)
    delta = np.diff(yk) / h
    slope = np.zeros(len(xk))
    if len(xk) > 2:
        d0, d1 = delta[:-1], delta[1:]
        w0, w1 = 2 * h[1:] + h[:-1], h[1:] + 2 * h[:-1]
        same = d0 * d1 > 0
        safe0, safe1 = np.where(same, d0, 1.0), np.where(same, d1, 1.0)
        slope[1:-1] = np.where(same, (w0 + w1) / (w0 / safe0 + w1 / safe1), 0.0)
    xc = np.clip(x, xk[0], xk[-1])
    i = np.clip(np.searchsorted(xk, xc) - 1, 0, len(xk) - 2)
    s = (xc - xk[i]) / h[i]
    h00, h10 = (1 + 2 * s) * (1 - s) ** 2, s * (1 - s) ** 2
    h01, h11 = s * s * (3 - 2 * s), s * s * (s - 1)
    return h00 * yk[i] + h10 * h[i] * slope[i] + h01 * yk[i + 1] + h11 * h[i] * slope[i + 1]


# --- stances and chunks --------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Stance:
    """Where a standing person is: ankle xy of [left, right], their yaws, the body's yaw."""

    feet: np.ndarray  # (2, 2)
    feet_yaw: np.ndarray  # (2,)
    yaw: float
    carrying: bool = False

    @property
    def center(self) -> np.ndarray:
        """Midpoint of the ankles: where the pelvis stands."""
        return self.feet.mean(axis=0)

    @classmethod
    def at(cls, body: Body, center: np.ndarray, yaw: float, carrying: bool = False) -> 'Stance':
        """Feet side by side at the body's stance width, toes out, around `center`."""
        normal = np.array([-np.sin(yaw), np.cos(yaw)])
        feet = np.asarray(center, dtype=np.float64) + np.outer(SIDE_SIGN, normal) \
            * body.stance_width / 2
        return cls(feet, yaw + SIDE_SIGN * body.toe_out, float(wrap_angle(yaw)), carrying)


@dataclass
class Chunk:
    """A stretch of motion with one action label."""

    controls: Controls
    action: str
    item: int = -1


def arm_targets(body: Body, flex: np.ndarray, elbow: np.ndarray, abduct: np.ndarray | float,
                inward: np.ndarray | float = 0.0) -> np.ndarray:
    """(..., 2, 3) wrists relative to the shoulders, heading frame, from shoulder flexion (forward),
    elbow flexion, abduction and the forearm's turn toward the midline; inputs broadcast to (..., 2).
    """
    flex, elbow = np.asarray(flex, dtype=np.float64), np.asarray(elbow, dtype=np.float64)
    abduct = np.broadcast_to(np.asarray(abduct, dtype=np.float64), flex.shape)
    fore_abduct = abduct * 0.6 - np.asarray(inward, dtype=np.float64)
    fore = flex + elbow

    def direction(pitch: np.ndarray, side_angle: np.ndarray) -> np.ndarray:
        return np.stack([np.sin(pitch) * np.cos(side_angle), SIDE_SIGN * np.sin(side_angle),
                         -np.cos(pitch) * np.cos(side_angle)], axis=-1)

    arms = body.arms
    return (arms[:, 0, None] * direction(flex, abduct)
            + arms[:, 1, None] * direction(fore, fore_abduct))


def rest_arms(body: Body, carrying: bool) -> np.ndarray:
    """(2, 3) relaxed wrists; a carrying person holds the item in the dominant hand, elbow bent."""
    flex, elbow = np.full(2, 0.04), np.full(2, body.elbow_bend)
    inward = np.zeros(2)
    if carrying:
        flex[body.dominant], elbow[body.dominant], inward[body.dominant] = 0.3, 1.35, 0.35
    return arm_targets(body, flex, elbow, body.arm_abduction, inward)


def flat_feet(body: Body, xy: np.ndarray, yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ankle targets and toe directions, (..., 2, 3) each, of feet flat at `xy` (..., 2, 2)."""
    pitch = body.foot_pitch
    ankle = np.concatenate([xy, np.full(xy.shape[:-1] + (1,), body.ankle_height)], axis=-1)
    toe = np.stack([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw),
                    -np.sin(pitch) * np.ones_like(yaw)], axis=-1)
    return ankle, toe


def standing(body: Body, stance: Stance, n: int) -> Controls:
    """Quiet standing for n frames: the neutral pose every phase starts from and returns to."""
    ankle, toe = flat_feet(body, stance.feet, stance.feet_yaw)
    rest = rest_arms(body, stance.carrying)
    return Controls.constant(
        n, root=[*stance.center, body.pelvis_height], yaw=stance.yaw, pitch=0.0, roll=0.0,
        spine=np.zeros(3), head=[body.head_pitch, 0.0], ankle=ankle, toe=toe, wrist_rel=rest,
        wrist_world=np.zeros((2, 3)), wrist_blend=np.zeros(2))


# --- feet ----------------------------------------------------------------------------------------

@dataclass
class FootSteps:
    """One foot's steps: lifted at `lift`, put down at `land` on `xy` with `yaw`.

    `heel` is how long before each lift the heel rises (0: the foot lifts flat), `push` the heel
    rise angle at toe-off, `strike` the toe-up angle at heel strike, `clear` the ankle's lift.
    Walking feet lift off and land moving (`landing_speed`), shuffling feet start and stop at rest.
    """

    start: np.ndarray  # (2,)
    start_yaw: float
    lift: np.ndarray  # (n,)
    land: np.ndarray  # (n,)
    xy: np.ndarray  # (n, 2)
    yaw: np.ndarray  # (n,)
    heel: np.ndarray  # (n,)
    push: np.ndarray  # (n,)
    strike: np.ndarray  # (n,)
    clear: np.ndarray  # (n,)
    landing_speed: float = 0.0  # swing speed at toe-off and heel strike, a fraction of the top


def heel_raised(body: Body, side: int, xy: np.ndarray, yaw: np.ndarray,
                theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ankle targets and toe directions, (..., 3) each, of a foot on `xy` with the heel up.

    `theta` is the heel's rise (0 = flat): tiptoeing, or the heels of a deep crouch.
    """
    theta = np.asarray(theta, dtype=np.float64)
    forward = np.broadcast_to(np.stack([np.cos(yaw), np.sin(yaw)], axis=-1), theta.shape + (2,))
    ankle_xy, ankle_z = _rolled(body, side, xy, forward, theta)
    angle = body.foot_pitch[side] + theta
    toe = np.concatenate([forward * np.cos(angle)[..., None], -np.sin(angle)[..., None]], -1)
    return np.concatenate([ankle_xy, ankle_z[..., None]], axis=-1), toe


def _rolled(body: Body, side: int, xy: np.ndarray, forward: np.ndarray,
            theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ankle xy and z of a foot planted at `xy`, heel raised by `theta` >= 0 (0 = flat).

    The heel first rolls about the toe (ball) joint; past _BALL_ROLL the toes bend and the foot
    rolls on about the toe tips, lifting the ball joint, as at toe-off. Without the second stage
    a walker's trailing leg could not reach its foot at toe-off.
    """
    pitch0, length = body.foot_pitch[side], body.legs[side, 2]
    tip = _TIP * length
    bend = np.maximum(theta - _BALL_ROLL, 0.0)
    ball_xy = xy + forward * (length * np.cos(pitch0) + tip * (1.0 - np.cos(bend)))[..., None]
    ball_z = body.toe_height + tip * np.sin(bend)
    angle = pitch0 + theta
    return (ball_xy - forward * (length * np.cos(angle))[..., None],
            ball_z + length * np.sin(angle))


def foot_track(body: Body, side: int, steps: FootSteps,
               t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ankle targets (T, 3) and toe directions (T, 3) of one foot at times t."""
    pitch0 = body.foot_pitch[side]
    n = len(steps.lift)
    xy = np.vstack([steps.start[None], steps.xy])
    yaw = np.concatenate([[steps.start_yaw], steps.yaw])
    # pad the step arrays so index n means "no further step"
    lift = np.append(steps.lift, np.inf)
    heel = np.append(steps.heel, 0.0)
    push = np.append(steps.push, 0.0)
    land = np.append(steps.land, np.inf)
    strike = np.append(steps.strike, 0.0)
    clear = np.append(steps.clear, 0.0)
    last = np.searchsorted(steps.lift, t, side='right') - 1  # last step lifted, -1 for none
    k = np.maximum(last, 0)
    swinging = (last >= 0) & (t < land[k])
    plant = np.where(swinging, last, last + 1)  # index into xy of the planted position
    nxt = np.minimum(last + 1, n)  # the next step to lift
    # planted: heel strike unrolls after landing, the heel rises before the next lift
    since = t - np.where(last >= 0, land[k], -np.inf)
    theta = -strike[k] * (1.0 - smoothstep(since / _UNROLL)) * (last >= 0)
    rising = heel[nxt] > 0
    lift_theta = push[nxt] * smoothstep((t - (lift[nxt] - heel[nxt])) / np.where(rising,
                                                                                 heel[nxt], 1))
    theta = np.where(rising & (t > lift[nxt] - heel[nxt]), lift_theta, theta)
    psi = yaw[plant]
    forward = np.stack([np.cos(psi), np.sin(psi)], axis=-1)
    ankle_xy, ankle_z = _rolled(body, side, xy[plant], forward, np.maximum(theta, 0.0))
    angle = pitch0 + theta
    # swinging: from the toe-off pose on xy[last] to heel strike on xy[last + 1]
    if swinging.any():
        s = np.flatnonzero(swinging)
        i = last[s]
        u = (t[s] - lift[i]) / (land[i] - lift[i])
        h = plateau(u, end_speed=steps.landing_speed)
        theta0 = np.where(heel[i] > 0, push[i], 0.0)
        f0 = np.stack([np.cos(yaw[i]), np.sin(yaw[i])], axis=-1)
        start_xy, start_z = _rolled(body, side, xy[i], f0, theta0)
        ankle_xy[s] = start_xy + (xy[i + 1] - start_xy) * h[:, None]
        bump = 6.75 * u * (1.0 - u) ** 2
        # the foot drops to its swing height early (by 60 % of the swing): toes skim the floor
        ankle_z[s] = start_z + (body.ankle_height - start_z) * smoothstep(u / 0.6) + clear[i] * bump
        angle[s] = pitch0 + theta0 * (1.0 - smoothstep(u / 0.45)) \
            - strike[i] * smoothstep((u - 0.45) / 0.55)
        psi[s] = yaw[i] + wrap_angle(yaw[i + 1] - yaw[i]) * h
    toe = np.stack([np.cos(angle) * np.cos(psi), np.cos(angle) * np.sin(psi), -np.sin(angle)], -1)
    return np.concatenate([ankle_xy, ankle_z[:, None]], axis=-1), toe


def feet_tracks(body: Body, steps: tuple[FootSteps, FootSteps],
                t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T, 2, 3) ankle targets and toe directions of both feet."""
    tracks = [foot_track(body, side, steps[side], t) for side in (0, 1)]
    return (np.stack([tracks[0][0], tracks[1][0]], axis=1),
            np.stack([tracks[0][1], tracks[1][1]], axis=1))


def _split(sides: np.ndarray, stance: Stance, lift: np.ndarray, land: np.ndarray, xy: np.ndarray,
           yaw: np.ndarray, heel: np.ndarray, push: np.ndarray, strike: np.ndarray,
           clear: np.ndarray, landing_speed: float) -> tuple[FootSteps, FootSteps]:
    """Per-foot step lists from one alternating sequence of steps (side 0 = left)."""
    return tuple(FootSteps(stance.feet[f], float(stance.feet_yaw[f]),
                           *(a[sides == f] for a in (lift, land, xy, yaw, heel, push, strike,
                                                      clear)), landing_speed)
                 for f in (0, 1))


def _airborne(steps: FootSteps, t: np.ndarray, after: float, before: float) -> np.ndarray:
    """(T,) whether the foot is swinging at times t, within fractions [after, before) of its swing.
    """
    last = np.searchsorted(steps.lift, t, side='right') - 1
    k = np.maximum(last, 0)
    land = np.append(steps.land, np.inf)[k]
    lift = np.append(steps.lift, np.inf)[k]
    u = (t - lift) / np.maximum(land - lift, 1e-9)
    return (last >= 0) & (u >= after) & (u < before)


def _supported_height(body: Body, root_xy: np.ndarray, yaw: np.ndarray, ankle: np.ndarray,
                      planted: np.ndarray) -> np.ndarray:
    """(T,) highest pelvis the planted legs reach with the knees flexed about 15 degrees."""
    hips = body.offsets[_HIPS]
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    hx = root_xy[:, 0, None] + c * hips[:, 0] - s * hips[:, 1]
    hy = root_xy[:, 1, None] + s * hips[:, 0] + c * hips[:, 1]
    reach = 0.99 * (body.legs[:, 0] + body.legs[:, 1])
    flat = (hx - ankle[..., 0]) ** 2 + (hy - ankle[..., 1]) ** 2
    height = ankle[..., 2] + np.sqrt(np.maximum(reach ** 2 - flat, 0.0)) - hips[:, 2]
    return np.where(planted, height, np.inf).min(axis=1)


def _window_min(x: np.ndarray, half: int) -> np.ndarray:
    """Minimum over 2 * half + 1 samples: smoothing it afterwards never exceeds x."""
    padded = np.concatenate([np.full(half, x[0]), x, np.full(half, x[-1])])
    return np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1).min(axis=1)


def _smooth(x: np.ndarray, half: int) -> np.ndarray:
    """Moving average over 2 * half + 1 samples, ends padded with the end values."""
    padded = np.concatenate([np.full(half, x[0]), x, np.full(half, x[-1])])
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    return np.convolve(padded, kernel, mode='valid')


# --- walking -------------------------------------------------------------------------------------

def _smooth_path(path: np.ndarray, spacing: float = 0.05,
                 half_window: float = 0.25) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points, arc length and unwrapped heading of the polyline with its corners rounded.

    A moving average over +-0.25 m of arc rounds a right-angle corner by about 0.1 m, which is how
    people cut corners; the window shrinks at the ends so the path still starts and ends exactly.
    """
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    m = max(int(np.ceil(cum[-1] / spacing)) + 1, 3)
    s = np.linspace(0.0, cum[-1], m)
    pts = np.stack([np.interp(s, cum, path[:, 0]), np.interp(s, cum, path[:, 1])], axis=-1)
    half = int(round(half_window / (s[1] - s[0])))
    idx = np.arange(m)
    k = np.minimum(np.minimum(idx, m - 1 - idx), half)
    cs = np.vstack([np.zeros((1, 2)), np.cumsum(pts, axis=0)])
    smooth = (cs[idx + k + 1] - cs[idx - k]) / (2 * k + 1)[:, None]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(smooth, axis=0), axis=1))])
    arc += np.arange(m) * 1e-9  # strictly increasing even where smoothing folds a U-turn
    grad = np.gradient(smooth, axis=0)
    heading = np.unwrap(np.arctan2(grad[:, 1], grad[:, 0]))
    return smooth, arc, heading


def _on_path(arc: np.ndarray, values: np.ndarray, s: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(s, arc, v) for v in values.T], axis=-1)


def walk(body: Body, stance: Stance, path: np.ndarray, rng: np.random.Generator,
         fps: float) -> tuple[list[Chunk], Stance]:
    """Walk from the stance along `path` (first point replaced by the stance's centre).

    Turns in place first when the path leaves more than 40 degrees off the current heading, starts
    and stops over about one step each, shortens steps in curves, and ends with the feet side by
    side at the path's end, facing along its last direction.
    """
    path = np.array(path, dtype=np.float64)
    path[0] = stance.center
    total = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    if total < 0.3:
        return shuffle(body, stance, path[-1], stance.yaw, rng, fps)
    pts, arc, heading = _smooth_path(path)
    chunks: list[Chunk] = []
    first = float(np.interp(min(0.3, arc[-1] / 2), arc, heading))
    if abs(wrap_angle(first - stance.yaw)) > 0.7:
        chunks, stance = shuffle(body, stance, stance.center, first, rng, fps)
    chunk, end = _walk_chunk(body, stance, pts, arc, heading, rng, fps)
    return [*chunks, chunk], end


def _walk_chunk(body: Body, stance: Stance, pts: np.ndarray, arc: np.ndarray,
                heading: np.ndarray, rng: np.random.Generator,
                fps: float) -> tuple[Chunk, Stance]:
    turned = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(heading)))])
    effort = arc + _TURN_COST * turned  # steps are uniform in effort, shorter where it turns
    # this walk's pace: a little faster or slower than usual, through both step and cadence
    pace = float(np.exp(np.clip(rng.normal(0.0, 0.04), -0.1, 0.1)))
    wanted = body.step_length * np.sqrt(pace) * float(np.exp(rng.normal(0.0, 0.015)))
    period = 60.0 / (body.cadence * np.sqrt(pace))
    # n regular steps (the first and last shorter) and a closing step that brings the trailing
    # foot alongside the last; n makes the regular steps as close to the wanted length as can be
    counts = np.arange(1, int(effort[-1] / wanted) + 3)
    spans = np.maximum(counts - 0.65, 1.0)  # summed step weights for n steps
    n = int(counts[np.argmin(np.abs(np.log(effort[-1] / spans / wanted)))])
    weight = np.ones(n)
    if n >= 2:
        weight[0], weight[-1] = 0.6, 0.75
    step = effort[-1] / weight.sum()
    marks = np.append(np.cumsum(weight) * step, effort[-1])
    s_marks = np.interp(marks, effort, arc)
    first_side = int(rng.random() < 0.5)
    sides = (first_side + np.arange(n + 1)) % 2
    sign = SIDE_SIGN[sides]
    psi = np.interp(s_marks, arc, heading)
    width = np.full(n + 1, body.step_width)
    width[-2:] = body.stance_width
    normal = np.stack([-np.sin(psi), np.cos(psi)], axis=-1)
    xy = _on_path(arc, pts, s_marks) + normal * (sign * width / 2)[:, None]
    yaw = psi + sign * body.toe_out
    previous = np.vstack([stance.feet[sides[:2]], xy[:-2]])  # where each step's foot comes from
    previous_yaw = np.concatenate([stance.feet_yaw[sides[:2]], yaw[:-2]])
    swing_len = np.linalg.norm(xy - previous, axis=1)
    # step durations (heel strike k-1 -> k): the first includes the weight shift, the last two
    # slow down, no swing may outrun the joint-speed limit; steps longer or shorter than wanted
    # take a little longer or shorter (half the difference goes into cadence, half into speed)
    dur = period * np.sqrt(step / wanted) * np.exp(rng.normal(0.0, 0.02, n + 1))
    dur[0] *= 1.25
    dur[-1] *= 1.15
    if n >= 2:
        dur[-2] *= 1.08
    peak = 1.0 / (1.0 - _PLATEAU + _PLATEAU * _WALK_LIFT)  # top / mean speed of plateau()
    dur = np.maximum(dur, swing_len * peak / (body.swing * _MAX_FOOT_SPEED))
    knots_phi = np.arange(-1.0, n + 1.0)
    knots_t = np.concatenate([[0.0], np.cumsum(dur)])
    frames = max(int(round((knots_t[-1] + 0.3) * fps)), 2)
    t = np.arange(frames) / fps
    phi = np.interp(t, knots_t, knots_phi)
    phi = np.where(t > knots_t[-1], n + (t - knots_t[-1]) / dur[-1], phi)

    # pelvis: passes over each planted foot _PASS steps after its strike, and comes to rest over
    # the last one while the trailing foot closes up; sways over the stance foot, turns with
    # the leading hip
    knot_x = np.concatenate([[-0.75], np.arange(n - 1) + _PASS, [n - 0.25]])
    knot_y = np.concatenate([[0.0], marks[:n - 1], [effort[-1]]])
    along = np.interp(monotone_cubic(knot_x, knot_y, phi), effort, arc)
    theta = np.interp(along, arc, heading)
    envelope = smoothstep((phi + 1.0) / 0.7) * smoothstep((n + 0.3 - phi) / 0.8)
    lead = SIDE_SIGN[first_side] * np.cos(np.pi * phi) * envelope  # +1: left leg forward
    stance_side = SIDE_SIGN[first_side] * np.cos(np.pi * (phi - 0.6)) * envelope
    sway = rng.uniform(0.012, 0.02) * stance_side
    across = np.stack([-np.sin(theta), np.cos(theta)], axis=-1)
    root_xy = _on_path(arc, pts, along) + across * sway[:, None]
    pelvis_yaw = -rng.uniform(0.06, 0.09) * lead
    start_turn = wrap_angle(stance.yaw - heading[0]) * (1.0 - smoothstep((phi + 1.0) / 1.6))
    yaw_all = theta + start_turn + pelvis_yaw

    # feet: toe-off at 60 % of the stride, or earlier once the pelvis is far past the foot
    k = np.arange(n + 1, dtype=np.float64)
    land = np.interp(k, knots_phi, knots_t)
    nominal = np.interp(k - body.swing, knots_phi, knots_t)
    landed = np.concatenate([[0.0, 0.0], land[:-2]])
    hip = body.offsets[_HIPS][sides]
    c, s = np.cos(yaw_all), np.sin(yaw_all)
    hip_xy = root_xy[None] + np.stack([c[None] * hip[:, 0, None] - s[None] * hip[:, 1, None],
                                       s[None] * hip[:, 0, None] + c[None] * hip[:, 1, None]],
                                      axis=-1)
    ball_reach = body.legs[sides, 2] * np.cos(body.foot_pitch[sides])
    ball = previous + np.stack([np.cos(previous_yaw), np.sin(previous_yaw)], -1) \
        * ball_reach[:, None]
    behind = np.linalg.norm(hip_xy - ball[:, None], axis=-1)
    limit = _TOE_OFF_REACH * (body.legs[sides, 0] + body.legs[sides, 1])
    over = (behind > limit[:, None]) & (t[None] > landed[:, None] + 0.3) \
        & (t[None] < nominal[:, None])
    lift = np.where(over.any(axis=1), t[np.argmax(over, axis=1)], nominal)
    heel = np.minimum(nominal - np.interp(k - body.swing - 0.5, knots_phi, knots_t),
                      np.maximum(lift - landed - 0.15, 0.05))
    heel[0] = 0.5 * lift[0]
    push = np.clip(swing_len / (2 * step), 0.3, 1.05)
    push[0] = 0.3
    strike = np.full(n + 1, 0.25)
    strike[0], strike[-1] = 0.12, 0.06
    clear = 0.02 * body.stature / 1.7 * np.exp(rng.normal(0.0, 0.1, n + 1))
    steps = _split(sides, stance, lift, land, xy, yaw, heel, push, strike, clear, _WALK_LIFT)
    ankle, toe = feet_tracks(body, steps, t)

    # the pelvis rides as high as the legs allow (the bob of an inverted pendulum, lowest in
    # double support), never above a mid-stance knee bend, bobbing at least 2 cm; a foot just
    # off the floor or about to land must be within reach too, only mid-swing frees a leg
    design = body.pelvis_height - envelope * (
        0.02 + 0.01 * (1.0 - np.cos(2 * np.pi * (phi - 0.5))))
    supported = _supported_height(body, root_xy, yaw_all, ankle,
                                  np.stack([~_airborne(f, t, 0.4, 0.85) for f in steps], axis=1))
    half = max(int(round(0.08 * fps)), 1)
    z = np.minimum(design, _smooth(_window_min(supported, half), half))
    twist = rng.uniform(0.07, 0.11) * lead
    lean = (body.trunk_lean + 0.03 * step / period / 1.3) * envelope
    ahead = np.interp(np.minimum(along + 1.0, arc[-1]), arc, heading)
    look = np.clip(ahead - theta, -0.5, 0.5) * envelope
    swing = body.arm_swing * rng.uniform(0.85, 1.15) * envelope
    flex = np.stack([-swing * lead, swing * lead], axis=-1) + 0.04
    elbow = body.elbow_bend + 0.35 * np.maximum(flex - 0.04, 0.0)
    wrist = arm_targets(body, flex, elbow, body.arm_abduction)
    if stance.carrying:
        wrist[:, body.dominant] = rest_arms(body, True)[body.dominant]
    zero = np.zeros(frames)
    controls = Controls(
        root=np.concatenate([root_xy, z[:, None]], axis=-1),
        yaw=yaw_all,
        pitch=0.5 * lean,
        roll=rng.uniform(0.03, 0.05) * stance_side,
        spine=np.stack([0.5 * lean + 0.015 * envelope * np.cos(2 * np.pi * (phi - 0.1)),
                        -0.5 * rng.uniform(0.03, 0.05) * stance_side, twist], axis=-1),
        head=np.stack([body.head_pitch + 0.08 * envelope, look - twist - pelvis_yaw], axis=-1),
        ankle=ankle, toe=toe, wrist_rel=wrist, wrist_world=np.zeros((frames, 2, 3)),
        wrist_blend=np.stack([zero, zero], axis=-1))
    last = np.argsort(sides[-2:])
    end = Stance(xy[-2:][last], yaw[-2:][last], float(wrap_angle(heading[-1])), stance.carrying)
    return Chunk(controls, 'walk'), end


# --- stepping in place ---------------------------------------------------------------------------

def shuffle(body: Body, stance: Stance, center: np.ndarray, yaw: float,
            rng: np.random.Generator, fps: float) -> tuple[list[Chunk], Stance]:
    """Small steps that turn the body to `yaw` and move its centre to `center`.

    Each foot steps at most 0.45 m and turns at most about 90 degrees per step; the foot on the
    side of the turn leads. A turn under 15 degrees with no displacement is a pivot of the pelvis
    over planted feet.
    """
    center = np.asarray(center, dtype=np.float64)
    turn = float(wrap_angle(yaw - stance.yaw))
    shift = center - stance.center
    dist = float(np.linalg.norm(shift))
    if abs(turn) < 0.03 and dist < 0.02:
        return [], stance
    if abs(turn) < 0.25 and dist < 0.05:
        n = max(int(round(rng.uniform(0.4, 0.7) * fps)), 2)
        controls = standing(body, stance, n)
        controls.yaw = stance.yaw + turn * minimum_jerk(np.arange(n) / n)
        return [Chunk(controls, 'walk')], replace(stance, yaw=float(wrap_angle(yaw)))
    pairs = max(1, int(np.ceil(abs(turn) / 1.6)), int(np.ceil(dist / 0.45)))
    if abs(turn) > 0.3:
        lead = 0 if turn > 0 else 1
    else:
        local_y = -np.sin(stance.yaw) * shift[0] + np.cos(stance.yaw) * shift[1]
        lead = 0 if local_y > 0.01 else 1 if local_y < -0.01 else int(rng.random() < 0.5)
    frac = np.arange(1, pairs + 1) / pairs
    targets = [(stance.center + shift * f, stance.yaw + turn * f) for f in frac]
    period = rng.uniform(0.5, 0.62)
    steps, sides, lift, land, end = step_plan(body, stance, targets, lead, 0.15, period,
                                              rng.uniform(0.02, 0.03))
    end = replace(end, yaw=float(wrap_angle(yaw)))
    frames = max(int(round((land[-1] + 0.25) * fps)), 2)
    t = np.arange(frames) / fps
    ankle, toe = feet_tracks(body, steps, t)
    # the pelvis stays between the feet, leaning over the stance foot during each swing
    lean = pulse(t[None], lift[:, None] - 0.12, lift[:, None], land[:, None] - 0.05,
                 land[:, None] + 0.1)
    support = 1 - sides  # index of the stance foot during step m
    mid = ankle[:, :, :2].mean(axis=1)
    toward = ankle[:, support, :2].transpose(1, 0, 2) - mid[None]
    root_xy = mid + 0.3 * np.einsum('mt,mtd->td', lean, toward)
    progress = ramp(t, lift[0], land[-1])
    controls = standing(body, stance, frames)
    controls.root = np.concatenate([root_xy, (body.pelvis_height - 0.012
                                              * lean.sum(axis=0))[:, None]], axis=-1)
    controls.yaw = stance.yaw + turn * progress
    controls.head = controls.head + np.stack(
        [np.zeros(frames), 0.35 * turn * np.sin(np.pi * progress)], axis=-1)
    controls.ankle, controls.toe = ankle, toe
    return [Chunk(controls, 'walk')], end


def step_plan(body: Body, stance: Stance, targets: list[tuple[np.ndarray, float]], lead: int,
              start: float, period: float,
              clear: float) -> tuple[tuple[FootSteps, FootSteps], np.ndarray, np.ndarray,
                                     np.ndarray, Stance]:
    """Feet that step, lead foot first, to stand at each (centre, yaw) of `targets` in turn.

    Each target takes one step of each foot, one every `period` seconds from `start`, feet lifted
    flat by `clear`. Returns the per-foot steps, the side, lift and landing time of each step in
    order, and the stance after the last.
    """
    sides = np.tile([lead, 1 - lead], len(targets))
    centres = np.repeat(np.array([c for c, _ in targets]), 2, axis=0)
    psi = np.repeat(np.array([y for _, y in targets]), 2)
    sign = SIDE_SIGN[sides]
    normal = np.stack([-np.sin(psi), np.cos(psi)], axis=-1)
    xy = centres + normal * (sign * body.stance_width / 2)[:, None]
    yaw = psi + sign * body.toe_out
    lift = start + np.arange(len(sides)) * period
    land = lift + 0.62 * period
    zero = np.zeros(len(sides))
    steps = _split(sides, stance, lift, land, xy, yaw, zero, zero, zero,
                   np.full(len(sides), clear), 0.0)
    order = np.argsort(sides[-2:])
    end = Stance(xy[-2:][order], yaw[-2:][order], float(wrap_angle(psi[-1])), stance.carrying)
    return steps, sides, lift, land, end
