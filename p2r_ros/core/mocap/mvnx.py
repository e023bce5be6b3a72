"""Xsens MVNX files: the segment labels, the frame rate and the segment positions of each frame.

MVNX is XML that MVN Analyze / Animate writes: `<subject frameRate=...>` with `<segments>` (the
body segments in order, `label` attributes) and `<frames>`, whose `<frame type="normal">`
elements each hold a `<position>` of three numbers per segment: the segment origin, in metres, in
MVN's z-up right-handed world with its floor at z = 0. The calibration frames (`identity`,
`tpose`, `tpose-isb`) are not motion and are skipped. The file is streamed (xml.etree.iterparse)
and each frame is dropped once read, so memory follows the positions, not the XML.
"""

from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree
from xml.parsers import expat

import numpy as np

from p2r_ros.core.mocap.errors import MocapError

# The expat errors of a file that stops before its end.
_ENDED_EARLY = {expat.errors.codes[m] for m in (expat.errors.XML_ERROR_NO_ELEMENTS,
                                                 expat.errors.XML_ERROR_UNCLOSED_TOKEN,
                                                 expat.errors.XML_ERROR_PARTIAL_CHAR)}


@dataclass(frozen=True)
class MvnxClip:
    """Segment labels, positions (T, S, 3) float64 and frame indices (T,) of the normal frames."""

    path: Path
    labels: tuple[str, ...]
    positions: np.ndarray
    frame_indices: np.ndarray
    frame_rate: float


def _tag(element: ElementTree.Element) -> str:
    """The tag without its XML namespace (MVNX declares one)."""
    return element.tag.rpartition('}')[2]


def read_mvnx(path: str | Path) -> MvnxClip:
    """Read an MVNX file; a MocapError names the file and the frame or XML line at fault."""
    path = Path(path)
    if not path.is_file():
        raise MocapError(f'{path} not found')
    labels: list[str] = []
    rate: float | None = None
    texts: list[str] = []
    indices: list[int] = []
    frame_type = frame_index = None
    in_segments = False
    try:
        for event, element in ElementTree.iterparse(path, events=('start', 'end')):
            tag = _tag(element)
            if event == 'start':
                if tag == 'frame':
                    frame_type = element.get('type', 'normal')
                    frame_index = element.get('index')
                elif tag == 'subject':
                    rate = _frame_rate(path, element.get('frameRate'))
                elif tag == 'segments':
                    in_segments = True
                continue
            if tag == 'segments':
                in_segments = False
            elif tag == 'segment' and in_segments:
                label = element.get('label')
                if not label:
                    raise MocapError(f'{path}: a segment without a label')
                labels.append(label)
            elif tag == 'position' and frame_type == 'normal':
                texts.append(element.text or '')
                indices.append(_index(path, frame_index, len(indices)))
            elif tag == 'frame':
                frame_type = None
                element.clear()  # the frame is read: keep memory to the positions
    except ElementTree.ParseError as error:
        ended = error.code in _ENDED_EARLY
        raise MocapError(f'{path}: not valid XML ({" ".join(str(error).split())})'
                         + (': truncated?' if ended else '')) from None
    if not labels:
        raise MocapError(f'{path}: no <segment> labels: not an MVNX file?')
    if rate is None:
        raise MocapError(f'{path}: no <subject frameRate="..."> to give the frame rate')
    if not texts:
        raise MocapError(f'{path}: no motion frames (<frame type="normal"> with a <position>)')
    positions = _positions(path, texts, indices, labels)
    frame_indices = np.asarray(indices, dtype=np.int64)
    if (np.diff(frame_indices) <= 0).any():
        k = int(np.flatnonzero(np.diff(frame_indices) <= 0)[0]) + 1
        raise MocapError(f'{path}: frame index {frame_indices[k]} follows {frame_indices[k - 1]}: '
                         f'indices must increase')
    return MvnxClip(path, tuple(labels), positions, frame_indices, rate)


def _frame_rate(path: Path, value: str | None) -> float | None:
    if value is None:
        return None
    try:
        rate = float(value)
    except ValueError:
        rate = float('nan')
    if not np.isfinite(rate) or rate <= 0:
        raise MocapError(f'{path}: frameRate {value!r} is not a positive number')
    return rate


def _index(path: Path, value: str | None, count: int) -> int:
    """A normal frame's index attribute (its position in the take), or its count if absent."""
    if value in (None, ''):
        return count
    try:
        return int(value)
    except ValueError:
        raise MocapError(f'{path}: frame index {value!r} is not a whole number') from None


def _positions(path: Path, texts: list[str], indices: list[int], labels: list[str]) -> np.ndarray:
    """(T, S, 3) from each frame's position text: numpy's C reader on the fast path (one
    line per frame, as MVN writes them), a frame-by-frame diagnosis only when it fails.
    """
    segments = len(labels)
    try:
        values = np.loadtxt(texts, dtype=np.float64, ndmin=2, comments=None)
    except ValueError:
        values = None
    if values is None or values.shape != (len(texts), 3 * segments):
        for k, text in enumerate(texts):
            parts = text.split()
            try:
                [float(p) for p in parts]
            except ValueError:
                raise MocapError(f'{path}: frame {indices[k]}: <position> holds something that is '
                                 f'not a number') from None
            if len(parts) != 3 * segments:
                raise MocapError(f'{path}: frame {indices[k]}: <position> has {len(parts)} values, '
                                 f'expected 3 for each of the {segments} segments')
        values = np.array([float(p) for text in texts for p in text.split()])
    positions = values.reshape(len(texts), segments, 3)
    bad = ~np.isfinite(positions)
    if bad.any():
        k, segment, _ = np.argwhere(bad)[0]
        raise MocapError(f'{path}: frame {indices[k]}: the position of {labels[segment]} is not a '
                         f'number ({positions[k, segment].tolist()})')
    return positions
