"""Finding the package's installed files (config/, examples/) however p2r_ros was installed.

colcon and `pip install .` put config/ under <prefix>/share/p2r_ros (ament_index finds it when
AMENT_PREFIX_PATH is set, which a sourced ROS workspace does and the PyPI wheels do not); an editable
install has no data_files at all, so the source tree beside the package is the last resort.
"""

import sys
from pathlib import Path

PACKAGE = 'p2r_ros'


def _share_candidates() -> list[Path]:
    candidates = []
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory(PACKAGE)))
    except (ImportError, LookupError, OSError, ValueError):
        pass  # not a sourced ROS install: fall through to the prefix and the source tree
    candidates.append(Path(sys.prefix) / 'share' / PACKAGE)
    candidates.append(Path(__file__).resolve().parents[2])
    return candidates


def share_path(folder: str, name: str) -> Path:
    """Path of <folder>/<name> (config/, examples/), searched in the share directories above."""
    for share in _share_candidates():
        path = share / folder / name
        if path.is_file():
            return path
    raise FileNotFoundError(f'{folder} file {name!r} not found under any p2r_ros share directory')


def config_path(name: str) -> Path:
    """Path of config/<name>."""
    return share_path('config', name)


def load_config(name: str) -> dict:
    """Parsed YAML of config/<name>."""
    import yaml

    with config_path(name).open() as f:
        data = yaml.safe_load(f)
    if not isinstance(data, dict):
        raise ValueError(f'config file {name!r} must hold a mapping')
    return data
