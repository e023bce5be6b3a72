"""Reading pose recordings from files into Trajectories (`p2r predict INPUT`, `p2r to-bag`)."""

import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.errors import InputError

MOCAP_SUFFIXES = ('.bvh', '.mvnx')


def load_trajectory(path: str | Path, layout: str = 'smpl22', convention: str = 'ros',
                    fps: float | None = None, joint_map: str | Path | None = None,
                    units: str | float = 'auto', up_axis: str = 'auto',
                    handedness: str = 'auto', notes: Callable[[str], None] | None = None,
                    ) -> Trajectory:
    """A .npy (T, J, 3) (needs fps), a .npz (joints; fps or timestamps_ns; optional joint_names),
    or a motion-capture file: .bvh or .mvnx (Trajectory.from_bvh / from_mvnx).

    `layout` and `convention` describe arrays; `joint_map`, `units`, `up_axis` and `handedness`
    describe mocap files ('auto': a BVH's are detected from the body, an MVNX's are its format's),
    and each is refused for the other kind rather than ignored. `fps` gives a .npy its rate and
    overrides a mocap file's. `notes` receives a line saying what was detected in a mocap file.
    An InputError says why a file cannot be read, a MocapError why a mocap file cannot; joints
    that are not a trajectory raise the ValueError of Trajectory.from_array.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f'input {path} not found')
    suffix = path.suffix.lower()
    mocap = {'joint_map': joint_map, 'units': units, 'up_axis': up_axis, 'handedness': handedness}
    if suffix in MOCAP_SUFFIXES:
        if layout != 'smpl22' or convention != 'ros':
            raise InputError(f'{path.name}: --layout and --convention describe .npy / .npz arrays; '
                             f'a {suffix} file names its joints (add a --joint-map for the rest)')
        return _load_mocap(path, suffix, fps, mocap, notes)
    given = [name for name, value in mocap.items()
             if value not in (None, 'auto')]
    if given:
        raise InputError(f'{path.name}: {", ".join(given)} describe .bvh / .mvnx files, not arrays '
                         f'(use --layout and --convention)')
    if path.suffix == '.npy':
        if fps is None:
            raise InputError('a .npy input has no frame rate: pass --fps')
        try:
            joints = np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError) as error:
            raise InputError(f'{path} is not a readable .npy array: {error}') from None
        return Trajectory.from_array(joints, fps=fps, layout=layout, convention=convention)
    if path.suffix == '.npz':
        try:
            with np.load(path, allow_pickle=False) as archive:
                arrays = {name: archive[name] for name in archive.files}
        except (ValueError, OSError, EOFError, zipfile.BadZipFile) as error:
            raise InputError(f'{path} is not a readable .npz archive: {error}') from None
        if 'joints' not in arrays:
            raise InputError(f'{path} has no "joints" array (found: {", ".join(arrays) or "none"})')
        stamps = arrays.get('timestamps_ns')
        rate = _fps(path, arrays['fps']) if 'fps' in arrays and stamps is None else fps
        if stamps is None and rate is None:
            raise InputError(f'{path} has neither "fps" nor "timestamps_ns": pass --fps')
        names = [str(n) for n in arrays['joint_names']] if 'joint_names' in arrays else None
        return Trajectory.from_array(arrays['joints'], fps=None if stamps is not None else rate,
                                     timestamps_ns=stamps, layout=layout, convention=convention,
                                     joint_names=names)
    raise InputError(f'unsupported input {path.name}: expected .npy, .npz, .bvh or .mvnx')


def _load_mocap(path: Path, suffix: str, fps: float | None, mocap: dict,
                notes: Callable[[str], None] | None) -> Trajectory:
    """A BVH or MVNX file through core/mocap; 'auto' leaves an MVNX's own units and axes."""
    given = {k: v for k, v in mocap.items() if v not in (None, 'auto')}
    load = Trajectory.from_bvh if suffix == '.bvh' else Trajectory.from_mvnx
    return load(path, fps=fps, notes=notes, **given)


def _fps(path: Path, value: np.ndarray) -> float:
    """The frame rate an archive's `fps` array holds: one real number."""
    if value.shape not in ((), (1,)) or value.dtype.kind not in 'iuf':
        raise InputError(f'{path}: "fps" must be one number, got an array of shape {value.shape} '
                         f'of {value.dtype}')
    return float(value.reshape(()))
