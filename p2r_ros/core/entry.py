"""How every console program of the package ends: one line for a failure, a code that says which.

A user who gives a bad file, parameter or checkpoint gets `p2r: error: <why>` on stderr and exit
code 2; a failure of the machine (a full disk, an unwritable directory, a CUDA error) gets the same
one line and code 1. Both mean nothing half-written was left behind: outputs go through
files.atomic_output and are renamed into place only on success. A traceback, which helps a
maintainer and hides the reason from a user, is printed only with `--debug` or P2R_DEBUG=1.
SIGTERM is taken like Ctrl-C, so that the same clean-up runs for both.
"""

import os
import signal
import sys
import threading
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager

BAD_INPUT = 2
FAILURE = 1
DEBUG_ENV = 'P2R_DEBUG'
PREFIX = 'p2r: error:'
# What a user can fix (ValueError is every error type of the package's layers: InputError,
# CheckpointError, BagError, ParameterError, ...), and what the machine did.
BAD_INPUT_ERRORS: tuple[type[BaseException], ...] = (ValueError, FileNotFoundError, IsADirectoryError,
                                                     NotADirectoryError, FileExistsError)
FAILURE_ERRORS: tuple[type[BaseException], ...] = (OSError, RuntimeError, MemoryError)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived: unwind (every atomic output cleans up) and exit."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _interrupt(signum: int, _frame: object) -> None:
    raise Interrupted(signum)


@contextmanager
def _signal_handler(handler: Callable[[int, object], None]) -> Iterator[None]:
    """`handler` takes SIGINT and SIGTERM within the block; the previous handlers return after it.
    Only the main thread can take signals: elsewhere the block changes nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


@contextmanager
def signals_interrupt() -> Iterator[None]:
    """Within the block SIGINT and SIGTERM raise Interrupted (a ROS process inside it installs
    its own handlers and puts these back). Main thread only (_signal_handler).
    """
    with _signal_handler(_interrupt):
        yield


@contextmanager
def signals_deferred() -> Iterator[None]:
    """Within the block SIGINT and SIGTERM are noted, not raised; Interrupted is raised for the
    first of them once the block is done. torch's import runs Python modules from its C++ start-up,
    and an exception raised in one of those cannot unwind through the C++ frames: the process
    aborts ('terminate called ... Interrupted') instead of exiting cleanly. Main thread only.
    """
    arrived: list[int] = []
    with _signal_handler(lambda signum, _frame: arrived.append(signum)):
        yield
    if arrived:
        raise Interrupted(arrived[0])


def debugging(argv: list[str]) -> bool:
    """Whether tracebacks are wanted: `--debug` among argv (removed from it) or P2R_DEBUG=1."""
    wanted = '--debug' in argv
    while '--debug' in argv:
        argv.remove('--debug')
    return wanted or os.environ.get(DEBUG_ENV, '') not in ('', '0')


def one_line(error: BaseException) -> str:
    """An error's message on one line (a missing file's errno text included)."""
    text = ' '.join(str(error).split())
    return text or type(error).__name__


def run_program(body: Callable[[], int | None], debug: bool = False,
                interrupted_code: int | None = None) -> int:
    """body()'s exit code (None: 0), or the code of how it failed, with the one-line report.

    An interruption exits with `interrupted_code`, or 128 + the signal number by default (130
    for Ctrl-C, 143 for SIGTERM), as a shell reports a process a signal stopped.
    """
    try:
        with signals_interrupt():
            return body() or 0
    except KeyboardInterrupt as interruption:
        signum = getattr(interruption, 'signum', signal.SIGINT)
        print(f'p2r: interrupted ({signal.Signals(signum).name}); no output was left half-written',
              file=sys.stderr)
        return 128 + signum if interrupted_code is None else interrupted_code
    except BAD_INPUT_ERRORS + FAILURE_ERRORS as error:
        if debug:
            traceback.print_exc()
        print(f'{PREFIX} {one_line(error)}', file=sys.stderr)
        return BAD_INPUT if isinstance(error, BAD_INPUT_ERRORS) else FAILURE
