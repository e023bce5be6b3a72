"""The start and stop of a ROS executable, done the one way that exits 0 on every signal.

rclpy's own signal handlers shut the context down from inside the signal, which races with a
spinning executor or a message conversion and sometimes ends the process with a traceback and a
non-zero code. Our executables instead take SIGINT and SIGTERM as a
request: a flag their loop checks, then an orderly shutdown.
"""

import signal
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import rclpy
import yaml
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.signals import SignalHandlerOptions


@contextmanager
def ros_process(args: Sequence[str] | None = None) -> Iterator[threading.Event]:
    """Initialise rclpy from `args` (the --ros-args part); yield the event a signal sets.

    Arguments rcl cannot take (a missing or malformed --params-file, a bad remapping) raise a
    ValueError with rcl's reason, without the C source locations it appends; parameter files are
    read here first, so that the common mistakes are said in one line, before rcl logs its own.
    """
    _check_params_files(args or [])
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except rclpy_implementation.RCLError as error:
        raise ValueError(str(error).split(', at /')[0]) from None
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        rclpy.try_shutdown()


def _check_params_files(args: Sequence[str]) -> None:
    """A ValueError for a --params-file that is missing or is not a YAML mapping."""
    for flag, value in zip(args, args[1:], strict=False):
        if flag != '--params-file':
            continue
        path = Path(value)
        if not path.is_file():
            raise ValueError(f'--params-file {path} not found')
        try:
            content = yaml.safe_load(path.read_text())
        except (OSError, UnicodeError, yaml.YAMLError) as error:
            raise ValueError(f'--params-file {path} is not valid YAML: '
                             f'{" ".join(str(error).split())}') from None
        if not isinstance(content, dict):
            raise ValueError(f'--params-file {path} is not a YAML mapping of node names to '
                             f'ros__parameters')
