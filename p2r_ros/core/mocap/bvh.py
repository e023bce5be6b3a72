"""BVH (Biovision hierarchy) files: the skeleton, the channel values, and joint positions by FK.

A BVH file is a joint hierarchy (names, offsets from the parent, the channels each joint has)
followed by one line of channel values per frame. Joint positions come from forward kinematics
of the file's own hierarchy, computed for all frames at once with numpy: a joint's global
rotation is its parent's times the rotations of its own channels in the order they are listed
(intrinsic, in degrees), and its position is its parent's plus the parent's global rotation
applied to its translation. The translation is the OFFSET, with any position channels a joint has
(the root's, and those some exporters write on every joint) taking the place of the offset's
component on their axis, as Blender and MotionBuilder read them. An `End Site` is a point with an
offset and no channels; it is named after its joint with `_end` (`LeftFoot_end`).

Everything here is in the file's own units and axes; recording.py converts.
"""

import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from p2r_ros.core.mocap.errors import MocapError

# A channel name, case as any exporter writes it ('Xrotation', 'ZPosition').
_CHANNEL = re.compile(r'^([xyz])(position|rotation)$', re.IGNORECASE)
_AXIS = {'x': 0, 'y': 1, 'z': 2}
# For a rotation about axis k, the two axes it mixes, in cyclic order (x: y -> z, ...).
_PLANE = {0: (1, 2), 1: (2, 0), 2: (0, 1)}
END_SUFFIX = '_end'


@dataclass(frozen=True)
class Channel:
    """One channel of a joint: 'position' or 'rotation' about `axis` (0, 1, 2), and its column."""

    kind: str
    axis: int
    column: int


@dataclass(frozen=True)
class BvhJoint:
    """A joint (or End Site) of the hierarchy; `parent` is an index into the joints, -1 for a root."""

    name: str
    parent: int
    offset: tuple[float, float, float]
    channels: tuple[Channel, ...]
    end_site: bool


@dataclass(frozen=True)
class BvhClip:
    """A parsed BVH file: joints in file order (parents first), values (T, C) and the frame time."""

    path: Path
    joints: tuple[BvhJoint, ...]
    values: np.ndarray
    frame_time_s: float

    @property
    def names(self) -> tuple[str, ...]:
        """Joint names in file order, End Sites included."""
        return tuple(j.name for j in self.joints)

    @property
    def parents(self) -> tuple[int, ...]:
        """Parent index of each joint, -1 for a root."""
        return tuple(j.parent for j in self.joints)

    def positions(self, names: tuple[str, ...] | list[str], rows: np.ndarray | None = None
                  ) -> np.ndarray:
        """(T, len(names), 3) float64 positions of the named joints, in file units and axes.

        Only the named joints and their ancestors are computed (a hand's 40 finger joints cost
        nothing when no finger is asked for). `rows` picks frames (all by default). A global
        rotation is kept as its three columns, (T, 3) each: a channel's rotation then touches two
        of them, and a translation is a sum of three scaled columns.
        """
        index = {j.name: k for k, j in enumerate(self.joints)}
        wanted = [index[n] for n in names]
        needed = set()
        for k in wanted:
            while k >= 0 and k not in needed:
                needed.add(k)
                k = self.joints[k].parent
        has_needed_child = {self.joints[k].parent for k in needed}
        values = self.values if rows is None else self.values[rows]
        count = len(values)
        turns = sorted(c.column for k in needed for c in self.joints[k].channels
                       if c.kind == 'rotation')
        radians = np.radians(values[:, turns]).T  # one row per rotation channel, contiguous
        trig = {column: (np.cos(row)[:, None], np.sin(row)[:, None])
                for column, row in zip(turns, radians, strict=True)}
        identity = tuple(np.broadcast_to(axis, (count, 3)) for axis in np.eye(3))
        position: dict[int, np.ndarray] = {}
        rotation: dict[int, tuple[np.ndarray, ...]] = {}
        for k in sorted(needed):  # parents come before their children in file order
            joint = self.joints[k]
            translation: list[float | np.ndarray] = list(joint.offset)
            for channel in joint.channels:
                if channel.kind == 'position':
                    translation[channel.axis] = values[:, channel.column, None]
            frame = identity if joint.parent < 0 else rotation[joint.parent]
            moved = sum(column * t for column, t in zip(frame, translation, strict=True))
            position[k] = (np.broadcast_to(moved, (count, 3)) if joint.parent < 0
                           else position[joint.parent] + moved)
            if k in has_needed_child:
                rotation[k] = _rotated(frame, joint.channels, trig)
        return np.stack([position[k] for k in wanted], axis=1)


def _rotated(frame: tuple[np.ndarray, ...], channels: tuple[Channel, ...],
             trig: dict[int, tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, ...]:
    """The parent's rotation (three (T, 3) columns) times the joint's, channel after channel;
    `trig` holds each rotation column's (cos, sin), (T, 1) each.
    """
    columns = list(frame)
    for channel in channels:
        if channel.kind != 'rotation':
            continue
        cos, sin = trig[channel.column]
        i, j = _PLANE[channel.axis]
        columns[i], columns[j] = (cos * columns[i] + sin * columns[j],
                                  cos * columns[j] - sin * columns[i])
    return tuple(columns)


def read_bvh(path: str | Path) -> BvhClip:
    """Parse a BVH file; a MocapError names the file, the line and what is wrong with it."""
    path = Path(path)
    if not path.is_file():
        raise MocapError(f'{path} not found')
    raw = path.read_bytes()
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError:
        text = raw.decode('latin-1')
    lines = text.split('\n')
    joints, line_no = _Hierarchy(path, lines).parse()
    count, frame_time, data_start = _motion_header(path, lines, line_no)
    width = sum(len(j.channels) for j in joints)
    values = _motion_values(path, lines, data_start, count, width)
    bad = ~np.isfinite(values)
    if bad.any():
        frame, column = np.argwhere(bad)[0]
        joint, channel = _channel_at(joints, int(column))
        raise MocapError(f'{path}:{_data_line(lines, data_start, int(frame))}: frame {frame}: '
                         f'{joint} {channel} is {values[frame, column]}, not a number')
    return BvhClip(path, tuple(joints), values, frame_time)


class _Hierarchy:
    """The HIERARCHY section, read item by item: keywords, names and braces with their lines."""

    def __init__(self, path: Path, lines: list[str]) -> None:
        self.path = path
        self.lines = lines

    def _items(self) -> Iterator[tuple[int, str]]:
        """(line number, item) up to the end of the file; parse() stops at MOTION."""
        for n, line in enumerate(self.lines):
            for piece in _pieces(line):
                yield n + 1, piece

    def fail(self, line: int, why: str) -> MocapError:
        return MocapError(f'{self.path}:{line}: {why}')

    def parse(self) -> tuple[list[BvhJoint], int]:
        """The joints in file order and the line of the MOTION keyword."""
        items = self._items()
        line, first = next(items, (0, ''))
        if not first:
            raise MocapError(f'{self.path} is empty')
        if first.upper() != 'HIERARCHY':
            raise self.fail(line, f'expected HIERARCHY, found {first[:40]!r}: not a BVH file')
        joints: list[_Joint] = []
        stack: list[_Joint] = []
        pending: _Joint | None = None
        names: set[str] = set()
        column = 0
        for line, item in items:
            word, _, rest = item.partition(' ')
            keyword = word.upper()
            if pending is not None and item != '{':
                raise self.fail(line, f'expected {{ after {pending.kind} {pending.name}')
            if keyword in ('ROOT', 'JOINT') or item.upper().startswith('END SITE'):
                if keyword == 'ROOT' and stack:
                    raise self.fail(line, f'ROOT inside joint {stack[-1].name}')
                if keyword == 'JOINT' and not stack:
                    raise self.fail(line, 'JOINT outside any ROOT')
                if keyword not in ('ROOT', 'JOINT') and not stack:
                    raise self.fail(line, 'End Site outside any joint')
                if stack and stack[-1].end_site:
                    raise self.fail(line, f'an End Site has no children ({stack[-1].name})')
                end = keyword not in ('ROOT', 'JOINT')
                name = (stack[-1].name + END_SUFFIX) if end else rest.strip()
                if not name:
                    raise self.fail(line, f'{keyword} without a name')
                while end and name in names:
                    name += END_SUFFIX
                if name in names:
                    raise self.fail(line, f'joint name {name!r} appears twice')
                names.add(name)
                pending = _Joint(name, stack[-1].index if stack else -1, end, line,
                                 'End Site' if end else keyword)
            elif item == '{':
                if pending is None:
                    raise self.fail(line, 'unexpected {')
                pending.index = len(joints) + len(stack)
                stack.append(pending)
                pending = None
            elif item == '}':
                if not stack:
                    raise self.fail(line, 'unexpected }')
                done = stack.pop()
                if done.offset is None:
                    raise self.fail(line, f'{done.name} has no OFFSET')
                joints.append(done)
            elif keyword == 'OFFSET':
                if not stack:
                    raise self.fail(line, 'OFFSET outside any joint')
                stack[-1].offset = self._numbers(line, rest, f'OFFSET of {stack[-1].name}')
            elif keyword == 'CHANNELS':
                if not stack or stack[-1].end_site:
                    raise self.fail(line, 'CHANNELS outside a joint (an End Site has none)')
                stack[-1].channels = self._channels(line, rest, stack[-1].name, column)
                column += len(stack[-1].channels)
            elif keyword == 'MOTION':
                if stack or pending is not None:
                    raise self.fail(line, f'MOTION before joint {(stack or [pending])[-1].name} '
                                          f'is closed')
                if not joints:
                    raise self.fail(line, 'the hierarchy has no joints')
                return _in_file_order(joints), line
            else:
                raise self.fail(line, f'unexpected {item[:40]!r} in the hierarchy')
        open_joint = (stack or [pending])[-1] if (stack or pending) else None
        raise MocapError(f'{self.path}: the file ends inside the hierarchy'
                         + (f' (joint {open_joint.name} is not closed)' if open_joint else '')
                         + ', before MOTION: truncated?')

    def _numbers(self, line: int, text: str, what: str) -> tuple[float, float, float]:
        parts = text.split()
        try:
            numbers = tuple(float(p) for p in parts)
        except ValueError:
            raise self.fail(line, f'{what} is not three numbers: {text.strip()[:40]!r}') from None
        if len(numbers) != 3 or not np.isfinite(numbers).all():
            raise self.fail(line, f'{what} is not three finite numbers: {text.strip()[:40]!r}')
        return numbers

    def _channels(self, line: int, text: str, joint: str, column: int) -> tuple[Channel, ...]:
        parts = text.split()
        if not parts or not parts[0].isdigit():
            raise self.fail(line, f'CHANNELS of {joint} must start with their count')
        count, names = int(parts[0]), parts[1:]
        if count != len(names):
            raise self.fail(line, f'CHANNELS of {joint} says {count} but lists {len(names)}')
        channels = []
        for k, name in enumerate(names):
            match = _CHANNEL.match(name)
            if match is None:
                raise self.fail(line, f'unknown channel {name!r} of {joint} (known: X/Y/Z '
                                      f'position and rotation)')
            axis, kind = _AXIS[match[1].lower()], match[2].lower()
            if kind == 'position' and any(c.kind == kind and c.axis == axis for c in channels):
                raise self.fail(line, f'{joint} has two {name} channels')
            channels.append(Channel(kind, axis, column + k))
        return tuple(channels)


class _Joint:
    """A joint while its block is being read (mutable), then frozen into a BvhJoint."""

    def __init__(self, name: str, parent: int, end_site: bool, line: int, kind: str) -> None:
        self.name, self.parent, self.end_site, self.line, self.kind = name, parent, end_site, line, kind
        self.index = -1
        self.offset: tuple[float, float, float] | None = None
        self.channels: tuple[Channel, ...] = ()


def _in_file_order(closed: list[_Joint]) -> list[BvhJoint]:
    """Joints in the order their blocks open (parents first), with parent indices in that order.

    They close children first; each got its opening index when its '{' was read.
    """
    ordered = sorted(closed, key=lambda j: j.index)
    return [BvhJoint(j.name, j.parent, j.offset, j.channels, j.end_site) for j in ordered]


def _pieces(line: str) -> list[str]:
    """A hierarchy line as items: braces on their own, the rest with single spaces."""
    out = []
    for part in re.split(r'([{}])', line):
        part = ' '.join(part.split())
        if part:
            out.append(part)
    return out


def _motion_header(path: Path, lines: list[str], motion_line: int) -> tuple[int, float, int]:
    """Frames, frame time and the index of the first data line, from the lines after MOTION."""
    found: dict[str, str] = {}
    n = motion_line
    # The rest of the MOTION line may hold nothing; the header is the next two non-blank lines.
    while len(found) < 2:
        if n >= len(lines):
            raise MocapError(f'{path}: the file ends in the MOTION header (no '
                             f'{"Frames" if "frames" not in found else "Frame Time"} line): '
                             f'truncated?')
        text = lines[n].strip()
        n += 1
        if not text:
            continue
        key, sep, value = text.partition(':')
        key = ' '.join(key.split()).lower()
        expected = 'frames' if 'frames' not in found else 'frame time'
        if not sep or key != expected:
            raise MocapError(f'{path}:{n}: expected "{expected.title()}: ..." after MOTION, found '
                             f'{text[:40]!r}')
        found[key] = value.strip()
    try:
        count = int(found['frames'])
    except ValueError:
        raise MocapError(f'{path}: Frames: {found["frames"]!r} is not a whole number') from None
    try:
        frame_time = float(found['frame time'])
    except ValueError:
        raise MocapError(f'{path}: Frame Time: {found["frame time"]!r} is not a number') from None
    if count <= 0:
        raise MocapError(f'{path}: the MOTION block has no frames (Frames: {count})')
    if not np.isfinite(frame_time) or frame_time <= 0:
        raise MocapError(f'{path}: Frame Time must be a positive number of seconds, got '
                         f'{found["frame time"]}')
    return count, frame_time, n


def _motion_values(path: Path, lines: list[str], start: int, count: int, width: int) -> np.ndarray:
    """(count, width) channel values: numpy's C reader on the fast path, a line-by-line
    diagnosis only when it fails, so that a bad file gets the exact line of its fault.
    """
    data = lines[start:]
    while data and not data[-1].strip():
        data.pop()
    if width == 0:
        raise MocapError(f'{path}: the hierarchy has no channels, so the motion has no values')
    try:
        values = np.loadtxt(data, dtype=np.float64, ndmin=2, comments=None)
    except ValueError:
        raise _diagnose(path, data, start, width) from None
    if values.shape[1] != width:
        raise MocapError(f'{path}:{start + 1}: frame 0 has {values.shape[1]} values, the hierarchy '
                         f'has {width} channels')
    if len(values) < count:
        raise MocapError(f'{path}: MOTION says {count} frames, the file holds {len(values)}: '
                         f'truncated?')
    if len(values) > count:
        raise MocapError(f'{path}: the file holds {len(values)} frames, more than the {count} its '
                         f'MOTION header says')
    return values


def _diagnose(path: Path, data: list[str], start: int, width: int) -> MocapError:
    """The first data line that is not `width` numbers, as an error naming it."""
    frame = 0
    for k, line in enumerate(data):
        parts = line.split()
        if not parts:
            continue
        where = f'{path}:{start + k + 1}: frame {frame}'
        for part in parts:
            try:
                float(part)
            except ValueError:
                return MocapError(f'{where}: {part[:20]!r} is not a number')
        if len(parts) != width:
            last = ' (the last line: truncated?)' if k == len(data) - 1 else ''
            return MocapError(f'{where} has {len(parts)} values, the hierarchy has {width} '
                              f'channels{last}')
        frame += 1
    return MocapError(f'{path}: the motion values cannot be read')


def _data_line(lines: list[str], start: int, frame: int) -> int:
    """The 1-based file line of a frame (blank lines between frames are skipped)."""
    seen = -1
    for k in range(start, len(lines)):
        if lines[k].strip():
            seen += 1
            if seen == frame:
                return k + 1
    return start + frame + 1


def _channel_at(joints: list[BvhJoint], column: int) -> tuple[str, str]:
    """The joint and channel name of a value column."""
    for joint in joints:
        for channel in joint.channels:
            if channel.column == column:
                return joint.name, f'{"XYZ"[channel.axis]}{channel.kind}'
    raise IndexError(column)
