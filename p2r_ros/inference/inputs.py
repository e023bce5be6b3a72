"""Reading pose recordings from files into Trajectories (`p2r predict INPUT`)."""

import zipfile
from pathlib import Path

import numpy as np

from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.errors import InputError


def load_trajectory(path: str | Path, layout: str = 'smpl22', convention: str = 'ros',
                    fps: float | None = None) -> Trajectory:
    """A .npy (T, J, 3) (needs fps) or .npz (joints; fps or timestamps_ns; optional joint_names).

    An InputError says why a file cannot be read; joints that are not a trajectory raise the
    ValueError of Trajectory.from_array.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f'input {path} not found')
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
    raise InputError(f'unsupported input {path.name}: expected .npy or .npz')


def _fps(path: Path, value: np.ndarray) -> float:
    """The frame rate an archive's `fps` array holds: one real number."""
    if value.shape not in ((), (1,)) or value.dtype.kind not in 'iuf':
        raise InputError(f'{path}: "fps" must be one number, got an array of shape {value.shape} '
                         f'of {value.dtype}')
    return float(value.reshape(()))
