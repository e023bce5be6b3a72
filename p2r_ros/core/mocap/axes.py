"""Units, up axis, handedness and floor of a mocap recording, from the body it shows.

A BVH file says none of these. The body does: a person's legs and trunk have lengths within a
factor of two of each other's, whatever the unit; the trunk points away from gravity most of the
time; the toes point forward from the ankles, and the person's left is known from the joint names,
so forward, left and up tell a right-handed frame from a left-handed one. Each can be given
instead ('auto' detects), and detection that cannot decide says so rather than guess.

Conversion to REP 103 (x forward, y left, z up, metres) is a rotation, or a reflection for a
left-handed file, that keeps the file's heading: y-up right-handed (x, y, z) -> (z, x, y), the
convention of BVH tools whose characters face +z; y-up left-handed (Unity) -> (z, -x, y); z-up
right-handed unchanged; z-up left-handed -> (x, -y, z).
"""

from dataclasses import dataclass

import numpy as np

from p2r_ros.core.mocap.errors import MocapError
from p2r_ros.core.skeleton import FOOT_JOINT_FLOOR_HEIGHT, JOINT_INDEX, lowest_feet_height

# Metres per file unit. 'cmu' is the CMU database's ASF length unit (1/0.45 inch), which the
# widely used BVH conversions of it keep.
UNITS: dict[str, float] = {'m': 1.0, 'cm': 0.01, 'mm': 0.001, 'inch': 0.0254, 'cmu': 0.0254 / 0.45}
UP_AXES = ('y', 'z')
HANDEDNESS = ('right', 'left')
FLOORS = ('auto', 'file', 'feet')

# Thigh + shin + pelvis-to-neck + neck-to-head, in metres: 1.36-1.59 on the bundled real clips
# (people 1.6-1.9 m tall). A unit is plausible when it puts the body within the range of a child
# to a very tall adult; auto detection picks the plausible unit nearest a typical adult's.
_TYPICAL_BODY_M = 1.45
_PLAUSIBLE_BODY_M = (0.7, 2.2)
# 'auto' keeps the file's own zero as the floor when the feet come this close to it (metres).
_FILE_FLOOR_BAND_M = (-0.05, 0.12)
# A direction detected from the body must be this clear to be trusted. Up: the spread over
# frames of the lowest joint's height is at most this share of the next axis's (0.01-0.1 m
# against 0.1-5 m on the bundled clips, lying ones included), or else the trunk's mean unit
# vector has this component along it. Handedness: the toes' mean cosine with the forward it
# implies, weighted by how flat they are.
_FLOOR_CLEAR = 0.5
_CLEAR_UP = 0.5
_CLEAR_FORWARD = 0.3

_J = JOINT_INDEX


@dataclass(frozen=True)
class Axes:
    """How a file's coordinates become REP 103 metres: p_ros = scale * matrix @ p_file - floor."""

    units: str
    metres_per_unit: float
    up_axis: str
    handedness: str
    floor_m: float
    floor_from: str

    @property
    def matrix(self) -> np.ndarray:
        """(3, 3) the axis permutation (and reflection) from the file's axes to REP 103."""
        rows = {('y', 'right'): ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
                ('y', 'left'): ((0, 0, 1), (-1, 0, 0), (0, 1, 0)),
                ('z', 'right'): ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
                ('z', 'left'): ((1, 0, 0), (0, -1, 0), (0, 0, 1))}
        return np.array(rows[self.up_axis, self.handedness], dtype=np.float64)


def metres_per_unit(canonical: np.ndarray, units: str | float, source: str) -> tuple[str, float]:
    """(unit name, metres per unit) of SMPL-22 joints (T, 22, 3) in file units."""
    if not isinstance(units, str):
        scale = float(units)
        if not np.isfinite(scale) or scale <= 0:
            raise MocapError(f'units must be a positive number of metres per unit, got {units}')
        return f'{scale:g} m', scale
    if units != 'auto':
        if units not in UNITS:
            raise MocapError(f'unknown units {units!r}; known: auto, {", ".join(UNITS)} or metres '
                             f'per unit as a number')
        return units, UNITS[units]
    size = body_size(canonical)
    if not np.isfinite(size) or size <= 0:
        raise MocapError(f'{source}: no frame shows the legs and trunk, so the units cannot be '
                         f'told: pass --units')
    plausible = {name: scale for name, scale in UNITS.items()
                 if _PLAUSIBLE_BODY_M[0] <= size * scale <= _PLAUSIBLE_BODY_M[1]}
    if not plausible:
        raise MocapError(f'{source}: legs and trunk measure {size:.4g} file units, a body in no '
                         f'known unit ({", ".join(UNITS)}): pass --units (metres per unit)')
    name = min(plausible, key=lambda n: abs(np.log(size * UNITS[n] / _TYPICAL_BODY_M)))
    return name, UNITS[name]


def body_size(canonical: np.ndarray) -> float:
    """Median over frames of mean thigh + mean shin + pelvis-to-neck + neck-to-head length."""
    def length(a: str, b: str) -> np.ndarray:
        return np.linalg.norm(canonical[:, _J[a]] - canonical[:, _J[b]], axis=-1)

    legs = sum(length(f'{side}_{a}', f'{side}_{b}') for side in ('left', 'right')
               for a, b in (('hip', 'knee'), ('knee', 'ankle'))) / 2
    size = legs + length('pelvis', 'neck') + length('neck', 'head')
    size = size[np.isfinite(size)]
    return float(np.median(size)) if size.size else float('nan')


def file_axes(canonical: np.ndarray, up_axis: str, handedness: str, source: str
              ) -> tuple[str, str]:
    """(up axis, handedness) of joints (T, 22, 3) in the file's axes, detected where 'auto'."""
    if up_axis not in ('auto', *UP_AXES):
        raise MocapError(f'unknown up axis {up_axis!r}; known: auto, {", ".join(UP_AXES)}')
    if handedness not in ('auto', *HANDEDNESS):
        raise MocapError(f'unknown handedness {handedness!r}; known: auto, {", ".join(HANDEDNESS)}')
    if up_axis == 'auto':
        up_axis = _up_axis(canonical, source)
    if handedness == 'auto':
        up = np.zeros(3)
        up['xyz'.index(up_axis)] = 1.0
        left = (canonical[:, _J['left_hip']] - canonical[:, _J['right_hip']]
                + canonical[:, _J['left_shoulder']] - canonical[:, _J['right_shoulder']])
        toes = (canonical[:, _J['left_foot']] - canonical[:, _J['left_ankle']]
                + canonical[:, _J['right_foot']] - canonical[:, _J['right_ankle']])
        # Forward by the right-hand rule is left x up; the toes say where forward really is. Each
        # frame counts by how flat its toes are (pointing up while lying, they say nothing).
        flat = toes - (toes @ up)[:, None] * up
        agree = np.einsum('ti,ti->t', _unit(np.cross(left, up)), flat)
        weight = np.linalg.norm(flat, axis=-1)
        good = np.isfinite(agree) & np.isfinite(weight)
        vote = agree[good].sum() / weight[good].sum() if weight[good].sum() > 0 else np.nan
        if not abs(vote) >= _CLEAR_FORWARD:
            raise MocapError(f'{source}: the toes do not clearly point forward of the ankles, so '
                             f'the handedness cannot be told: pass --handedness')
        handedness = 'right' if vote > 0 else 'left'
    return up_axis, handedness


def _up_axis(canonical: np.ndarray, source: str) -> str:
    """'y' or 'z': the axis along which the body's lowest joint stays put (the floor holds it,
    standing, walking or lying), its sign from the trunk; or, where the person hardly moves and
    every axis looks like that, the axis the trunk points along.
    """
    lows = np.stack([np.where(np.isfinite(canonical[..., a]), sign * canonical[..., a], np.inf)
                     .min(axis=1) for a in range(3) for sign in (1.0, -1.0)], axis=1)
    lows = lows[np.isfinite(lows).all(axis=1)]
    trunk = _mean(_unit(canonical[:, _J['neck']] - canonical[:, _J['pelvis']]))
    if not len(lows) or not np.isfinite(trunk).all():
        raise MocapError(f'{source}: no frame shows the pelvis and neck, so the up axis cannot be '
                         f'told: pass --up-axis')
    spread = np.percentile(lows, 95, axis=0) - np.percentile(lows, 5, axis=0)
    per_axis = spread.reshape(3, 2).min(axis=1)
    order = np.argsort(per_axis)
    if per_axis[order[0]] < _FLOOR_CLEAR * per_axis[order[1]] and abs(trunk[order[0]]) > 0:
        axis = int(order[0])
    else:
        axis = int(np.argmax(np.abs(trunk)))
        if abs(trunk[axis]) < _CLEAR_UP:
            raise MocapError(f'{source}: the body\'s up is not clear (the trunk points along no '
                             f'axis most of the time, and the floor is not seen): pass --up-axis')
    if axis == 0 or trunk[axis] < 0:
        raise MocapError(f'{source}: the body\'s up is {"-" if trunk[axis] < 0 else "+"}'
                         f'{"xyz"[axis]}, not +y or +z: pass --up-axis')
    return 'xyz'[axis]


def _mean(rows: np.ndarray) -> np.ndarray:
    """Mean of the rows (T, D) without a non-finite entry; NaN when there are none."""
    good = rows[np.isfinite(rows).all(axis=1)]
    return good.mean(axis=0) if len(good) else np.full(rows.shape[1], np.nan)


def _unit(vectors: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(vectors, axis=-1, keepdims=True)
    with np.errstate(invalid='ignore', divide='ignore'):
        return np.where(norm > 0, vectors / norm, np.nan)


def floor_height(joints: np.ndarray, floor: str, source: str) -> tuple[float, str]:
    """(height of the floor, where it came from) for REP 103 joints (T, 22, 3) in metres.

    'file': the file's own zero. 'feet': where the feet are lowest (the rule of the model's
    preprocessing). 'auto': the file's zero when the feet come close to it (mocap software puts
    its floor there), else the feet.
    """
    if floor not in FLOORS:
        raise MocapError(f'unknown floor {floor!r}; known: {", ".join(FLOORS)}')
    if floor == 'file':
        return 0.0, 'file'
    feet = lowest_feet_height(joints)
    if np.isnan(feet):
        raise MocapError(f'{source}: no frame shows the feet, so the floor cannot be found: pass '
                         f'floor="file"')
    if floor == 'auto' and _FILE_FLOOR_BAND_M[0] <= feet <= _FILE_FLOOR_BAND_M[1]:
        return 0.0, 'file'
    return feet - FOOT_JOINT_FLOOR_HEIGHT, 'feet'
